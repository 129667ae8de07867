"""Curl of every frame of every recording in a folder, with Ray Data.

A recording is a folder of PNG/JPEG frames (its first frame is the reference). Each recording is
tracked in order by one task (tracking follows the sequence), recordings run in parallel: on this
machine's cores in local mode, or on every node of a cluster with the same code.

    python ray_curl.py RECORDINGS/                 # local mode
    python ray_curl.py RECORDINGS/ --address auto  # the Ray cluster this machine belongs to
    RAY_ADDRESS=ray://head:10001 python ray_curl.py RECORDINGS/   # a remote cluster

On a cluster, every node needs `pip install tacflow` and the recordings at the same path (or
pass a shared file system path). Prints one JSON object per frame, sorted by recording and
index; `--plain` runs the same rows as a plain loop without Ray (to compare).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import tacflow


def recordings(root: str | os.PathLike) -> list[str]:
    """The sub-folders of `root` that hold frames, by name."""
    return sorted(str(p) for p in Path(root).iterdir() if p.is_dir())


def recording_rows(recording: str) -> list[dict]:
    """One row per frame of one recording: the plain tacflow loop."""
    frames = tacflow.open(recording)
    reference, _ = next(frames)
    tracker = tacflow.MarkerTracker(reference)
    rows = []
    for frame, meta in frames:
        f = tracker.process(frame, meta)
        d = f.mean_displacement_px
        rows.append(
            {
                "recording": os.path.basename(recording),
                "frame": os.path.basename(meta["name"]),
                "index": f.index,
                "curl": f.curl,
                "divergence": f.divergence,
                "dx_px": None if d is None else float(d[0]),
                "dz_px": None if d is None else float(d[1]),
                "matched": f.matched,
                "flags": " ".join(f.flags),
            }
        )
    return rows


def run_plain(root) -> list[dict]:
    return [row for r in recordings(root) for row in recording_rows(r)]


def run_ray(root, address: str | None = None) -> list[dict]:
    import ray

    # Local mode unless an address (or RAY_ADDRESS) names a cluster.
    ray.init(address=address, include_dashboard=False, log_to_driver=False,
             ignore_reinit_error=True)
    try:
        ds = ray.data.from_items([{"recording": r} for r in recordings(root)])
        ds = ds.flat_map(lambda row: recording_rows(row["recording"]))
        rows = ds.take_all()
    finally:
        ray.shutdown()
    return sorted(rows, key=lambda r: (r["recording"], r["index"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", help="folder of recordings (one sub-folder of frames each)")
    ap.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    ap.add_argument("--plain", action="store_true", help="a plain loop, no Ray")
    a = ap.parse_args(argv)
    rows = run_plain(a.root) if a.plain else run_ray(a.root, a.address)
    for row in rows:
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
