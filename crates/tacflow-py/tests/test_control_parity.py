"""Issue 32: the Python controller refuses what the Rust controller refuses, with the same
fault, and repairs nothing on the way in.

The parity cases (every refusal class of crates/tacflow-control/tests/it/hardening.rs) live
in ``control_parity_cases.py`` so the ROS 2 controller node can run them too; here they drive
``tacflow.PlacingController``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tacflow
from control_parity_cases import CASES, DT, IDENTITY_Q, Outcome, Rig, Step, replace


def make(source: str, **settings):
    """A fresh Python controller, driven with exactly the case's inputs."""
    c = tacflow.PlacingController(source, **settings)

    def drive(s: Step) -> Outcome:
        cmd = c.step(
            s.ee_in_base, s.ft_raw, tactile=s.tactile, time_s=s.time_s, ft_stamp_s=s.ft_stamp_s
        )
        return Outcome(
            state=cmd.state,
            stop_kind=cmd.stop_kind,
            stop_reason=cmd.stop_reason,
            refused_kind=cmd.refused_kind,
            twist_ee=tuple(map(float, cmd.twist_ee)),
            twist_base=tuple(map(float, cmd.twist_base)),
            open_gripper=cmd.open_gripper,
            transition_causes=tuple(t[3] for t in cmd.transitions),
            residual=None if cmd.residual is None else tuple(cmd.residual),
        )

    return drive


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_the_python_controller_ends_as_the_rust_one(case):
    case.run(make)


def test_the_cases_cover_every_test_of_hardening_rs():
    # A refusal class added to hardening.rs without a parity case fails here.
    import re

    from conftest import REPO_ROOT

    text = (REPO_ROOT / "crates/tacflow-control/tests/it/hardening.rs").read_text()
    rust_tests = set(re.findall(r"#\[test\]\s*fn (\w+)", text))
    assert rust_tests, "no tests found in hardening.rs"
    assert rust_tests <= {c.mirrors for c in CASES}, rust_tests - {c.mirrors for c in CASES}


def _descending(source: str = "ft"):
    """A controller 150 steps in (Descend) on the case rig, and the rig."""
    rig = Rig(12)
    drive = make(source)
    for _ in range(150):
        out = drive(rig.inputs(0.0, rig.tactile(0.0, 0.0) if source == "tactile" else None))
    assert out.state == "descend", out
    return drive, rig


def test_a_quaternion_reaches_the_controller_unnormalised():
    # On main the face normalised it: (0, 0, 0, 1.7) kept descending.
    for q in [(0, 0, 0, 1.7), (0.3, 0, 0, 1.2), (0, 0, 0, 0.5), np.array([0, 0, 0, 1 + 2e-6])]:
        drive, rig = _descending()
        out = drive(replace(rig.inputs(0.0), ee_in_base=q))
        assert out.stop_kind == "NonUnitRotation" and out.state == "fault", (q, out)
    # Inside the controller's tolerance: accepted, as from Rust.
    tol = tacflow.PlacingController.UNIT_QUATERNION_TOLERANCE
    assert tol == 1e-6
    drive, rig = _descending()
    out = drive(replace(rig.inputs(0.0), ee_in_base=(0, 0, 0, 1 + 0.9 * tol)))
    assert out.state == "descend" and out.stop_kind is None, out


def test_a_matrix_is_judged_by_the_quaternion_tolerance():
    tol = tacflow.PlacingController.UNIT_QUATERNION_TOLERANCE
    # One axis stretched so that the quaternion scaling it alike has norm 1 +- 0.9 tol
    # (accepted) or 1 +- 1.1 tol (refused): the same line as for a quaternion.
    for sign in (1, -1):
        for frac, accepted in [(0.9, True), (1.1, False)]:
            n = 1 + sign * frac * tol
            m = np.diag([1.0, n * n, 1.0])
            drive, rig = _descending()
            out = drive(replace(rig.inputs(0.0), ee_in_base=m))
            if accepted:
                assert out.state == "descend" and out.stop_kind is None, (n, out)
            else:
                assert out.stop_kind == "NonUnitRotation", (n, out)
                got = float(out.stop_reason.rsplit("norm", 1)[1].strip(" )"))
                assert abs(got - n) < 1e-12, (n, out.stop_reason)


def test_a_rotation_matrix_drives_as_its_quaternion():
    # Rounding of float64 forward kinematics changes nothing: the same commands as the
    # quaternion, to rounding.
    x, y, z, w = 0.03, -0.02, 0.2, 1.0
    n = math.sqrt(x * x + y * y + z * z + w * w)
    q = np.array([x, y, z, w]) / n
    x, y, z, w = q
    m = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    outs = []
    for ee in (q, m, m.tolist(), tuple(map(tuple, m))):
        rig = Rig(13, ee=ee)
        drive = make("ft")
        outs.append([drive(rig.inputs(0.0)) for _ in range(150)])
    for other in outs[1:]:
        for a, b in zip(outs[0], other):
            assert a.state == b.state and a.stop_kind == b.stop_kind
            np.testing.assert_allclose(b.twist_base, a.twist_base, atol=1e-15)


def test_numbers_are_taken_as_given_or_refused():
    c = tacflow.PlacingController("ft")
    ok = c.step(IDENTITY_Q, np.zeros(6))
    assert ok.state == "hold"
    # Real numbers of any kind are taken: ints, numpy integers and float32.
    c.step((0, 0, 0, 1), np.zeros(6, np.float32), time_s=DT)
    c.step(np.array([0, 0, 0, 1], np.int64), [0, 0, 0, 0, 0, 0], time_s=2 * DT)
    assert c.step(np.eye(3, dtype=np.float32), np.zeros(6), time_s=3 * DT).state == "hold"
    # What a conversion would have repaired quietly is refused (and the clock does not move).
    bad = [
        # A column: numpy's float() takes size-1 arrays, so each row passed as a number.
        (dict(ft_raw=np.zeros((6, 1))), "1 dimension"),
        (dict(ft_raw=np.zeros(6, complex)), "real numbers"),  # float() drops the imaginary part
        (dict(ft_raw=[0, 0, 1j, 0, 0, 0]), "real number"),
        (dict(ft_raw=[True, 0, 0, 0, 0, 0]), "real number"),  # bool is no force
        (dict(ft_raw=np.zeros(6, bool)), "real numbers"),
        (dict(ft_raw="000000"), "sequence of numbers"),
        (dict(ft_raw=[0, 0, "1", 0, 0, 0]), "real number"),
        (dict(ee_in_base=np.zeros((4, 1))), "3x3"),
        (dict(ee_in_base=np.eye(3)[None]), "shape"),
        (dict(ee_in_base=[[1, 0, 0], [0, 1, 0]]), "3x3"),
        (dict(ee_in_base=[[1, 0, 0], [0, 1, 0], [0, 0, True]]), "real number"),
        (dict(ee_in_base=(0, 0, 0, np.complex128(1))), "real number"),
        (dict(tactile=(0.0, True)), "real number"),
        (dict(tactile=(0.0, 0.0, 1j)), "real number"),
        (dict(time_s=True), "time_s"),
        (dict(time_s=np.complex128(4 * DT)), "time_s"),
        (dict(dt=np.array([DT])), "dt"),
        (dict(ft_stamp_s="0.02"), "ft_stamp_s"),
        (dict(time_s=4 * DT, dt=DT), "not both"),  # one of them would be ignored
    ]
    for kwargs, match in bad:
        args = dict(ee_in_base=IDENTITY_Q, ft_raw=np.zeros(6))
        args.update(kwargs)
        with pytest.raises(tacflow.InvalidInputError, match=match):
            c.step(**args)
        assert c.time_s == 3 * DT and c.state == "hold", kwargs
    # The next step without a time follows the last accepted one.
    assert c.step(IDENTITY_Q, np.zeros(6)).time_s == pytest.approx(4 * DT, abs=1e-15)


def test_tactile_numbers_are_float32_and_beyond_it_a_fault():
    # Beyond float32's range a Curl is infinite in the controller: the non-finite fault, not a
    # value clamped or dropped.
    drive, rig = _descending("tactile")
    s = rig.inputs(0.0)
    out = drive(replace(s, tactile=(1e39, 0.0, s.time_s)))
    assert out.stop_kind == "InvalidInput" and out.stop_reason.endswith("tactile"), out


def test_a_pair_features_sample_can_carry_its_capture_time(gsmini_ref, gsmini_press):
    a = tacflow.MarkerTracker(gsmini_ref).process(gsmini_press)
    b = tacflow.MarkerTracker(gsmini_ref).process(gsmini_ref)
    pair = tacflow.pair_features(a, b)
    c = tacflow.PlacingController("tactile")
    # With a capture time 10 s old it is refused as stale, as the Rust controller refuses a
    # TactileSample captured then; without one it is taken as captured now (accepted).
    cmd = c.step(IDENTITY_Q, np.zeros(6), tactile=(pair, 0.0), time_s=10.0)
    assert cmd.refused_kind == "Stale" and "old on arrival" in cmd.refused, cmd.refused
    assert cmd.to_dict()["refused_kind"] == "Stale"
    assert c.step(IDENTITY_Q, np.zeros(6), tactile=pair, time_s=10.005).refused_kind is None
    with pytest.raises(tacflow.InvalidInputError, match="real number"):
        c.step(IDENTITY_Q, np.zeros(6), tactile=(pair, "now"), time_s=10.01)
