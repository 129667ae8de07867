"""The Python package gives the Rust API's numbers, exactly, on the shared real frames.

The Rust side is `tacflow features --markers` (the CLI on the core tracker); the Python side is
MarkerTracker.process over tacflow.open. Only the wall times may differ.
"""

from __future__ import annotations

import math

import numpy as np

import tacflow
from conftest import gsmini, run_features, samples_dir

TIMING_KEYS = {"elapsed_ms", "stage_ms"}
# What the CLI's frame source adds to a line (sequence number, capture time, drops, latency):
# facts about how the CLI read the file, not tracker output, so to_dict() does not carry them.
SOURCE_KEYS = {"sequence", "timestamp_s", "dropped_before", "latency_ms"}


def strip_timing(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in TIMING_KEYS | SOURCE_KEYS}


def python_features(reference, frames, **tracker_args) -> list[tacflow.TactileFrame]:
    ref = next(iter(tacflow.open(reference)))[0]
    tracker = tacflow.MarkerTracker(ref, **tracker_args)
    return [tracker.process(f, meta) for f, meta in tacflow.open(frames)]


def check_equal(rust: list[dict], py: list[tacflow.TactileFrame]) -> None:
    assert len(rust) == len(py) > 0
    for r, p in zip(rust, py):
        d = p.to_dict(frame=r["frame"])
        # Everything but the timings and the source fields (how each side read the file) must
        # match exactly, keys and values.
        assert strip_timing(d) == strip_timing(r), r["frame"]
        # The numpy views carry the same numbers as the dict.
        ms = r["markers"]
        assert p.curl == r["curl"] and p.divergence == r["divergence"]
        if r["mean_displacement_px"] is None:
            assert p.mean_displacement_px is None
        else:
            np.testing.assert_array_equal(p.mean_displacement_px, r["mean_displacement_px"])
        assert (p.matched, p.inferred, p.missing) == (r["matched"], r["inferred"], r["missing"])
        assert p.flags == r["flags"]
        np.testing.assert_array_equal(p.reference_px, [m["reference_px"] for m in ms])
        np.testing.assert_array_equal(p.position_px, [m["position_px"] for m in ms])
        np.testing.assert_array_equal(p.displacement_px, [m["displacement_px"] for m in ms])
        codes = {"matched": tacflow.MATCHED, "inferred": tacflow.INFERRED, "missing": tacflow.MISSING}
        np.testing.assert_array_equal(p.state, [codes[m["state"]] for m in ms])
        curl = [math.nan if m["curl"] is None else m["curl"] for m in ms]
        np.testing.assert_array_equal(p.marker_curl, curl)
        div = [math.nan if m["divergence"] is None else m["divergence"] for m in ms]
        np.testing.assert_array_equal(p.marker_divergence, div)
        check_contact(r, p)


# Contact and slip: each attribute and the CLI key it equals.
CONTACT_SCALARS = {
    "in_contact": "in_contact",
    "contact_area_px2": "contact_area_px2",
    "contact_orientation_rad": "contact_orientation_rad",
    "contact_shading": "contact_shading",
    "contact_markers": "contact_markers",
    "stick_ratio": "stick_ratio",
    "slip_score": "slip_score",
    "slip_px": "slip_px",
    "partial_slip": "partial_slip",
    "gross_slip": "gross_slip",
    "contact_curl": "contact_curl",
    "contact_divergence": "contact_divergence",
}
CONTACT_PAIRS = ("contact_centroid_px", "contact_axes_px")


def check_contact(r: dict, p: tacflow.TactileFrame) -> None:
    """The contact attributes carry the CLI's numbers (as the dict's f32 values widened)."""
    for attr, key in CONTACT_SCALARS.items():
        assert getattr(p, attr) == r[key], (r["frame"], attr, getattr(p, attr), r[key])
    for key in CONTACT_PAIRS:
        got = getattr(p, key)
        if r[key] is None:
            assert got is None, (r["frame"], key)
        else:
            assert got.shape == (2,) and got.dtype == np.float64
            np.testing.assert_array_equal(got, r[key])
    mask = p.contact_mask
    assert mask.dtype == np.bool_ and mask.ndim == 2
    # The mask's cells make up the reported area.
    assert int(mask.sum()) * p.contact_cell_px**2 == r["contact_area_px2"], r["frame"]


def test_gsmini_sequence_equals_rust_tracking():
    frames = [gsmini(i) for i in range(0, 219, 3)]
    rust = run_features(gsmini(0), frames)
    py = python_features(gsmini(0), frames)
    check_equal(rust, py)
    # The press is really in there: Curl and motion are not all zero.
    assert max(abs(p.curl) for p in py if p.curl is not None) > 0
    assert max(np.abs(p.mean_displacement_px).max() for p in py) > 2.0
    # And so is the contact: none before the indenter arrives (frame 55), one on frames 70-140,
    # centred inside the frame, with its stick analysis.
    by_index = {i: p for i, p in zip(range(0, 219, 3), py)}
    assert not any(by_index[i].in_contact for i in range(0, 56, 3))
    for i in range(72, 141, 3):
        f = by_index[i]
        assert f.in_contact and f.contact_area_px2 > 0, i
        x, y = f.contact_centroid_px
        assert 0 <= x < 320 and 0 <= y < 240, i
        assert f.contact_markers >= 4 and f.stick_ratio is not None, i


def test_gsmini_without_tracking_equals_rust():
    frames = [gsmini(i) for i in (60, 100, 140, 180)]
    rust = run_features(gsmini(0), frames, "--no-tracking")
    py = python_features(gsmini(0), frames, track=False)
    check_equal(rust, py)


def test_gelslim_presses_equal_rust():
    d = samples_dir() / "gelslim-ball-press"
    frames = sorted(d.glob("sample_*.jpg"))[:12]
    rust = run_features(d / "ref.jpg", frames, "--no-tracking")
    py = python_features(d / "ref.jpg", frames, track=False)
    check_equal(rust, py)


def test_to_dict_without_markers_has_no_marker_list(gsmini_ref, gsmini_press):
    t = tacflow.MarkerTracker(gsmini_ref)
    f = t.process(gsmini_press)
    d = f.to_dict(markers=False)
    assert "markers" not in d and d["frame"] is None
    assert len(f.to_dict()["markers"]) == t.marker_count == len(f)


def test_calibration_properties(gsmini_ref):
    t = tacflow.MarkerTracker(gsmini_ref)
    # The samples README: spacing about 31 px, dot diameter about 11 px, 8 x 10 markers.
    assert 25 < t.spacing_px < 37
    assert 7 < t.dot_diameter_px < 15
    assert 60 <= t.marker_count <= 80
    assert t.reference_px.shape == (t.marker_count, 2)
    assert (t.width, t.height) == (320, 240)
    assert t.backend == "cpu"


def test_pair_features_are_the_core_formula(gsmini_ref, gsmini_press):
    a = tacflow.MarkerTracker(gsmini_ref).process(gsmini_press)
    b = tacflow.MarkerTracker(gsmini_ref).process(gsmini_ref)
    p = tacflow.pair_features(a, b)
    za, zb = a.mean_displacement_px[1], b.mean_displacement_px[1]
    assert math.isclose(p.diff_px, np.float32(za) - np.float32(zb), rel_tol=1e-6)
    assert p.curl_second == -b.curl
    q = tacflow.pair_features(a, b, mirror_second=False)
    assert q.curl_second == b.curl and q.diff_px == p.diff_px
    assert set(p.to_dict()) == {"diff_px", "curl", "curl_first", "curl_second"}
