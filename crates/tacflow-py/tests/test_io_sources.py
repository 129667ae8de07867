"""Videos, recordings, streams and cameras through `tacflow.open` (the CLI's tacflow-io sources).

The videos are made at test time from the shared real GelSight Mini frames with the `ffmpeg`
program (and `tacflow record`); both are required: a missing one FAILS these tests.
"""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

import tacflow
from conftest import cli_path, gsmini, load

# Frames of the press-and-slide sequence spread over the contact (no contact at 0).
FRAMES = [0, 40, 80, 100, 120, 160, 200]
FPS = 25


def ffmpeg() -> str:
    exe = shutil.which("ffmpeg")
    assert exe and shutil.which("ffprobe"), (
        "these tests need the ffmpeg and ffprobe programs (Debian: apt-get install ffmpeg)"
    )
    return exe


def frames_dir(tmp: Path, indices=FRAMES) -> Path:
    """The chosen real frames as f_0.png, f_1.png, ... (ffmpeg's numbered input)."""
    d = tmp / "frames"
    d.mkdir(exist_ok=True)
    for k, i in enumerate(indices):
        shutil.copy(gsmini(i), d / f"f_{k}.png")
    return d


def encode(tmp: Path, name: str, *codec: str, indices=FRAMES) -> Path:
    src = frames_dir(tmp, indices)
    out = tmp / name
    subprocess.run(
        [ffmpeg(), "-v", "error", "-y", "-framerate", str(FPS), "-i", str(src / "f_%d.png"),
         *codec, str(out)],
        check=True,
    )
    return out


def mjpeg_avi(tmp: Path) -> Path:
    return encode(tmp, "clip.avi", "-c:v", "mjpeg", "-q:v", "2")


def cli_features(*args: str) -> list[dict]:
    out = subprocess.run(
        [str(cli_path()), "features", "--markers", *args],
        check=True, capture_output=True, text=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def python_features(source, **open_args) -> list[dict]:
    """The CLI's `features SOURCE` in Python: the first frame is the reference and is tracked."""
    src = tacflow.open(source, **open_args)
    items = list(src)
    tracker = tacflow.MarkerTracker(items[0][0])
    return [tracker.process(f, m).to_dict() for f, m in items]


def assert_same_features(rust: list[dict], py: list[dict], read_time: bool = False) -> None:
    """Everything but the wall times (and latency, a wall time) must match: numbers, names,
    sequence numbers, timestamps, drops. `read_time`: the timestamps are when each side read
    an image file (a wall time too)."""
    wall = {"elapsed_ms", "stage_ms", "latency_ms"} | ({"timestamp_s"} if read_time else set())
    assert len(rust) == len(py) > 0
    for r, p in zip(rust, py):
        assert {k: v for k, v in p.items() if k not in wall} == {
            k: v for k, v in r.items() if k not in wall
        }, r["frame"]
    assert any(r["curl"] is not None and abs(r["curl"]) > 0 for r in rust)


def test_mjpeg_avi_frames_meta_and_pixels(tmp_path):
    video = mjpeg_avi(tmp_path)
    src = tacflow.open(video)
    assert "MJPEG AVI" in src.description and src.fps == pytest.approx(FPS)
    assert not src.is_live
    with pytest.raises(TypeError):
        len(src)
    got = list(src)
    assert len(got) == len(FRAMES)
    for k, (frame, meta) in enumerate(got):
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
        assert meta["sequence"] == k and meta["dropped_before"] == 0
        assert meta["skipped_before"] == []
        assert meta["name"] == f"{video}#{k}"
        # Without a recording's sidecar the time is the frame's presentation time.
        assert meta["timestamp_s"] == pytest.approx(k / FPS)
        # The right frame, in order: closest to its own PNG of all the frames.
        diffs = [np.abs(frame.astype(int) - next(tacflow.open(gsmini(i)))[0]).mean()
                 for i in FRAMES]
        assert int(np.argmin(diffs)) == k and diffs[k] < 4.0, diffs
    assert src.skipped == [] and src.gaps == []
    bgr, _ = next(tacflow.open(video, bgr=True))
    np.testing.assert_array_equal(bgr[:, :, ::-1], got[0][0])


def test_features_of_an_avi_equal_the_cli(tmp_path):
    video = mjpeg_avi(tmp_path)
    assert_same_features(cli_features(str(video)), python_features(video))


def test_mp4_through_ffmpeg_equals_the_cli(tmp_path):
    video = encode(tmp_path, "clip.mp4", "-c:v", "mpeg4", "-q:v", "2")
    src = tacflow.open(video)
    assert "ffmpeg" in src.description
    got = list(src)
    assert len(got) == len(FRAMES)
    assert [m["sequence"] for _, m in got] == list(range(len(FRAMES)))
    assert [m["timestamp_s"] for _, m in got] == pytest.approx([k / FPS for k in range(len(FRAMES))])
    assert got[0][0].shape == (240, 320, 3)
    assert_same_features(cli_features(str(video)), python_features(video))


def test_raw_mjpeg_and_dct_scale(tmp_path):
    stream = encode(tmp_path, "clip.mjpg", "-c:v", "mjpeg", "-q:v", "2", "-f", "mjpeg")
    full = list(tacflow.open(stream))
    assert len(full) == len(FRAMES) and full[0][0].shape == (240, 320, 3)
    half = list(tacflow.open(stream, scale=2))
    assert [f.shape for f, _ in half] == [(120, 160, 3)] * len(FRAMES)
    # The half-size DCT decode is the full frame at half size, up to the IDCT's rounding.
    small = full[3][0].reshape(120, 2, 160, 2, 3).mean(axis=(1, 3))
    assert np.abs(small - half[3][0]).mean() < 3.0
    with pytest.raises(ValueError, match="scale must be 1, 2, 4 or 8"):
        tacflow.open(stream, scale=3)


def truncate_avi_frame(video: Path, index: int) -> None:
    """Zeroes the second half of frame `index`'s JPEG in place (its EOI goes): a truncated frame
    inside an intact container, as a camera that lost part of a buffer writes it."""
    data = bytearray(video.read_bytes())
    movi = data.index(b"movi")
    pos, k = movi + 4, 0
    while True:
        pos = data.index(b"00dc", pos)
        size = int.from_bytes(data[pos + 4:pos + 8], "little")
        if k == index:
            start = pos + 8
            data[start + size // 2:start + size] = bytes(size - size // 2)
            video.write_bytes(bytes(data))
            return
        pos += 8 + size + (size & 1)
        k += 1


def test_a_truncated_frame_is_skipped_and_reported(tmp_path):
    video = mjpeg_avi(tmp_path)
    truncate_avi_frame(video, 2)
    src = tacflow.open(video)
    got = list(src)
    assert [m["sequence"] for _, m in got] == [0, 1, 3, 4, 5, 6]
    assert [m["dropped_before"] for _, m in got] == [0, 0, 1, 0, 0, 0]
    assert [len(m["skipped_before"]) for _, m in got] == [0, 0, 1, 0, 0, 0]
    assert len(src.skipped) == 1
    seq, reason = src.skipped[0]
    assert seq == 2 and "truncated" in reason, reason
    assert got[2][1]["skipped_before"] == src.skipped
    # The frame after the hole is whole, and is frame 3.
    diffs = [np.abs(got[2][0].astype(int) - next(tacflow.open(gsmini(i)))[0]).mean() for i in FRAMES]
    assert int(np.argmin(diffs)) == 3


def test_a_corrupt_image_in_a_raw_mjpeg_stream_is_skipped(tmp_path):
    jpegs = [encode(tmp_path, f"f{i}.jpg", "-frames:v", "1", "-q:v", "2", indices=[i]).read_bytes()
             for i in (0, 100, 200)]
    stream = tmp_path / "cut.mjpeg"
    stream.write_bytes(jpegs[0] + jpegs[1][: len(jpegs[1]) // 3] + jpegs[2])
    src = tacflow.open(stream)
    got = list(src)
    assert [m["sequence"] for _, m in got] == [0, 2]
    assert got[1][1]["dropped_before"] == 1
    assert [s for s, _ in src.skipped] == [1]


def test_recording_replays_its_timestamps_fast_or_at_the_recorded_rate(tmp_path):
    video = mjpeg_avi(tmp_path)
    out = tmp_path / "rec"
    subprocess.run([str(cli_path()), "record", "--out", str(out), str(video)], check=True,
                   capture_output=True)
    avi, side = out / "cam0.avi", out / "cam0.timestamps.csv"
    rows = [line.split(",") for line in side.read_text().splitlines()[1:]]
    assert len(rows) == len(FRAMES)
    got = list(tacflow.open(avi))
    assert [m["sequence"] for _, m in got] == [int(r[0]) for r in rows]
    assert [m["timestamp_s"] for _, m in got] == [float(r[1]) for r in rows]

    # A hand-made sidecar: a hole in the sequence (a frame the camera lost) and 0.2 s steps.
    side.write_text(
        "sequence,timestamp_s,dropped_before\n"
        + "".join(f"{s},{100.0 + 0.2 * k},{int(s == 3)}\n"
                  for k, s in enumerate([0, 1, 3, 4, 5, 6, 7]))
    )
    t0 = time.monotonic()
    fast = list(tacflow.open(avi))
    fast_s = time.monotonic() - t0
    assert [m["sequence"] for _, m in fast] == [0, 1, 3, 4, 5, 6, 7]
    assert [m["dropped_before"] for _, m in fast] == [0, 0, 1, 0, 0, 0, 0]
    assert [m["timestamp_s"] for _, m in fast] == pytest.approx([100.0 + 0.2 * k for k in range(7)])
    t0 = time.monotonic()
    paced = list(tacflow.open(avi, realtime=True))
    paced_s = time.monotonic() - t0
    assert [m["timestamp_s"] for _, m in paced] == [m["timestamp_s"] for _, m in fast]
    # 7 frames 0.2 s apart take 1.2 s at the recorded rate; as fast as possible far less.
    assert paced_s >= 1.2 * 0.95, paced_s
    assert fast_s < 0.6, fast_s
    # The tracker keeps the recorded time.
    tracker = tacflow.MarkerTracker(fast[0][0])
    f = tracker.process(*fast[2])
    assert f.timestamp_s == pytest.approx(100.4) and f.to_dict()["sequence"] == 3
    # A sidecar that does not fit its AVI is refused, naming both.
    side.write_text("sequence,timestamp_s,dropped_before\n0,1.0,0\n")
    with pytest.raises(tacflow.InvalidInputError, match="timestamps.csv lists 1 frames"):
        tacflow.open(avi)


def test_preset_decodes_at_an_eighth_and_crops_the_gel(tmp_path):
    d = tmp_path / "big"
    d.mkdir()
    for i in (0, 100):
        img = next(tacflow.open(gsmini(i), bgr=True))[0]
        big = cv2.resize(img, (3280, 2464), interpolation=cv2.INTER_LINEAR)
        assert cv2.imwrite(str(d / f"big_{i}.jpg"), big, [cv2.IMWRITE_JPEG_QUALITY, 90])
    frames = list(tacflow.open(d, preset="gelsight-mini"))
    # 3280 x 2464 at 1/8 is 410 x 308; 1/7 of each side cut off leaves 294 x 220.
    assert [f.shape for f, _ in frames] == [(220, 294, 3)] * 2
    assert tacflow.PRESETS == ("gelsight-mini",)
    assert_same_features(cli_features("--preset", "gelsight-mini", str(d)),
                         python_features(d, preset="gelsight-mini"), read_time=True)
    with pytest.raises(ValueError, match="unknown preset"):
        tacflow.open(d, preset="digit")
    with pytest.raises(ValueError, match="exclude each other"):
        tacflow.open(d, preset="gelsight-mini", scale=2)


def test_folder_in_natural_order_without_the_reference(tmp_path):
    for i in (29, 3, 100, 4):
        shutil.copy(gsmini(i), tmp_path / f"sample_{i}.png")
    names = [Path(m["name"]).name for _, m in tacflow.open(tmp_path)]
    assert names == ["sample_3.png", "sample_4.png", "sample_29.png", "sample_100.png"]
    pat = [Path(m["name"]).name for _, m in tacflow.open(tmp_path / "sample_*.png",
                                                         exclude=tmp_path / "sample_4.png")]
    assert pat == ["sample_3.png", "sample_29.png", "sample_100.png"]
    # The CLI lists the folder alike.
    rust = cli_features("-r", str(tmp_path / "sample_3.png"), str(tmp_path))
    assert [Path(r["frame"]).name for r in rust] == ["sample_4.png", "sample_29.png",
                                                     "sample_100.png"]


def test_missing_files_devices_and_programs(tmp_path, monkeypatch):
    for missing in ("nothing.avi", "nothing.mp4", "nothing.mjpg", "nothing.png"):
        with pytest.raises(tacflow.SourceError, match="no such file"):
            tacflow.open(tmp_path / missing)
    with pytest.raises(tacflow.SourceError, match="no such device"):
        tacflow.open(camera="NoSuchCameraAnywhere")
    # A device path and a preset without its camera: OSError subclasses naming the device.
    with pytest.raises(tacflow.SourceError, match="/dev/video97"):
        tacflow.open("/dev/video97")
    with pytest.raises(OSError, match="GelSight"):
        tacflow.open("gelsight-mini")
    with pytest.raises(ValueError, match="not both"):
        tacflow.open(tmp_path, camera="video0")
    # Not an AVI inside: a clear error, not a crash.
    fake = tmp_path / "fake.avi"
    fake.write_bytes(b"RIFF....AVI " + bytes(64))
    with pytest.raises(tacflow.TacflowError, match="fake.avi"):
        list(tacflow.open(fake))
    # An MP4 without the ffmpeg program: the error says what to install.
    video = encode(tmp_path, "clip.mp4", "-c:v", "mpeg4", "-frames:v", "2")
    empty = tmp_path / "no-programs"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    with pytest.raises(tacflow.SourceError, match="apt-get install ffmpeg"):
        tacflow.open(video)
    monkeypatch.undo()
    # Reading ends early and cleanly on close() (the ffmpeg process is stopped).
    with tacflow.open(video) as src:
        next(src)
    assert list(src) == []
    assert math.isfinite(tacflow.monotonic_s())


def test_the_gil_is_released_while_the_next_frame_is_awaited(tmp_path):
    video = mjpeg_avi(tmp_path)
    (tmp_path / "clip.timestamps.csv").write_text(
        "sequence,timestamp_s,dropped_before\n"
        + "".join(f"{k},{0.15 * k},0\n" for k in range(len(FRAMES)))
    )
    # A Python thread counts while the main thread waits ~0.9 s in __next__ for paced frames:
    # if the wait held the GIL the thread could not run at all.
    counts = {"during": 0}
    waiting = threading.Event()
    done = threading.Event()

    def count():
        while not done.is_set():
            if waiting.is_set():
                counts["during"] += 1

    t = threading.Thread(target=count)
    t.start()
    src = tacflow.open(video, realtime=True)
    next(src)
    waiting.set()
    t0 = time.monotonic()
    rest = list(src)
    waited = time.monotonic() - t0
    waiting.clear()
    done.set()
    t.join()
    assert len(rest) == len(FRAMES) - 1 and waited >= 0.8, waited
    assert counts["during"] > 10_000, counts


def blocked_replay(tmp_path):
    """A paced replay whose frame 1 is due 5 s after frame 0, frame 0 taken: the next `next`
    blocks that long."""
    video = mjpeg_avi(tmp_path)
    (tmp_path / "clip.timestamps.csv").write_text(
        "sequence,timestamp_s,dropped_before\n"
        + "".join(f"{k},{0.0 if k == 0 else 5.0 + k},0\n" for k in range(len(FRAMES)))
    )
    return video


def test_skipped_len_and_close_do_not_wait_for_a_blocked_next(tmp_path):
    src = tacflow.open(blocked_replay(tmp_path), realtime=True)
    next(src)
    ended = {}

    def read():
        t0 = time.monotonic()
        ended["frames"] = list(src)  # blocked in next() until close() below
        ended["after_s"] = time.monotonic() - t0

    reader = threading.Thread(target=read)
    reader.start()
    time.sleep(0.2)  # the reader is in next(), waiting for frame 1
    # While another thread asks for `skipped`, `len()` and then `close()`, this thread keeps
    # running (none of them holds the GIL), and none waits for the 5 s frame: `next` lets go
    # of the stream between short waits, and `close` ends the blocked `next`.
    ticks = {"n": 0}
    asked = threading.Event()
    took = {}

    def ask():
        t0 = time.monotonic()
        _ = src.skipped
        try:
            len(src)
        except TypeError:
            pass  # an AVI replay does not know its length
        took["skipped_len_s"] = time.monotonic() - t0
        src.close()
        took["close_s"] = time.monotonic() - t0
        asked.set()

    asker = threading.Thread(target=ask)
    asker.start()
    t0 = time.monotonic()
    while not asked.is_set() and time.monotonic() - t0 < 10:
        ticks["n"] += 1
    asker.join()
    reader.join()
    assert asked.is_set()
    assert ticks["n"] > 1_000, ticks
    assert took["skipped_len_s"] < 1.0 and took["close_s"] < 1.0, took
    # The reader's `next` ended on the close, seconds before frame 1 was due.
    assert ended["frames"] == [] and ended["after_s"] < 2.0, ended
    assert list(src) == []  # closed


def test_ctrl_c_interrupts_a_blocked_next(tmp_path):
    video = blocked_replay(tmp_path)
    script = tmp_path / "blocked.py"
    script.write_text(
        "import sys, tacflow\n"
        f"src = tacflow.open({str(video)!r}, realtime=True)\n"
        "next(src)\n"
        "print('waiting', flush=True)\n"
        "next(src)\n"
        "print('frame 1 came', flush=True)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, str(script)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline().strip() == "waiting"
    time.sleep(0.2)  # in the second next(), frame 1 due in about 5 s
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    after_s = time.monotonic() - t0
    assert "KeyboardInterrupt" in err, err
    assert "frame 1 came" not in out
    assert proc.returncode != 0
    assert after_s < 2.0, after_s


def test_a_huge_zero_stride_view_is_refused_before_any_copy():
    tracker = tacflow.MarkerTracker(load(gsmini(0)))
    # 100000 x 100000 x 3 px in three bytes: copying it would need 30 GB.
    huge = np.lib.stride_tricks.as_strided(
        np.zeros(3, np.uint8), shape=(100_000, 100_000, 3), strides=(0, 0, 1)
    )
    with pytest.raises(ValueError, match="too large"):
        tracker.process(huge)
