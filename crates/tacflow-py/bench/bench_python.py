"""Per-frame cost of tacflow from Python, against the Rust call and an OpenCV pipeline.

    python crates/tacflow-py/bench/bench_python.py [--samples DIR] [--rounds N]

1. Overhead of the Python call over the Rust call, on the real 320 x 240 GelSight Mini frames
   (gsmini-press-slide 60-159, pressing and sliding; frame 0 is the reference): for every call
   the wall time of `tracker.process(frame)` seen from Python against the tracker's own time for
   the same frame (`elapsed_ms`, measured inside the Rust call: checks, all stages, result).
   The difference is what Python adds: argument checks, releasing and taking back the GIL,
   building the TactileFrame object.
2. tacflow beside an OpenCV pipeline on the same frames: cv2.SimpleBlobDetector (tuned to the
   calibrated dot size) -> nearest-neighbour match to the reference dots -> least-squares
   affine displacement field -> curl and divergence (what a typical Python tracker does).

Medians over all calls; one thread; numbers depend on the machine (say which when quoting).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

import tacflow


def samples_default() -> Path:
    env = os.environ.get("TACFLOW_SAMPLES")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3].parent / "shared" / "samples"


def load_frames(samples: Path):
    d = samples / "gsmini-press-slide"
    ref, _ = next(iter(tacflow.open(d / "frame_0000.png")))
    frames = [f for f, _ in tacflow.open([d / f"frame_{i:04d}.png" for i in range(60, 160)])]
    return ref, frames


def python_overhead(ref, frames, rounds: int):
    tracker = tacflow.MarkerTracker(ref)
    for f in frames[:10]:
        tracker.process(f)  # warm-up
    py_ms, rust_ms = [], []
    for _ in range(rounds):
        tracker.reset()
        for f in frames:
            t0 = time.perf_counter_ns()
            out = tracker.process(f)
            t1 = time.perf_counter_ns()
            py_ms.append((t1 - t0) / 1e6)
            rust_ms.append(out.elapsed_ms)
    return py_ms, rust_ms


class OpenCvPipeline:
    """Blob detection and matching with OpenCV and numpy, Curl from an affine fit."""

    def __init__(self, ref_rgb, dot_diameter_px: float, spacing_px: float):
        import cv2

        self.cv2 = cv2
        p = cv2.SimpleBlobDetector_Params()
        p.filterByColor = True
        p.blobColor = 0  # dark dots
        p.filterByArea = True
        r = dot_diameter_px / 2
        p.minArea = 0.3 * np.pi * r * r
        p.maxArea = 3.0 * np.pi * r * r
        p.filterByCircularity = False
        p.filterByConvexity = False
        p.filterByInertia = False
        p.minDistBetweenBlobs = 0.5 * spacing_px
        self.detector = cv2.SimpleBlobDetector_create(p)
        self.max_match_px = 0.5 * spacing_px
        self.ref = self.detect(ref_rgb)

    def detect(self, rgb):
        gray = self.cv2.cvtColor(rgb, self.cv2.COLOR_RGB2GRAY)
        kps = self.detector.detect(gray)
        return np.array([k.pt for k in kps], np.float64).reshape(-1, 2)

    def process(self, rgb):
        pts = self.detect(rgb)
        if len(pts) == 0 or len(self.ref) == 0:
            return None, 0
        d2 = ((self.ref[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
        j = d2.argmin(axis=1)
        ok = d2[np.arange(len(self.ref)), j] <= self.max_match_px**2
        if ok.sum() < 3:
            return None, int(ok.sum())
        ref = self.ref[ok]
        disp = pts[j[ok]] - ref
        # Sensor frame: x right, z up (image y flipped).
        x, z = ref[:, 0], -ref[:, 1]
        ax, az = disp[:, 0], -disp[:, 1]
        a = np.column_stack([x, z, np.ones_like(x)])
        gx = np.linalg.lstsq(a, ax, rcond=None)[0]  # dAx/dx, dAx/dz, offset
        gz = np.linalg.lstsq(a, az, rcond=None)[0]  # dAz/dx, dAz/dz, offset
        curl = gz[0] - gx[1]
        return curl, int(ok.sum())


def opencv_beside(ref, frames, rounds: int):
    tracker = tacflow.MarkerTracker(ref)
    cv = OpenCvPipeline(ref, tracker.dot_diameter_px, tracker.spacing_px)
    tf_ms, cv_ms, tf_matched, cv_matched = [], [], [], []
    for _ in range(rounds):
        tracker.reset()
        for f in frames:
            t0 = time.perf_counter_ns()
            out = tracker.process(f)
            t1 = time.perf_counter_ns()
            _, n = cv.process(f)
            t2 = time.perf_counter_ns()
            tf_ms.append((t1 - t0) / 1e6)
            cv_ms.append((t2 - t1) / 1e6)
            tf_matched.append(out.matched)
            cv_matched.append(n)
    return tf_ms, cv_ms, tf_matched, cv_matched, len(cv.ref), tracker.marker_count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=Path, default=samples_default())
    ap.add_argument("--rounds", type=int, default=5, help="passes over the 100 frames")
    a = ap.parse_args()
    ref, frames = load_frames(a.samples)
    h, w = ref.shape[:2]
    py_ms, rust_ms = python_overhead(ref, frames, a.rounds)
    py, rust = statistics.median(py_ms), statistics.median(rust_ms)
    per_call = [p - r for p, r in zip(py_ms, rust_ms)]
    over = statistics.median(per_call)
    print(f"frames: {len(frames)} real GelSight Mini frames, {w}x{h} px, {a.rounds} rounds, CPU backend")
    q10 = lambda v: statistics.quantiles(v, n=10)[0]
    print(f"Rust call (tracker's own time):   median {rust:.3f} ms, fastest tenth {q10(rust_ms):.3f} ms")
    print(f"Python call (tracker.process):    median {py:.3f} ms, fastest tenth {q10(py_ms):.3f} ms")
    print(
        f"Python overhead per frame:        median {over * 1e3:.1f} us = {100 * over / rust:.2f} % "
        f"of the Rust call (fastest tenth: {q10(per_call) * 1e3:.1f} us)"
    )
    print(f"load average while measuring:     {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    try:
        import cv2  # noqa: F401
    except ImportError:
        print("OpenCV comparison: skipped (pip install opencv-python-headless)")
        return
    tf_ms, cv_ms, tf_m, cv_m, cv_ref, tf_ref = opencv_beside(ref, frames, a.rounds)
    print(
        f"tacflow from Python:              median {statistics.median(tf_ms):.3f} ms/frame, "
        f"{statistics.mean(tf_m):.1f} of {tf_ref} markers matched, with per-marker curl/divergence"
    )
    print(
        f"OpenCV SimpleBlobDetector + numpy: median {statistics.median(cv_ms):.3f} ms/frame, "
        f"{statistics.mean(cv_m):.1f} of {cv_ref} reference blobs matched, one affine Curl"
    )


if __name__ == "__main__":
    main()
