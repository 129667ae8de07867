"""tacflow's ROS 2 nodes against a second DDS implementation (cyclonedds, from pip), with ROS
2's topic and type names, over loopback in a private network namespace.

Run by .ci/run as `unshare -n crates/tacflow-ros2/tests/run_in_netns.sh`, which brings `lo`
up with multicast and a 224.0.0.0/4 route and names `lo` in CYCLONEDDS_URI. The programs are
TACFLOW_CLI and TACFLOW_ROS2 (or target/debug/...); the frames are the shared real samples.
Nothing here is skipped: a missing program, sample or network fails.
"""

from __future__ import annotations

import json
import math
import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros2_types as T

REPO = Path(__file__).resolve().parents[3]
SAMPLES = Path(os.environ.get("TACFLOW_SAMPLES", REPO.parent / "shared" / "samples"))
RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000))
BEST_EFFORT = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(10))
# A best-effort reader that keeps every frame of a 40-frame replay until the test takes them:
# the node publishes as fast as it tracks, faster than the test polls, and a reader keeping
# 10 would overwrite all but the last 10 itself.
BEST_EFFORT_ALL = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(100))
FPS = 25.0


def program(env: str, name: str) -> Path:
    p = Path(os.environ.get(env, REPO / "target" / "debug" / name))
    assert p.is_file(), f"{p} is missing (build it, or set {env})"
    return p


CLI = program("TACFLOW_CLI", "tacflow")
ROS2 = program("TACFLOW_ROS2", "tacflow-ros2")


def test_the_network_is_the_private_loopback() -> None:
    assert "lo" in os.environ.get("CYCLONEDDS_URI", ""), "run through run_in_netns.sh"
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
    assert [line.split(":")[1].strip() for line in links.splitlines()] == ["lo"], links


@pytest.fixture(scope="module")
def dp() -> DomainParticipant:
    return DomainParticipant(0)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """MJPEG AVIs of real GelSight Mini frames: `left` (frames 30-69, a press) and `right`
    (frames 70-109), each recorded at 25 frames/s (stamps k / 25 s)."""
    d = tmp_path_factory.mktemp("rec")
    out = {}
    for name, first in [("left", 30), ("right", 70)]:
        frames = d / f"{name}-frames"
        frames.mkdir()
        for k in range(40):
            src = SAMPLES / "gsmini-press-slide" / f"frame_{first + k:04d}.png"
            (frames / f"f{k:03d}.png").symlink_to(src)
        subprocess.run(
            [CLI, "record", frames, "--out", d / name], check=True, capture_output=True
        )
        out[name] = d / name / "cam0.avi"
    return out


def features_rows(avi: Path) -> list[dict]:
    out = subprocess.run([CLI, "features", avi], check=True, capture_output=True, text=True)
    return [json.loads(line) for line in out.stdout.splitlines()]


def avi_jpegs(path: Path) -> list[bytes]:
    data = path.read_bytes()
    at, out = data.index(b"movi") + 4, []
    while at + 8 <= len(data):
        tag, size = data[at : at + 4], struct.unpack("<I", data[at + 4 : at + 8])[0]
        if tag == b"idx1":
            break
        if tag == b"00dc":
            out.append(data[at + 8 : at + 8 + size])
        at += 8 + size + (size & 1)
    return out


def reader(dp: DomainParticipant, topic: str, ty: type, qos: Qos = RELIABLE) -> DataReader:
    return DataReader(dp, Topic(dp, "rt" + topic, ty), qos=qos)


def writer(dp: DomainParticipant, topic: str, ty: type, qos: Qos = RELIABLE) -> DataWriter:
    return DataWriter(dp, Topic(dp, "rt" + topic, ty), qos=qos)


def wait_matched(w: DataWriter, n: int = 1, timeout_s: float = 20.0) -> None:
    end = time.time() + timeout_s
    while len(w.get_matched_subscriptions()) < n:
        assert time.time() < end, "the node's subscription never matched"
        time.sleep(0.02)


def take(r: DataReader) -> list:
    """The samples waiting; not the invalid ones that tell of a writer leaving."""
    return [s for s in r.take(N=1000) if type(s).__name__ != "InvalidSample"]


def drain(r: DataReader, until: float, into: list) -> None:
    while time.time() < until:
        into.extend(take(r))
        time.sleep(0.01)


def node(*args: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [str(ROS2), *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def stop(p: subprocess.Popen[str], timeout_s: float = 20.0) -> str:
    """SIGINT, then the node's stderr; it must exit 0."""
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=timeout_s)
    assert p.returncode == 0, err
    return err


def stamp_s(h: T.Header) -> float:
    return h.stamp.sec + h.stamp.nanosec * 1e-9


def same(a: float, b: float | None) -> bool:
    return (b is None and math.isnan(a)) or (b is not None and a == pytest.approx(b, abs=1e-6))


def assert_features_equal(msgs: list, rows: list[dict]) -> None:
    assert len(msgs) == len(rows), [m.sequence for m in msgs]
    for m, r in zip(msgs, rows):
        assert (m.sequence, m.matched, m.inferred, m.missing) == (
            r["sequence"], r["matched"], r["inferred"], r["missing"]
        )
        assert list(m.flags) == r["flags"]
        assert same(m.curl, r["curl"]) and same(m.divergence, r["divergence"])
        want = r["mean_displacement_px"] or [None, None]
        assert all(same(a, b) for a, b in zip(m.mean_displacement_px, want))
        assert_contact_equal(m, r)


def assert_contact_equal(m, r: dict) -> None:
    """The contact and slip fields of a TactileFeatures message equal `tacflow features`' row."""
    assert (m.in_contact, m.partial_slip, m.gross_slip) == (
        r["in_contact"], r["partial_slip"], r["gross_slip"]
    ), r["frame"]
    assert m.contact_area_px2 == pytest.approx(r["contact_area_px2"])
    assert same(m.contact_area_mm2, r["contact_area_mm2"])
    want = r["contact_centroid_px"] or [None, None]
    assert all(same(a, b) for a, b in zip(m.contact_centroid_px, want))
    assert same(m.stick_ratio, r["stick_ratio"]) and same(m.slip_px, r["slip_px"])


def test_sensor_node_publishes_what_tacflow_features_computes(
    dp: DomainParticipant, recordings: dict[str, Path]
) -> None:
    avi = recordings["left"]
    feats = reader(dp, "/tacflow/left/features", T.TactileFeatures)
    states = reader(dp, "/tacflow/left/state", T.NodeState)
    fields = reader(dp, "/tacflow/left/markers", T.MarkerField)
    drawn = reader(dp, "/tacflow/left/annotated/compressed", T.CompressedImage, BEST_EFFORT_ALL)
    p = node("sensor", avi, "--namespace", "/tacflow/left", "--stamps", "source",
             "--wait-subscribers", 1, "--markers", "--annotated-hz", 1000)
    got: list = []
    marker_fields: list = []
    images: list = []
    end = time.time() + 60
    while p.poll() is None and time.time() < end:
        drain(feats, time.time() + 0.2, got)
        marker_fields.extend(take(fields))
        images.extend(take(drawn))
    drain(feats, time.time() + 1.0, got)
    marker_fields.extend(take(fields))
    images.extend(take(drawn))
    err = stop(p)
    assert_features_equal(got, features_rows(avi))
    # Frames 30-69 of the press: the contact fields are exercised, not only their absence.
    assert 0 < sum(m.in_contact for m in got) < len(got)
    # Every marker of every frame: their matched displacements average to the frame's mean.
    assert [f.sequence for f in marker_fields] == [m.sequence for m in got]
    for f, m in zip(marker_fields, got):
        assert len(f.markers) == m.markers_reference
        matched = [k for k in f.markers if k.state == 0]
        assert len(matched) == m.matched
        for axis in (0, 1):
            mean = sum(k.displacement_px[axis] for k in matched) / len(matched)
            assert mean == pytest.approx(m.mean_displacement_px[axis], abs=1e-4)
    # The annotate drawing, as JPEG frames of the sensor's size (best effort: most arrive).
    import cv2
    import numpy as np

    assert len(images) > 20
    for im in images[:3]:
        frame = cv2.imdecode(np.frombuffer(bytes(im.data), np.uint8), cv2.IMREAD_COLOR)
        assert im.format == "jpeg" and frame.shape[:2] == (240, 320)
    # Stamped with the recording's times (--stamps source), framed by the namespace's name.
    assert [stamp_s(m.header) for m in got] == pytest.approx([k / FPS for k in range(40)])
    assert {m.header.frame_id for m in got} == {"left"}
    last = take(states)[-1]
    assert (last.taken, last.published, list(last.problem_kinds)) == (40, 40, [])
    assert "40 frames taken, 40 published" in err


def test_sensor_node_on_a_subscribed_topic_keeps_running_through_bad_payloads(
    dp: DomainParticipant, recordings: dict[str, Path]
) -> None:
    avi = recordings["left"]
    jpegs = avi_jpegs(avi)[:20]
    rows = features_rows(avi)[:20]
    feats = reader(dp, "/tacflow/sub/features", T.TactileFeatures)
    states = reader(dp, "/tacflow/sub/state", T.NodeState)
    p = node("sensor", "--subscribe", "/cam/image/compressed", "--namespace", "/tacflow/sub")
    images = writer(dp, "/cam/image/compressed", T.CompressedImage, BEST_EFFORT)
    wait_matched(images)
    time.sleep(0.5)

    def image(k: int, data: bytes, fmt: str = "jpeg") -> T.CompressedImage:
        t = k / FPS
        return T.CompressedImage(
            header=T.Header(stamp=T.Time(int(t), round((t - int(t)) * 1e9)), frame_id="cam"),
            format=fmt,
            data=list(data),
        )

    got: list = []
    for k, j in enumerate(jpegs):
        images.write(image(k, j))
        drain(feats, time.time() + 0.15, got)
    # A wrong encoding, a damaged JPEG, a frame of another size, and a payload that is not a
    # CompressedImage at all (its data field missing): each counted, none the end.
    images.write(image(20, jpegs[0], fmt="h264"))
    images.write(image(21, jpegs[0][: len(jpegs[0]) // 2]))
    small = subprocess.run(
        ["ffmpeg", "-v", "error", "-f", "lavfi", "-i", "color=gray:s=64x48", "-frames:v", "1",
         "-f", "mjpeg", "-"], check=True, capture_output=True
    ).stdout
    images.write(image(22, small))
    bad = writer(dp, "/cam/image/compressed", T.TruncatedImage, BEST_EFFORT)
    wait_matched(bad)
    # Best effort, from a writer the node may not know yet: sent a few times.
    for _ in range(5):
        bad.write(T.TruncatedImage(header=T.Header(stamp=T.Time(0, 0), frame_id="x"),
                                   format="jpeg"))
        drain(feats, time.time() + 0.2, got)
    images.write(image(23, jpegs[1]))
    drain(feats, time.time() + 3.0, got)
    err = stop(p)
    assert_features_equal(got[:20], rows)
    assert [stamp_s(m.header) for m in got[:20]] == pytest.approx([k / FPS for k in range(20)])
    assert len(got) == 21, "the good frame after the bad ones is tracked"
    assert got[20].curl == pytest.approx(rows[1]["curl"], abs=1e-6)
    last = take(states)[-1]
    kinds = dict(zip(last.problem_kinds, last.problem_counts))
    assert kinds.get("encoding") == 1 and kinds.get("decode") == 1, (kinds, err)
    assert kinds.get("size") == 1 and kinds.get("malformed", 0) >= 1, (kinds, err)
    for kind in ["encoding", "decode", "size", "malformed"]:
        assert err.count(f"tacflow-ros2: {kind}:") == 1, err


def test_pair_node_gives_diff_and_curl_of_the_two_sensors(
    dp: DomainParticipant, recordings: dict[str, Path]
) -> None:
    pairs = reader(dp, "/tacflow/pair", T.PairFeatures)
    left = reader(dp, "/tacflow/pl/features", T.TactileFeatures)
    right = reader(dp, "/tacflow/pr/features", T.TactileFeatures)
    pair = node("pair", "--left", "/tacflow/pl", "--right", "/tacflow/pr",
                "--namespace", "/tacflow")
    sensors = [
        node("sensor", recordings[side], "--namespace", f"/tacflow/p{side[0]}", "--stamps",
             "source", "--wait-subscribers", 2)
        for side in ["left", "right"]
    ]
    got: list = []
    ls: list = []
    rs: list = []
    end = time.time() + 60
    while any(s.poll() is None for s in sensors) and time.time() < end:
        drain(pairs, time.time() + 0.2, got)
        ls.extend(take(left))
        rs.extend(take(right))
    drain(pairs, time.time() + 1.5, got)
    ls.extend(take(left))
    rs.extend(take(right))
    for s in sensors:
        stop(s)
    pair_err = stop(pair)
    assert len(ls) == len(rs) == 40, ([m.sequence for m in ls], [m.sequence for m in rs])
    assert len(got) == 40, (sorted(set(range(40)) - {p.sequence_left for p in got}), pair_err)
    by_seq = {m.sequence: m for m in rs}
    for p, l in zip(got, ls):
        r = by_seq[p.sequence_right]
        assert p.sequence_left == l.sequence == p.sequence_right
        assert p.diff_px == pytest.approx(l.mean_displacement_px[1] - r.mean_displacement_px[1],
                                          abs=1e-6)
        assert (p.gross_slip_left, p.gross_slip_right) == (l.gross_slip, r.gross_slip)
        # The right sensor faces the left one: its curl mirrored.
        assert p.curl_right == pytest.approx(-r.curl, abs=1e-7)
        assert p.curl == pytest.approx(0.5 * (l.curl - r.curl), abs=1e-6)
        assert abs(p.skew_ms) < 1e-3


def place(
    dp: DomainParticipant, ns: str, seconds: float, publish, *flags: str
) -> tuple[list, list, str]:
    """Runs the controller node (with `flags`) for `seconds` while `publish(now)` feeds it
    every 10 ms; its states and twists."""
    states = reader(dp, f"{ns}/state", T.PlacingState)
    twists = reader(dp, f"{ns}/cmd_twist", T.TwistStamped)
    p = node("place", "--namespace", ns, "--duration-s", seconds, "--input-timeout-s", 0.5,
             *flags)
    st: list = []
    tw: list = []
    end = time.time() + seconds + 5
    while p.poll() is None and time.time() < end:
        publish(time.time())
        st.extend(take(states))
        tw.extend(take(twists))
        time.sleep(0.01)
    _, err = p.communicate(timeout=20)
    assert p.returncode == 0, err
    st.extend(take(states))
    tw.extend(take(twists))
    return st, tw, err


def header_at(t: float) -> T.Header:
    return T.Header(stamp=T.Time(int(t), round((t - int(t)) * 1e9)), frame_id="base_link")


def feeders(
    dp: DomainParticipant,
    ns: str,
    q: tuple[float, float, float, float],
    age_s: float,
    slip_after_s: float = math.inf,
):
    """Feeds pose, wrench and pair messages; the left sensor reports gross slip from
    `slip_after_s` after the first call on."""
    poses = writer(dp, f"{ns}/ee_pose", T.PoseStamped)
    wrenches = writer(dp, f"{ns}/wrench", T.WrenchStamped)
    pairs = writer(dp, f"{ns}/pair", T.PairFeatures)
    last_pair = [0.0]
    first = []

    def publish(now: float) -> None:
        if not first:
            first.append(now)
        slipping = now - first[0] >= slip_after_s
        x, y, z, w = q
        poses.write(T.PoseStamped(header_at(now), T.Pose(T.Point(0, 0, 0.3),
                                                           T.Quaternion(x, y, z, w))))
        # A real sensor's noise (a bit-identical reading is a frozen sensor), no contact.
        noise = 0.01 * math.sin(now * 50.0)
        force = T.Vector3(noise, -noise, 0.5 * noise)
        torque = T.Vector3(0.1 * noise, 0.1 * noise, 0.0)
        wrenches.write(T.WrenchStamped(header_at(now - age_s), T.Wrench(force, torque)))
        if now - last_pair[0] >= 1 / FPS:
            # The two sensors at 25 frames/s, no contact: Diff and Curl near 0.
            last_pair[0] = now
            pairs.write(T.PairFeatures(header_at(now - age_s), noise, math.nan, 0.01 * noise,
                                       0.01 * noise, 0.0, 0.0, 0, 0, [], [], slipping, False))

    return publish


def moving(tw: list) -> int:
    return sum(abs(t.twist.linear.z) > 0 or abs(t.twist.angular.y) > 0 for t in tw)


def test_place_node_moves_on_good_input(dp: DomainParticipant) -> None:
    st, tw, _ = place(dp, "/place_ok", 2.5, feeders(dp, "/place_ok", (0, 0, 0, 1), 0.0))
    assert {s.state for s in st} >= {"hold", "descend"}, {(s.state, s.fault) for s in st}
    assert "fault" not in {s.state for s in st}
    # Descend: down along the base's -z.
    assert moving(tw) > 10 and min(t.twist.linear.z for t in tw) < 0


def test_place_node_stops_on_gross_slip_only_when_asked(dp: DomainParticipant) -> None:
    # The left sensor reports gross slip from 1.2 s on, on every pair after: whether that comes
    # in Hold (where it is no stop) or in Descend, the stop comes in Descend.
    st, tw, _ = place(dp, "/place_slip", 2.5,
                      feeders(dp, "/place_slip", (0, 0, 0, 1), 0.0, slip_after_s=1.2),
                      "--stop-on-gross-slip")
    assert "descend" in {s.state for s in st}
    assert st[-1].state == "fault" and "gross slip" in st[-1].fault, st[-1]
    # Off by default: the same input places on.
    st, tw, _ = place(dp, "/place_slip_off", 2.5,
                      feeders(dp, "/place_slip_off", (0, 0, 0, 1), 0.0, slip_after_s=1.2))
    assert "fault" not in {s.state for s in st}, {(s.state, s.fault) for s in st}
    assert moving(tw) > 10


def test_place_node_refuses_no_input_a_non_unit_pose_and_a_stale_wrench(
    dp: DomainParticipant,
) -> None:
    st, tw, err = place(dp, "/place_none", 1.5, lambda now: None)
    assert st[-1].state == "fault" and "no pose and no wrench" in st[-1].fault
    assert "no_input" in st[-1].refused_kinds and moving(tw) == 0

    st, tw, err = place(dp, "/place_q", 1.5, feeders(dp, "/place_q", (0, 0, 0, 2), 0.0))
    assert st[-1].state == "fault" and "unit" in st[-1].fault, st[-1]
    assert moving(tw) == 0

    st, tw, err = place(dp, "/place_old", 1.5, feeders(dp, "/place_old", (0, 0, 0, 1), 5.0))
    assert st[-1].state == "fault", st[-1]
    assert moving(tw) == 0, "a 5 s old wrench must never move the robot"
