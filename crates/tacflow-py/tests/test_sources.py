"""Frame sources: `for frame, meta in tacflow.open(...)` over files, folders and patterns.

Videos, recordings, streams and cameras: test_io_sources.py.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import tacflow
from conftest import gsmini, samples_dir


def test_folder_in_order_with_meta(tmp_path):
    for i in (5, 3, 4):
        shutil.copy(gsmini(i), tmp_path / f"f_{i}.png")
    (tmp_path / "notes.txt").write_text("not a frame")
    src = tacflow.open(tmp_path)
    assert len(src) == 3
    got = list(src)
    assert [m["name"].rsplit("/", 1)[1] for _, m in got] == ["f_3.png", "f_4.png", "f_5.png"]
    assert [m["sequence"] for _, m in got] == [0, 1, 2]
    ts = [m["timestamp_s"] for _, m in got]
    assert ts == sorted(ts) and all(t >= 0 for t in ts)
    assert ts[-1] <= tacflow.monotonic_s()
    assert all(m["dropped_before"] == 0 for _, m in got)
    for frame, _ in got:
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
        assert frame.flags["C_CONTIGUOUS"] and frame.flags["WRITEABLE"]


def test_pattern_list_and_pathlike():
    d = samples_dir() / "gelslim-ball-press"
    pat = list(tacflow.open(str(d / "sample_1*.jpg")))
    assert len(pat) == len(list(d.glob("sample_1*.jpg"))) > 0
    two = list(tacflow.open([gsmini(1), str(gsmini(2))]))
    assert [m["name"] for _, m in two] == [str(gsmini(1)), str(gsmini(2))]
    assert two[0][0].shape == (240, 320, 3)
    bgr, _ = next(iter(tacflow.open(gsmini(1), bgr=True)))
    np.testing.assert_array_equal(bgr[:, :, ::-1], two[0][0])


def test_meta_flows_into_the_tactile_frame():
    ref, _ = next(iter(tacflow.open(gsmini(0))))
    t = tacflow.MarkerTracker(ref)
    frame, meta = next(iter(tacflow.open(gsmini(100))))
    f = t.process(frame, meta)
    assert f.timestamp_s == meta["timestamp_s"] and f.name == meta["name"]
    d = f.to_dict()
    assert d["frame"] == str(gsmini(100)) and d["timestamp_s"] == meta["timestamp_s"]
    assert d["sequence"] == 0 and d["dropped_before"] == 0
    assert t.process(frame).timestamp_s is None


def test_missing_and_unreadable(tmp_path):
    with pytest.raises(tacflow.SourceError, match="no such file"):
        tacflow.open(tmp_path / "nothing.png")
    with pytest.raises(OSError):
        tacflow.open(tmp_path / "nothing.png")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no PNG or JPEG") as e:
        tacflow.open(empty)
    assert str(empty) in str(e.value)
    # A text file is neither an image nor a video (ffmpeg would render it as frames).
    notes = tmp_path / "readme.txt"
    notes.write_text("not a video\n")
    with pytest.raises(ValueError, match="is not an image or a video"):
        tacflow.open(notes)
    with pytest.raises(ValueError, match="pattern matches no"):
        tacflow.open(tmp_path / "*.png")
    # A truncated PNG in the middle of a folder: the frames before it, then an error naming it.
    shutil.copy(gsmini(1), tmp_path / "a.png")
    (tmp_path / "b.png").write_bytes(gsmini(2).read_bytes()[:500])
    it = iter(tacflow.open(tmp_path))
    next(it)
    with pytest.raises(tacflow.InvalidInputError, match="b.png"):
        next(it)


def test_len_after_close_does_not_answer(tmp_path):
    for i in range(3):
        shutil.copy(gsmini(i), tmp_path / f"f{i}.png")
    src = tacflow.open(tmp_path)
    assert len(src) == 3
    next(src)
    assert len(src) == 2
    src.close()
    with pytest.raises(TypeError, match="closed"):
        len(src)
    assert next(src, None) is None
    assert list(src) == []


def test_an_impossible_raw_stdin_size_is_refused_before_anything_is_allocated():
    for size in [(100000, 100000), (65535, 65535), (2**32 - 1, 2**32 - 1)]:
        with pytest.raises((ValueError, OverflowError)):
            tacflow.open("-", stdin_rgb=size)
