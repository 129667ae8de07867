"""The placing controller from Python (numpy arrays or tuples in, the command out) and the
CLI's drawing as an array."""

from __future__ import annotations

import subprocess

import numpy as np

import tacflow
from conftest import cli_path, gsmini, load

IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w


def test_hold_then_descend_at_the_configured_speed():
    c = tacflow.PlacingController("tactile", hold_duration_s=0.1, descend_speed_m_s=0.004)
    dt = c.nominal_dt_s
    assert abs(dt - 1 / 200) < 1e-12 and c.state == "hold" and c.source == "tactile"
    cmd = c.step(IDENTITY_Q, np.zeros(6), tactile=(0.0, 0.0), dt=dt)
    assert cmd.state == "hold" and not cmd.twist_ee.any() and cmd.gripper == "closed"
    seen = [cmd]
    for _ in range(40):
        # Curl, Diff and their capture time (s, the controller's clock): fresh samples.
        seen.append(c.step(np.eye(3), (0, 0, 0, 0, 0, 0), tactile=(0.0, 0.0, c.time_s + dt)))
        if seen[-1].state == "descend":
            break
    cmd = seen[-1]
    assert cmd.state == "descend", [s.state for s in seen]
    (from_, to, time_s, cause), = [t for s in seen for t in s.transitions]
    assert (from_, to) == ("hold", "descend") and "ReferencesTaken" in cause
    # Descend: straight down along base -z at the configured speed, no rotation.
    np.testing.assert_allclose(cmd.twist_base, [0, 0, -0.004, 0, 0, 0], atol=1e-12)
    assert cmd.stop_reason is None and cmd.to_dict()["state"] == "descend"
    c.reset()
    assert c.state == "hold" and c.time_s == 0.0


def test_pair_features_feed_the_controller(gsmini_ref, gsmini_press):
    a = tacflow.MarkerTracker(gsmini_ref).process(gsmini_press)
    b = tacflow.MarkerTracker(gsmini_ref).process(gsmini_ref)
    pair = tacflow.pair_features(a, b)
    c = tacflow.PlacingController("tactile")
    cmd = c.step(IDENTITY_Q, np.zeros(6), tactile=pair)
    assert cmd.state == "hold" and not cmd.is_fault


def test_ft_baseline_and_bad_dt():
    c = tacflow.PlacingController("ft")
    assert c.step(IDENTITY_Q, np.zeros(6)).state == "hold"
    # Time running backwards is refused.
    cmd = c.step(IDENTITY_Q, np.zeros(6), dt=-1.0)
    assert cmd.state == "fault" and "dt" in cmd.stop_reason.lower() and cmd.is_fault
    # Latched until reset.
    assert c.step(IDENTITY_Q, np.zeros(6)).state == "fault"


def test_annotate_is_the_cli_drawing(tmp_path, gsmini_ref):
    out = tmp_path / "out"
    subprocess.run(
        [
            str(cli_path()), "annotate", "-q", "--arrow-scale", "8",
            "-r", str(gsmini(0)), str(gsmini(100)), "-o", str(out),
        ],
        check=True,
        capture_output=True,
    )
    (png,) = sorted(out.glob("*.png"))
    cli = load(png)
    frame = load(gsmini(100))
    f = tacflow.MarkerTracker(gsmini_ref).process(frame)
    drawn = tacflow.annotate(frame, f, name=gsmini(100).name, arrow_scale=8.0)
    h, w = frame.shape[:2]
    # The band under the frame holds the text; the frame keeps its width.
    assert drawn.shape == cli.shape and drawn.shape[0] > h and drawn.shape[1] == w
    assert drawn.dtype == np.uint8
    assert (drawn[:h] != frame).any(axis=2).sum() > 500  # arrows are drawn
    # Nothing but arrows is drawn over the frame: it is pixel for pixel the CLI's. The band
    # prints the tracking time, which differs run to run.
    np.testing.assert_array_equal(drawn[:h], cli[:h])


def test_annotate_pair_side_by_side(gsmini_ref, gsmini_press):
    a = tacflow.MarkerTracker(gsmini_ref).process(gsmini_press)
    b = tacflow.MarkerTracker(gsmini_ref).process(gsmini_ref)
    img = tacflow.annotate_pair(gsmini_press, a, gsmini_ref, b, tacflow.pair_features(a, b))
    assert img.shape[1] == 640 and img.shape[0] > 240  # side by side, band below


def sliding_contact_frames(ref: np.ndarray, n: int) -> list[np.ndarray]:
    """The reference with a tinted disc (a press's shading change, levels R, G, B) that slides
    4 px a frame to the right while the gel (its dots) stays at rest: an object sliding over
    the gel."""
    h, w, _ = ref.shape
    yy, xx = np.mgrid[0:h, 0:w]
    tint = np.array([24, -16, 12], dtype=np.int16)
    frames = []
    for k in range(n):
        inside = (xx - (110 + 4 * k)) ** 2 + (yy - 120) ** 2 <= 60**2
        f = ref.astype(np.int16)
        f[inside] += tint
        frames.append(np.clip(f, 0, 255).astype(np.uint8))
    return frames


def test_gross_slip_stops_a_placing_when_asked(gsmini_ref):
    tracker = tacflow.MarkerTracker(gsmini_ref)
    frames = [tracker.process(f) for f in sliding_contact_frames(gsmini_ref, 8)]
    assert all(f.in_contact for f in frames)
    # The footprint slides against a gel at rest: gross slip once it slid half a spacing.
    assert not frames[0].gross_slip and frames[0].slip_px is None
    slipping = next(f for f in frames if f.gross_slip)
    assert slipping.slip_px >= 0.5 * tracker.spacing_px
    still = tacflow.MarkerTracker(gsmini_ref).process(gsmini_ref)
    pair = tacflow.pair_features(slipping, still)
    assert pair.gross_slip and pair.frames_clear
    assert not tacflow.pair_features(frames[0], still).gross_slip

    def descending(**kw) -> tacflow.PlacingController:
        c = tacflow.PlacingController("ft", hold_duration_s=0.02, **kw)
        for _ in range(20):
            if c.step(IDENTITY_Q, np.zeros(6)).state == "descend":
                return c
        raise AssertionError("never left hold")

    # Off by default: the slipping sample changes nothing.
    c = descending()
    assert c.step(IDENTITY_Q, np.zeros(6), tactile=pair).state == "descend"
    # On: a latched fault of kind GrossSlip with zero velocity.
    c = descending(stop_on_gross_slip=True)
    cmd = c.step(IDENTITY_Q, np.zeros(6), tactile=(0.0, 0.0))
    assert cmd.state == "descend"
    cmd = c.step(IDENTITY_Q, np.zeros(6), tactile=pair)
    assert cmd.state == "fault" and cmd.is_fault and cmd.stop_kind == "GrossSlip"
    assert not cmd.twist_ee.any()
    assert c.step(IDENTITY_Q, np.zeros(6)).state == "fault"
