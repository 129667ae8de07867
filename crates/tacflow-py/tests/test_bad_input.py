"""Bad input gives a clear Python exception (a ValueError for a wrong array), never a crash or a
silently wrong number."""

from __future__ import annotations

import numpy as np
import pytest

import tacflow


@pytest.fixture(scope="module")
def tracker(gsmini_ref):
    return tacflow.MarkerTracker(gsmini_ref)


@pytest.mark.parametrize(
    "bad, words",
    [
        (np.zeros((240, 320, 3), np.float32), "dtype uint8"),
        (np.zeros((240, 320, 3), np.uint16), "dtype uint8"),
        (np.zeros((240, 320), np.uint8), "shape (H, W, 3)"),
        (np.zeros((240, 320, 4), np.uint8), "shape (H, W, 3)"),
        (np.zeros((240, 320, 3, 1), np.uint8), "shape (H, W, 3)"),
        (np.zeros((0, 320, 3), np.uint8), "empty"),
        ([[[0, 0, 0]]], "numpy array"),
        ("frame.png", "numpy array"),
        (None, "numpy array"),
    ],
)
def test_wrong_arrays_are_value_errors(tracker, bad, words):
    with pytest.raises(ValueError, match=None) as e:
        tracker.process(bad)
    assert isinstance(e.value, tacflow.TacflowError)
    assert isinstance(e.value, tacflow.InvalidInputError)
    assert words in str(e.value)


def test_a_masked_array_is_refused_not_read_without_its_mask(tracker, gsmini_press):
    masked = np.ma.masked_array(gsmini_press, mask=np.zeros_like(gsmini_press, bool))
    masked.mask[:10] = True
    with pytest.raises(tacflow.InvalidInputError, match="masked array"):
        tracker.process(masked)
    with pytest.raises(tacflow.InvalidInputError, match="masked array"):
        tacflow.MarkerTracker(masked)
    # Its data is a plain array, read as usual.
    assert tracker.process(masked.data).matched > 0


def test_wrong_size_names_both_sizes(tracker, gsmini_press):
    with pytest.raises(tacflow.InvalidInputError) as e:
        tracker.process(np.ascontiguousarray(gsmini_press[:200, :300]))
    assert "300x200" in str(e.value) and "320x240" in str(e.value)


def test_failed_frame_leaves_the_tracker_usable(tracker, gsmini_ref, gsmini_press):
    first = tacflow.MarkerTracker(gsmini_ref).process(gsmini_press)
    tracker.reset()
    with pytest.raises(ValueError):
        tracker.process(np.zeros((10, 10, 3), np.uint8))
    again = tracker.process(gsmini_press)
    assert again.index == 0 and again.to_dict(markers=False)["curl"] == first.curl


def test_reference_without_markers_says_so():
    blank = np.full((240, 320, 3), 128, np.uint8)
    with pytest.raises(tacflow.InvalidInputError, match="no markers"):
        tacflow.MarkerTracker(blank)


def test_tiny_reference_is_refused():
    with pytest.raises(tacflow.InvalidInputError, match="too small"):
        tacflow.MarkerTracker(np.zeros((4, 4, 3), np.uint8))


def test_bad_backend_name(gsmini_ref):
    with pytest.raises(ValueError, match="backend"):
        tacflow.MarkerTracker(gsmini_ref, backend="cuda")


def test_blank_frame_is_flagged_not_a_number(tracker):
    f = tracker.process(np.zeros((240, 320, 3), np.uint8))
    assert "no_markers" in f.flags and not f.is_clear
    assert f.curl is None and f.mean_displacement_px is None
    assert np.isnan(f.marker_curl).all()
    tracker.reset()


def test_bad_meta(tracker, gsmini_ref):
    with pytest.raises(ValueError, match="timestamp_s"):
        tracker.process(gsmini_ref, {"timestamp_s": float("nan")})
    with pytest.raises(ValueError, match="timestamp_s"):
        tracker.process(gsmini_ref, {"timestamp_s": "soon"})
    with pytest.raises(ValueError, match="mapping"):
        tracker.process(gsmini_ref, 3)
    tracker.reset()


def test_strided_and_fortran_views_give_the_contiguous_result(gsmini_ref, gsmini_press):
    want = tacflow.MarkerTracker(gsmini_ref).process(gsmini_press).to_dict(markers=True)
    # A view into a larger array (rows and columns strided), and a Fortran-ordered copy.
    big = np.zeros((480, 640, 3), np.uint8)
    big[::2, ::2] = gsmini_press
    big_ref = np.zeros((480, 640, 3), np.uint8)
    big_ref[::2, ::2] = gsmini_ref
    for ref, frame in [
        (big_ref[::2, ::2], big[::2, ::2]),
        (np.asfortranarray(gsmini_ref), np.asfortranarray(gsmini_press)),
        # Negative channel stride: a BGR copy viewed back as RGB.
        (gsmini_ref[:, :, ::-1].copy()[:, :, ::-1], gsmini_press[:, :, ::-1].copy()[:, :, ::-1]),
    ]:
        assert not frame.flags["C_CONTIGUOUS"]
        got = tacflow.MarkerTracker(ref).process(frame).to_dict(markers=True)
        for k in ("elapsed_ms", "stage_ms"):
            got.pop(k), want.pop(k, None)
        assert got == {k: v for k, v in want.items() if k not in ("elapsed_ms", "stage_ms")}


def test_read_only_frames_are_read_in_place(gsmini_ref):
    # Read-only arrays (e.g. a memory-mapped recording) are read where they are, untouched.
    frame = gsmini_ref.copy()
    frame.setflags(write=False)
    t = tacflow.MarkerTracker(frame)
    t.process(frame)
    assert not frame.flags["WRITEABLE"]


def test_controller_rejects_malformed_vectors_but_not_nan():
    c = tacflow.PlacingController()
    with pytest.raises(ValueError, match="6 numbers"):
        c.step((0, 0, 0, 1), (0, 0, 0))
    with pytest.raises(ValueError, match="3x3"):
        c.step(np.eye(4), np.zeros(6))
    with pytest.raises(ValueError, match="tactile"):
        c.step((0, 0, 0, 1), np.zeros(6), tactile=(1.0,))
    with pytest.raises(ValueError, match="source"):
        tacflow.PlacingController("wrench")
    with pytest.raises(ValueError, match="control_rate_hz"):
        tacflow.PlacingController(control_rate_hz=0.0)
    # A NaN reading is data, not a programming error: the controller faults with a reason.
    cmd = c.step((0, 0, 0, 1), [float("nan")] * 6)
    assert cmd.state == "fault" and cmd.is_fault and "non-finite" in cmd.stop_reason
    assert not cmd.twist_ee.any()


def test_annotate_rejects_a_picture_too_small(gsmini_ref, gsmini_press):
    f = tacflow.MarkerTracker(gsmini_ref).process(gsmini_press)
    with pytest.raises(ValueError, match="smaller"):
        tacflow.annotate(np.zeros((20, 20, 3), np.uint8), f)
    with pytest.raises(ValueError, match="arrow scale"):
        tacflow.annotate(gsmini_press, f, arrow_scale=-1.0)
