"""The refusal classes of ``crates/tacflow-control/tests/it/hardening.rs`` as replayable
cases, so that every face of the controller can be held to the Rust controller's answers
(issue 32): the Python ``PlacingController`` (``test_control_parity.py``) now, the ROS 2
controller node once it exists.

A face is driven through two callables, so the cases know nothing of how it is called:

- ``make(source, **settings)`` builds a fresh controller (``source`` "ft" or "tactile",
  ``settings`` keyword settings as ``tacflow.PlacingController`` names them) and returns
  ``drive``; it raises ``ValueError`` (or a subclass) naming the setting for a configuration
  the controller refuses (``CONFIG_CASES``);
- ``drive(step: Step) -> Outcome`` runs one control step with exactly these inputs.

Every case mirrors one test of ``hardening.rs`` (``Case.mirrors``) with the same rig: EE
upright, a constant F/T offset plus small seeded noise (a live sensor), everything stamped on
one clock advancing 5 ms a step from 10 s, tactile samples every 10th step. The cases assert
the same fault (the Rust ``StopReason`` variant, and the value the Rust test checks) and the
same refusals (``SampleRefusal`` variants). Units: s, N, N m, m/s, rad/s, px.
"""

from __future__ import annotations

import math
import random
import re
import struct
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

DT = 1.0 / 200.0
IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w


@dataclass(frozen=True)
class Step:
    """One control step's inputs, all stamped on one monotonic clock (s)."""

    time_s: float
    #: Quaternion (x, y, z, w) or a 3x3 matrix (rows), EE in the base frame.
    ee_in_base: Sequence
    #: Raw F/T reading, sensor frame: fx, fy, fz (N), tx, ty, tz (N m).
    ft_raw: tuple
    ft_stamp_s: float
    #: (curl, diff_px, captured_s) of a tactile sample that arrived since the last step.
    tactile: Optional[tuple] = None


@dataclass(frozen=True)
class Outcome:
    """What a face reports for one step."""

    state: str
    #: The Rust ``StopReason`` variant name, or None.
    stop_kind: Optional[str]
    #: The stop reason in words (the Rust ``Display``), or None.
    stop_reason: Optional[str]
    #: The Rust ``SampleRefusal`` variant of this step's tactile sample, or None.
    refused_kind: Optional[str]
    #: (vx, vy, vz, wx, wy, wz), EE frame, m/s and rad/s.
    twist_ee: tuple
    #: The same in the base frame.
    twist_base: tuple
    open_gripper: bool
    #: The causes of this step's transitions ("Settled", "PlaceTimeout", "fault: ...").
    transition_causes: tuple = ()
    #: [Diff px, Curl] (tactile) or [tau_x, tau_y] N m (F/T), or None.
    residual: Optional[tuple] = None


Drive = Callable[[Step], Outcome]
Make = Callable[..., Drive]


class Rig:
    """The rig of ``hardening.rs``: EE upright (or ``ee``), the default F/T mount (sensor axes
    those of the EE, so a base F_z at the force application point reads as F_z with no
    torque), a constant offset and seeded noise of 0.02 N and 0.0002 N m."""

    OFFSET = (0.3, -0.2, -7.5, 0.01, -0.02, 0.0)

    def __init__(self, seed: int, ee: Sequence = IDENTITY_Q):
        self.k = 0
        self.rng = random.Random(seed)
        self.ee = ee

    def now(self) -> float:
        return 10.0 + self.k * DT

    def inputs(self, fz_n: float, tactile: Optional[tuple] = None) -> Step:
        """The next step: base F_z of ``fz_n`` N, a tactile (curl, diff_px) captured now."""
        self.k += 1
        now = self.now()
        g = self.rng.gauss
        noise = [0.02 * g(0, 1) for _ in range(3)] + [0.0002 * g(0, 1) for _ in range(3)]
        contact = (0.0, 0.0, fz_n, 0.0, 0.0, 0.0)
        ft = tuple(o + c + n for o, c, n in zip(self.OFFSET, contact, noise))
        sample = None if tactile is None else (tactile[0], tactile[1], now)
        return Step(now, self.ee, ft, now, sample)

    def tactile(self, curl: float, diff: float) -> Optional[tuple]:
        """Every 10th step (20 Hz) a sample with small noise around (curl, diff)."""
        if self.k % 10 == 0:
            n = self.rng.gauss(0, 1)
            return (curl + 1e-4 * n, diff + 0.01 * n)
        return None


def replace(step: Step, **changes) -> Step:
    d = {k: getattr(step, k) for k in Step.__dataclass_fields__}
    d.update(changes)
    return Step(**d)


def assert_fault(out: Outcome, kind: str, what: str) -> None:
    """The Rust ``assert_fault``: latched Fault, zero twist, a fault reason of ``kind``."""
    assert out.state == "fault", f"{what}: {out}"
    assert not any(out.twist_ee) and not any(out.twist_base), f"{what}: {out}"
    assert out.stop_kind == kind, f"{what}: {out.stop_kind} ({out.stop_reason}), want {kind}"
    assert out.stop_reason, what


def number_in(text: str, after: str) -> float:
    """The number following ``after`` in ``text`` (a value the Rust message prints)."""
    m = re.search(re.escape(after) + r"\s*([-+0-9.eEinfNa]+)", text)
    assert m, f"no number after {after!r} in {text!r}"
    return float(m.group(1))


def into_place(drive: Drive, rig: Rig) -> None:
    """Hold (no contact), descend, contact at 5 N: returns once in Place."""
    state = "hold"
    for _ in range(400):
        fz = 5.0 if state == "descend" else 0.0
        out = drive(rig.inputs(fz, rig.tactile(0.0, 0.0)))
        assert out.stop_kind is None, out
        state = out.state
        if state == "place":
            return
    raise AssertionError("never reached Place")


# --- The cases, in the order of hardening.rs. ---------------------------------------------


def non_unit_quaternion(make: Make) -> None:
    # |q| = 1.7 would scale the 0.005 m/s descent to 0.0145 m/s, past the 0.01 m/s limit.
    # The others: (0.3, 0, 0, 1.2) and (0, 0, 0, 0.5); and the zero quaternion.
    for q, norm in [
        ((0.0, 0.0, 0.0, 1.7), 1.7),
        ((0.3, 0.0, 0.0, 1.2), math.hypot(0.3, 1.2)),
        ((0.0, 0.0, 0.0, 0.5), 0.5),
        ((0.0, 0.0, 0.0, 0.0), 0.0),
    ]:
        for state_steps in (0, 150):  # in Hold, and in Descend
            rig = Rig(1)
            drive = make("ft")
            for _ in range(state_steps):
                drive(rig.inputs(0.0))
            out = drive(replace(rig.inputs(0.0), ee_in_base=q))
            what = f"q {q} after {state_steps} steps"
            assert_fault(out, "NonUnitRotation", what)
            assert abs(number_in(out.stop_reason, "norm") - norm) < 1e-12, (what, out)
    # A quaternion renormalised in float32 (|q| - 1 about 1e-7) is a rotation.
    rig = Rig(1)
    drive = make("ft")
    out = drive(replace(rig.inputs(0.0), ee_in_base=(0.0, 0.0, 0.0, 1.0 + 1e-7)))
    assert out.state == "hold" and out.stop_kind is None, out


def _rotation_matrix(x: float, y: float, z: float, w: float) -> list:
    """Rows of the rotation matrix of the unit quaternion (x, y, z, w)."""
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def _matmul(a: list, b: list) -> list:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


#: A slightly tilted, turned EE (about 0.06 rad off vertical), as a unit quaternion.
_TILTED_Q = tuple(v / math.sqrt(0.03**2 + 0.02**2 + 0.2**2 + 1.0) for v in (0.03, -0.02, 0.2, 1.0))
_TILTED = _rotation_matrix(*_TILTED_Q)


def matrix_not_a_rotation(make: Make) -> None:
    # Forward kinematics handing over a wrong matrix: refused with the quaternion's fault,
    # reporting the norm of the quaternion that scales alike.
    shear = [[1.0, 1e-3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    mirror = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]
    for m, norm, what in [
        ([[2 * v for v in row] for row in _TILTED], math.sqrt(2.0), "scaled by 2"),
        (_matmul(_TILTED, mirror), 0.0, "reflection"),
        (_matmul(_TILTED, shear), 1.0 + 0.25e-3, "shear"),
        ([[0.0] * 3 for _ in range(3)], 0.0, "zero"),
    ]:
        for state_steps in (0, 150):
            rig = Rig(10, ee=_TILTED_Q)
            drive = make("ft")
            for _ in range(state_steps):
                drive(rig.inputs(0.0))
            out = drive(replace(rig.inputs(0.0), ee_in_base=m))
            assert_fault(out, "NonUnitRotation", f"{what} after {state_steps} steps")
            assert abs(number_in(out.stop_reason, "norm") - norm) < 1e-6, (what, out)
    # Rounding from forward kinematics (float32 here, about 1e-7) is a rotation: the descent
    # goes on, as fast as from the quaternion.
    f32 = [[struct.unpack("f", struct.pack("f", v))[0] for v in row] for row in _TILTED]
    for ee in (_TILTED, f32):
        rig = Rig(10, ee=ee)
        drive = make("ft")
        for _ in range(150):
            out = drive(rig.inputs(0.0))
            assert out.stop_kind is None, out
        assert out.state == "descend", out
        speed = math.sqrt(sum(v * v for v in out.twist_base[:3]))
        assert abs(speed - 0.005) < 0.005 * 2e-6, speed


def ft_spike_in_hold(make: Make) -> None:
    # One 3000 N reading in the hold does not shift the F/T offset: the mean of ~100 readings
    # would be 30 N off, so the descent would either see contact at once or never see the
    # 5 N contact.
    rig = Rig(2)
    drive = make("ft")
    state, spiked = "hold", False
    while state == "hold":
        s = rig.inputs(0.0)
        if rig.k == 40:
            ft = list(s.ft_raw)
            ft[2] += 3000.0
            s, spiked = replace(s, ft_raw=tuple(ft)), True
        state = drive(s).state
    assert spiked and state == "descend", state
    for _ in range(20):
        out = drive(rig.inputs(0.0))
        assert out.state == "descend" and out.stop_kind is None, out
    for _ in range(100):
        out = drive(rig.inputs(5.0))
        assert out.stop_kind is None, out
        if out.state == "place":
            return
    raise AssertionError(f"a 5 N contact never started placing: {out}")


def stale_tactile_never_the_reference(make: Make) -> None:
    # Only samples 10 s old during the hold: refused, no reference, a fault.
    rig = Rig(3)
    drive = make("tactile")
    refused = 0
    while True:
        s = rig.inputs(0.0)
        out = drive(replace(s, tactile=(0.3, 20.0, s.time_s - 10.0)))
        refused += out.refused_kind == "Stale"
        if out.state != "hold":
            break
    assert refused > 100, refused
    assert_fault(out, "ReferenceMissing", "stale reference")
    # Stale samples among fresh ones: the reference is the fresh ones' value, so a fresh
    # sample of that value leaves no residual (the stale ones' would leave 19 px and 0.29).
    rig = Rig(3)
    drive = make("tactile")
    state = "hold"
    while state == "hold":
        s = rig.inputs(0.0, rig.tactile(0.01, 1.0))
        if s.tactile is None:
            s = replace(s, tactile=(0.3, 20.0, s.time_s - 10.0))
        state = drive(s).state
    assert state == "descend", state
    out = drive(rig.inputs(0.0, (0.01, 1.0)))
    diff, curl = out.residual
    assert abs(curl) < 1e-3 and abs(diff) < 0.05, out


def older_sample_never_replaces_newer(make: Make) -> None:
    rig = Rig(4)
    drive = make("tactile")
    into_place(drive, rig)
    s = rig.inputs(5.0, (-0.02, 0.0))
    newest = s.tactile[2]
    out = drive(s)
    residual = out.residual
    assert out.refused_kind is None and any(out.twist_ee), out
    # Then one captured 30 ms earlier, and one with the same stamp: refused, not acted on.
    for back in (0.03, 0.0):
        out = drive(replace(rig.inputs(5.0), tactile=(0.05, -3.0, newest - back)))
        assert out.refused_kind == "OutOfOrder", out
        assert out.residual == residual, "acted on an older sample"
        assert out.twist_ee[4] > 0.0, "still turning for the newest sample"


def implausible_tactile(make: Make) -> None:
    for curl, diff in [(10.0, 0.0), (0.0, 1e30)]:
        rig = Rig(5)
        drive = make("tactile")
        into_place(drive, rig)
        moved, refusals = 0.0, 0
        for _ in range(600):
            t = rig.tactile(0.0, 0.0)
            out = drive(rig.inputs(5.0, None if t is None else (curl, diff)))
            refusals += out.refused_kind == "Implausible"
            moved = max(moved, math.sqrt(sum(v * v for v in out.twist_ee[3:])))
        assert refusals >= 50, (curl, diff, refusals)
        assert moved < 1e-9, f"turned at {moved} rad/s"


#: Configurations the controller refuses at construction: (source, settings, the setting the
#: error names), as far as a face exposes the setting (hardening.rs refuses NaN max_force_n,
#: a NaN gain, a descent faster than the speed limit, a negative tilt limit and NaN source
#: settings).
CONFIG_CASES = [
    ("ft", {"descend_speed_m_s": 0.5}, "descend_speed_m_s"),  # past the 0.01 m/s limit
    ("ft", {"control_rate_hz": float("nan")}, "control_rate_hz"),
    ("ft", {"contact_force_n": 50.0}, "contact_force_n"),  # past the 40 N force limit
    ("tactile", {"curl_to_torque_nm": float("nan")}, "curl_to_torque_nm"),
    ("tactile", {"diff_to_torque_nm_per_px": float("nan")}, "diff_to_torque_nm_per_px"),
    ("tactile", {"max_tactile_age_s": float("nan")}, "max_tactile_age_s"),
]


def invalid_configurations(make: Make) -> None:
    for source, settings, name in CONFIG_CASES:
        try:
            make(source, **settings)
        except ValueError as e:
            assert name in str(e), (settings, e)
        else:
            raise AssertionError(f"{settings} was accepted")
    make("tactile")  # the defaults are valid


def frozen_and_stale_ft(make: Make) -> None:
    # Bit-identical readings with advancing stamps: FrozenFt after 2 s.
    rig = Rig(6)
    drive = make("ft")
    frozen = rig.inputs(0.0).ft_raw
    while True:
        out = drive(replace(rig.inputs(0.0), ft_raw=frozen))
        if out.state == "fault":
            break
    assert_fault(out, "FrozenFt", "frozen")
    assert number_in(out.stop_reason, "bit-identical for") > 2.0, out
    assert rig.k * DT < 2.1, f"detected after {rig.k * DT} s"
    # A driver that stops updating the stamp: StaleFt after 0.05 s.
    rig = Rig(6)
    drive = make("ft")
    stamp = rig.inputs(0.0).ft_stamp_s
    while True:
        out = drive(replace(rig.inputs(0.0), ft_stamp_s=stamp))
        if out.state == "fault":
            break
    assert_fault(out, "StaleFt", "stale")
    assert rig.k <= 12, rig.k
    # Out of order, and from the future.
    for kind in ("OutOfOrderFt", "StampInFuture"):
        rig = Rig(6)
        drive = make("ft")
        drive(rig.inputs(0.0))
        s = rig.inputs(0.0)
        stamp = s.time_s - DT - 0.01 if kind == "OutOfOrderFt" else s.time_s + 0.01
        assert_fault(drive(replace(s, ft_stamp_s=stamp)), kind, kind)
    # A live but blind sensor: the descent stops at 0.05 m, long before the 60 s timeout.
    rig = Rig(6)
    drive = make("ft")
    descended = 0.0
    while True:
        out = drive(rig.inputs(0.0))
        descended += -out.twist_base[2] * DT
        if out.state == "fault":
            break
    assert_fault(out, "DescendDistance", "distance")
    assert descended <= 0.05 + 1e-9, descended


def frozen_camera(make: Make) -> None:
    rig = Rig(7)
    drive = make("tactile")
    into_place(drive, rig)
    frozen_refusals = 0
    while True:
        t = rig.tactile(0.0, 0.0)
        out = drive(rig.inputs(5.0, None if t is None else (0.0005, 0.05)))
        frozen_refusals += out.refused_kind == "Frozen"
        assert "Settled" not in out.transition_causes, "frozen frames read as placed"
        assert not out.open_gripper, out
        if out.state != "place":
            break
    assert frozen_refusals > 100, frozen_refusals
    assert_fault(out, "PlaceTimeoutWithoutData", "frozen camera timeout")
    assert number_in(out.stop_reason, "newest") > 0.25, out


def place_timeout_with_stale_tactile(make: Make) -> None:
    # (hardening.rs's second half, a release after the timeout with fresh data that never
    # settles, needs a negative curl tolerance, a setting the faces do not expose.)
    rig = Rig(8)
    drive = make("tactile")
    into_place(drive, rig)
    while True:
        out = drive(rig.inputs(5.0))
        if out.state != "place":
            break
        assert not out.open_gripper, out
    assert_fault(out, "PlaceTimeoutWithoutData", "stale timeout")


def stale_or_future_tactile_in_place(make: Make) -> None:
    rig = Rig(9)
    drive = make("tactile")
    into_place(drive, rig)
    s = rig.inputs(5.0)
    out = drive(replace(s, tactile=(-0.02, 0.0, s.time_s + 1.0)))
    assert out.refused_kind == "FromTheFuture", out
    for _ in range(60):
        drive(rig.inputs(5.0))
    s = rig.inputs(5.0)
    out = drive(replace(s, tactile=(-0.02, 0.0, s.time_s - 0.28)))
    assert out.refused_kind == "Stale", out
    assert math.sqrt(sum(v * v for v in out.twist_ee[3:])) < 1e-12, out
    # The watchdog: motion stopped, not latched.
    assert out.stop_kind == "StaleTactile" and out.state == "place", out


def non_finite_inputs_and_bad_clocks(make: Make) -> None:
    # Not a test of hardening.rs but the controller's first checks (its fuzz suite's classes):
    # a NaN anywhere is InvalidInput naming the input, a clock that does not advance or jumps
    # is InvalidDt.
    nan = float("nan")
    for change, what in [
        (lambda s: {"ee_in_base": (0.0, 0.0, nan, 1.0)}, "ee_in_base"),
        (lambda s: {"ee_in_base": [[1.0, 0.0, 0.0], [0.0, nan, 0.0], [0.0, 0.0, 1.0]]},
         "ee_in_base"),
        (lambda s: {"ft_raw": (0.0, 0.0, nan, 0.0, 0.0, 0.0)}, "ft_raw"),
        (lambda s: {"ft_stamp_s": nan}, "ft_stamp_s"),
        (lambda s: {"tactile": (nan, 0.0, s.time_s)}, "tactile"),
        (lambda s: {"tactile": (0.0, 0.0, nan)}, "tactile"),
        (lambda s: {"time_s": nan}, "time_s"),
    ]:
        rig = Rig(11)
        drive = make("tactile")
        drive(rig.inputs(0.0))
        s = rig.inputs(0.0)
        out = drive(replace(s, **change(s)))
        assert_fault(out, "InvalidInput", what)
        assert out.stop_reason.endswith(what), out
    for dt, label in [(0.0, "repeated"), (-DT, "backwards"), (0.06, "jump past max_dt_s")]:
        rig = Rig(11)
        drive = make("ft")
        first = rig.inputs(0.0)
        drive(first)
        s = rig.inputs(0.0)
        t = first.time_s + dt
        out = drive(replace(s, time_s=t, ft_stamp_s=min(t, s.ft_stamp_s)))
        assert_fault(out, "InvalidDt", label)


@dataclass(frozen=True)
class Case:
    name: str
    #: The test of crates/tacflow-control/tests/it/hardening.rs it mirrors.
    mirrors: str
    run: Callable[[Make], None] = field(repr=False)


CASES = [
    Case("non_unit_quaternion", "non_unit_quaternion_is_refused_before_it_scales_the_speed",
         non_unit_quaternion),
    Case("matrix_not_a_rotation",
         "a_matrix_that_is_no_rotation_is_refused_like_a_non_unit_quaternion",
         matrix_not_a_rotation),
    Case("ft_spike_in_hold", "one_3000_n_reading_in_the_hold_does_not_shift_the_ft_offset",
         ft_spike_in_hold),
    Case("stale_tactile_never_the_reference",
         "tactile_samples_10_s_old_never_become_the_hold_reference",
         stale_tactile_never_the_reference),
    Case("older_sample_never_replaces_newer", "an_older_sample_never_replaces_a_newer_one",
         older_sample_never_replaces_newer),
    Case("implausible_tactile", "implausible_curl_or_diff_is_refused_and_never_drives_the_ee",
         implausible_tactile),
    Case("invalid_configurations", "invalid_configurations_are_refused_at_construction",
         invalid_configurations),
    Case("frozen_and_stale_ft", "a_frozen_ft_sensor_is_detected_and_the_descent_is_bounded",
         frozen_and_stale_ft),
    Case("frozen_camera", "a_frozen_camera_is_never_read_as_placed_and_its_timeout_is_a_fault",
         frozen_camera),
    Case("place_timeout_with_stale_tactile",
         "a_place_timeout_while_tactile_data_is_stale_is_a_fault_not_a_release",
         place_timeout_with_stale_tactile),
    Case("stale_or_future_tactile_in_place", "a_stale_or_future_tactile_sample_is_refused_in_place",
         stale_or_future_tactile_in_place),
    Case("non_finite_inputs_and_bad_clocks", "(the fuzz suite's InvalidInput and InvalidDt)",
         non_finite_inputs_and_bad_clocks),
]
