"""ROS 2 MCAP recordings: `tacflow record --out NAME.mcap --features` read by other tools.

The file is decoded with `mcap-ros2-support` (from the schemas in the file) and with
`rosbags` (from its own ROS 2 Humble definitions of the standard messages and from the
`.msg` files of ros/tacflow_msgs): frames byte-identical to the source's JPEGs, features
equal to `tacflow features` on the source. A bag written by another tool (mcap-ros2-support's
writer, as rosbag2 writes them) is a source of `tacflow features` and `tacflow.open`, and a
file cut at any byte still gives every whole frame.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import tacflow
from conftest import REPO_ROOT, cli_path, samples_dir

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

FRAMES = 30
FPS = 25.0
IMAGE_TOPIC = "/tacflow/cam0/image/compressed"
FEATURES_TOPIC = "/tacflow/cam0/features"
# Fields that are timings or names, different from run to run or by source.
VOLATILE = {"elapsed_ms", "stage_ms", "latency_ms", "frame"}


def cli(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(cli_path()), *args], check=check, capture_output=True, text=True
    )


def features_rows(source: Path, *extra: str) -> list[dict]:
    out = cli("features", str(source), *extra).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    for r in rows:
        for k in VOLATILE:
            r.pop(k, None)
    return rows


def avi_jpegs(path: Path) -> list[bytes]:
    """The JPEG frames of an MJPEG AVI, from its `00dc` chunks in file order."""
    data = path.read_bytes()
    movi = data.index(b"movi") + 4
    out = []
    at = movi
    while at + 8 <= len(data):
        tag, size = data[at : at + 4], struct.unpack("<I", data[at + 4 : at + 8])[0]
        if tag == b"idx1":
            break
        if tag == b"00dc":
            out.append(data[at + 8 : at + 8 + size])
        at += 8 + size + (size & 1)
    return out


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """An MJPEG AVI of real GelSight Mini frames, and its MCAP recording with features."""
    d = tmp_path_factory.mktemp("mcap")
    cli(
        "record",
        str(samples_dir() / "gsmini-press-slide"),
        "--out",
        str(d / "avi"),
        "--frames",
        str(FRAMES + 40),
    )
    # Frames 40.. hold the press: features that move.
    avi = d / "avi" / "cam0.avi"
    rec = d / "rec.mcap"
    cli("record", str(avi), "--out", str(rec), "--features", "--frames", str(FRAMES + 40))
    return avi, rec


def decoded(rec: Path) -> dict[str, list]:
    with rec.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out: dict[str, list] = {}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((schema.name, message, msg))
    return out


def same(a: float, b: float | None) -> bool:
    return (b is None and math.isnan(a)) or (b is not None and a == pytest.approx(b, abs=1e-6))


def test_frames_are_the_source_jpegs_byte_for_byte(recording: tuple[Path, Path]) -> None:
    avi, rec = recording
    topics = decoded(rec)
    assert set(topics) == {IMAGE_TOPIC, FEATURES_TOPIC}
    images = topics[IMAGE_TOPIC]
    jpegs = avi_jpegs(avi)
    assert len(images) == len(jpegs) == FRAMES + 40
    for i, ((schema, message, msg), jpeg) in enumerate(zip(images, jpegs)):
        assert schema == "sensor_msgs/msg/CompressedImage"
        assert msg.format == "jpeg" and msg.header.frame_id == "cam0"
        assert bytes(msg.data) == jpeg, f"frame {i} differs from the AVI's"
        assert message.sequence == i
        # Stamped with the capture time: frame i of images recorded at 25 frames/s.
        assert msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 == pytest.approx(i / FPS)
        assert message.log_time == round(i / FPS * 1e9)


def test_recorded_features_equal_tacflow_features_on_the_source(
    recording: tuple[Path, Path],
) -> None:
    avi, rec = recording
    rows = features_rows(avi)
    feats = decoded(rec)[FEATURES_TOPIC]
    assert len(feats) == len(rows)
    moved = 0
    for (schema, _, m), row in zip(feats, rows):
        assert schema == "tacflow_msgs/msg/TactileFeatures"
        assert m.sequence == row["sequence"] and m.dropped_before == row["dropped_before"]
        assert (m.matched, m.inferred, m.missing) == (
            row["matched"],
            row["inferred"],
            row["missing"],
        )
        assert m.markers_reference == row["markers_reference"]
        assert list(m.flags) == row["flags"]
        assert same(m.curl, row["curl"]) and same(m.divergence, row["divergence"])
        want = row["mean_displacement_px"] or [None, None]
        assert all(same(a, b) for a, b in zip(m.mean_displacement_px, want))
        assert math.isnan(m.mm_per_px) and all(math.isnan(v) for v in m.mean_displacement_mm)
        assert (m.in_contact, m.partial_slip, m.gross_slip) == (
            row["in_contact"], row["partial_slip"], row["gross_slip"]
        )
        assert m.contact_area_px2 == pytest.approx(row["contact_area_px2"])
        want = row["contact_centroid_px"] or [None, None]
        assert all(same(a, b) for a, b in zip(m.contact_centroid_px, want))
        assert same(m.stick_ratio, row["stick_ratio"]) and same(m.slip_px, row["slip_px"])
        assert m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 == pytest.approx(
            row["timestamp_s"]
        )
        moved += abs(row["curl"] or 0) > 1e-3 or abs((row["mean_displacement_px"] or [0, 0])[1]) > 1
    assert moved > 5, "the press should move the markers in some frames"


def test_rosbags_decodes_it_from_its_own_definitions(recording: tuple[Path, Path]) -> None:
    _, rec = recording
    store = get_typestore(Stores.ROS2_HUMBLE)
    msg_dir = REPO_ROOT / "ros" / "tacflow_msgs" / "msg"
    types = {}
    for f in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"tacflow_msgs/msg/{f.stem}"))
    store.register(types)
    ours = decoded(rec)
    with rec.open("rb") as f:
        reader = make_reader(f)
        counts: dict[str, int] = {}
        for schema, channel, message in reader.iter_messages():
            m = store.deserialize_cdr(message.data, schema.name)
            i = counts.get(channel.topic, 0)
            counts[channel.topic] = i + 1
            want = ours[channel.topic][i][2]
            if channel.topic == IMAGE_TOPIC:
                assert bytes(m.data) == bytes(want.data)
                assert (m.header.stamp.sec, m.header.stamp.nanosec) == (
                    want.header.stamp.sec,
                    want.header.stamp.nanosec,
                )
            else:
                assert m.sequence == want.sequence and list(m.flags) == list(want.flags)
                assert (math.isnan(m.curl) and math.isnan(want.curl)) or m.curl == want.curl
    assert counts == {IMAGE_TOPIC: FRAMES + 40, FEATURES_TOPIC: FRAMES + 40}


def test_tacflow_reads_its_recording_back(recording: tuple[Path, Path]) -> None:
    avi, rec = recording
    assert features_rows(rec) == features_rows(avi)
    a = list(tacflow.open(str(avi)))
    b = list(tacflow.open(str(rec)))
    assert len(a) == len(b) == FRAMES + 40
    for (fa, ma), (fb, mb) in zip(a, b):
        assert np.array_equal(fa, fb)
        assert ma["sequence"] == mb["sequence"]
        assert ma["timestamp_s"] == mb["timestamp_s"]


def test_a_cut_recording_gives_every_whole_frame(
    recording: tuple[Path, Path], tmp_path: Path
) -> None:
    _, rec = recording
    data = rec.read_bytes()
    full = features_rows(rec)
    # Where each image message ends: cut anywhere, the frames before the cut are whole.
    for cut in [len(data) // 3, len(data) // 2 + 7, len(data) - 200]:
        part = tmp_path / f"cut{cut}.mcap"
        part.write_bytes(data[:cut])
        r = cli("features", str(part), check=False)
        assert r.returncode == 0, r.stderr
        rows = [json.loads(line) for line in r.stdout.splitlines()]
        assert 0 < len(rows) <= len(full)
        for row, want in zip(rows, full):
            for k in VOLATILE:
                row.pop(k, None)
            assert row == want
        if len(rows) < len(full):
            assert "interrupted recording" in r.stderr, r.stderr


def test_a_bag_written_by_another_tool_is_a_source(tmp_path: Path) -> None:
    """A ROS 2 bag with two image topics and another topic, written by mcap-ros2-support's
    writer from the standard definitions (as rosbag2 writes them), with PNG frames."""
    import cv2

    frames = [cv2.imread(str(samples_dir() / "gsmini-press-slide" / f"frame_{i:04d}.png"))
              for i in range(40, 46)]
    bag = tmp_path / "bag.mcap"
    header = "std_msgs/Header header\n"
    time_def = "int32 sec\nuint32 nanosec\n"
    sep = "=" * 80
    image_def = (
        f"{header}string format\nuint8[] data\n{sep}\nMSG: std_msgs/Header\n"
        f"builtin_interfaces/Time stamp\nstring frame_id\n{sep}\nMSG: builtin_interfaces/Time\n"
        f"{time_def}"
    )
    with bag.open("wb") as f:
        w = Ros2Writer(f)
        image = w.register_msgdef("sensor_msgs/msg/CompressedImage", image_def)
        text = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for i, bgr in enumerate(frames):
            t = 1000 + i * 0.04
            stamp = {"sec": int(t), "nanosec": round((t - int(t)) * 1e9)}
            png = cv2.imencode(".png", bgr)[1].tobytes()
            for topic in ["/left/image/compressed", "/right/image/compressed"]:
                w.write_message(
                    topic=topic,
                    schema=image,
                    message={"header": {"stamp": stamp, "frame_id": "gel"}, "format": "png",
                             "data": png},
                    log_time=round(t * 1e9),
                    publish_time=round(t * 1e9),
                )
            w.write_message(topic="/chatter", schema=text, message={"data": f"hi {i}"},
                            log_time=round(t * 1e9), publish_time=round(t * 1e9))
        w.finish()
    both = cli("features", str(bag), check=False)
    assert both.returncode != 0
    assert "/left/image/compressed" in both.stderr and "--topic" in both.stderr, both.stderr
    missing = cli("features", str(bag), "--topic", "/chatter", check=False)
    assert missing.returncode != 0 and "no CompressedImage or Image topic" in missing.stderr
    rows = features_rows(bag, "--topic", "/left/image/compressed")
    assert [r["sequence"] for r in rows] == list(range(len(frames)))
    assert [r["timestamp_s"] for r in rows] == pytest.approx([1000 + i * 0.04 for i in range(6)])
    got = list(tacflow.open(str(bag), topic="/right/image/compressed", bgr=True))
    assert len(got) == len(frames)
    for (frame, meta), want in zip(got, frames):
        assert np.array_equal(frame, want)
