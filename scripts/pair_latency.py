#!/usr/bin/env python3
"""Two sensors on the given cores (docs/sources-and-cameras.md, "Decoding a GelSight Mini frame
at 1/8"): `tacflow live --camera AVI --camera2 AVI --preset gelsight-mini --realtime`, both
recordings replayed at their rate, RUNS times, pinned with taskset -c CPUS; prints per run the
pairs, the frames dropped and both sensors' `latency_ms` (receipt to features) after the first
second (the reference's calibration): p50, p99 (nearest rank) and max.

usage: scripts/pair_latency.py TACFLOW_BINARY AVI RUNS [CPUS]
  e.g. scripts/pair_latency.py target/release/tacflow big.avi 3 0
"""
import json
import subprocess
import sys

BIN, AVI, RUNS = sys.argv[1], sys.argv[2], int(sys.argv[3])
CPUS = sys.argv[4] if len(sys.argv) > 4 else "0"
# Frames of the first second at 25 frames/s, left out of the statistics.
WARM_UP = 25


def pct(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


for run in range(RUNS):
    o = subprocess.run(
        ["taskset", "-c", CPUS, BIN, "live", "--camera", AVI, "--camera2", AVI,
         "--preset", "gelsight-mini", "--realtime"],
        capture_output=True, text=True)
    if o.returncode != 0:
        sys.exit(f"tacflow live failed: {o.stderr.strip()}")
    rows = [json.loads(line) for line in o.stdout.splitlines() if line.strip()]
    if len(rows) <= WARM_UP:
        sys.exit(f"{len(rows)} pairs: fewer than the {WARM_UP} of the warm-up")
    lat = [r[side]["latency_ms"] for r in rows[WARM_UP:] for side in ("left", "right")]
    dropped = sum(r[side]["dropped_before"] for r in rows for side in ("left", "right"))
    print(f"run {run + 1}: {len(rows)} pairs, {dropped} dropped, latency_ms p50 "
          f"{pct(lat, .5):.1f}, p99 {pct(lat, .99):.1f}, max {max(lat):.1f}")
