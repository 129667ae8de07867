"""The GIL is released while a frame is processed: two trackers in two threads run at the same
time. Each thread records when each of its process() calls starts and ends; with the GIL held
through a call no other thread could be inside one at the same time, so the calls' total
duration could not exceed the wall time. Released, both threads are inside a call almost all the
time. The speed-up over one thread is printed (it needs two free cores to show)."""

from __future__ import annotations

import threading
import time

import tacflow
from conftest import gsmini, load

FRAMES_PER_THREAD = 60


def run(trackers_frames, threads: bool):
    intervals = [[] for _ in trackers_frames]

    def work(i):
        tracker, frames = trackers_frames[i]
        for f in frames:
            t0 = time.perf_counter()
            tracker.process(f)
            intervals[i].append((t0, time.perf_counter()))

    start = time.perf_counter()
    if threads:
        ts = [threading.Thread(target=work, args=(i,)) for i in range(len(trackers_frames))]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    else:
        for i in range(len(trackers_frames)):
            work(i)
    return time.perf_counter() - start, intervals


def overlap_s(a, b):
    """Total time during which a call of `a` and a call of `b` were both running, s."""
    total = 0.0
    for s0, e0 in a:
        for s1, e1 in b:
            total += max(0.0, min(e0, e1) - max(s0, s1))
    return total


def test_two_trackers_in_two_threads_overlap():
    ref = load(gsmini(0))
    frames = [load(gsmini(i)) for i in range(60, 60 + FRAMES_PER_THREAD)]
    pairs = [(tacflow.MarkerTracker(ref), frames), (tacflow.MarkerTracker(ref), frames)]
    serial_s, _ = run(pairs, threads=False)
    for t, _ in pairs:
        t.reset()
    wall_s, intervals = run(pairs, threads=True)
    busy = [sum(e - s for s, e in iv) for iv in intervals]
    both = overlap_s(intervals[0], intervals[1])
    print(
        f"\nthreads: one thread {serial_s * 1e3:.0f} ms, two threads {wall_s * 1e3:.0f} ms "
        f"(speed-up {serial_s / wall_s:.2f}x); calls of both threads overlapped for "
        f"{both * 1e3:.0f} ms of {wall_s * 1e3:.0f} ms"
    )
    # Held GIL: overlap ~0. Released: the shorter thread's calls overlap the other's for most of
    # their time (a third is far below that and far above the held-GIL case).
    assert both > 0.33 * min(busy), (both, busy)


def test_one_tracker_shared_by_threads_gives_whole_results(gsmini_ref, gsmini_press):
    # Calls on one tracker from several threads take turns; every result is a whole frame.
    t = tacflow.MarkerTracker(gsmini_ref, track=False)
    want = t.process(gsmini_press).to_dict(markers=False)
    results = []

    def work():
        for _ in range(20):
            results.append(t.process(gsmini_press).to_dict(markers=False))

    ts = [threading.Thread(target=work) for _ in range(3)]
    for x in ts:
        x.start()
    for x in ts:
        x.join()
    strip = lambda d: {k: v for k, v in d.items() if k not in ("elapsed_ms", "stage_ms", "index")}
    assert len(results) == 60
    assert all(strip(r) == strip(want) for r in results)
