#!/usr/bin/env python3
"""Wall time of two builds on the same command, interleaved (A, B, A, B, ...) so that a noisy
host moves both alike: RUNS rounds pinned with taskset -c CPUS; prints each build's median and
runs, s.

usage: scripts/ab_wall.py BIN_A BIN_B RUNS CPUS -- ARGS...
  e.g. scripts/ab_wall.py new/tacflow old/tacflow 5 0 -- features --preset gelsight-mini big.avi
"""
import statistics
import subprocess
import sys
import time

A, B, RUNS, CPUS = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
ARGS = sys.argv[sys.argv.index("--") + 1:]
res = {A: [], B: []}
for _ in range(RUNS):
    for b in (A, B):
        t = time.monotonic()
        r = subprocess.run(["taskset", "-c", CPUS, b, *ARGS],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if r.returncode != 0:
            sys.exit(f"{b} failed: {r.stderr.strip()}")
        res[b].append(time.monotonic() - t)
for b in (A, B):
    print(f"{b}: median {statistics.median(res[b]):.3f} s  {[round(x, 3) for x in res[b]]}")
