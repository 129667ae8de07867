#!/usr/bin/env python3
"""The CPU backend at each SIMD level side by side (docs/benchmarks.md, "SIMD levels on one
machine"): RUNS interleaved rounds of `tacflow bench --simd LEVEL --json` at SIZE, FRAMES timed
frames each, pinned to core CPU; prints the median over the rounds of each run's median, per
stage, as the page's table. A level the CPU lacks is reported and left out.

usage: scripts/simd_levels.py TACFLOW_BINARY RUNS SIZE FRAMES [CPU]
  e.g. scripts/simd_levels.py target/release/tacflow 5 320x240 3000 1
"""
import json
import statistics
import subprocess
import sys

BIN, RUNS, SIZE, FRAMES = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
CPU = sys.argv[5] if len(sys.argv) > 5 else "0"
STAGES = ("preprocess", "detect", "match", "field")
res = {level: [] for level in ("portable", "avx2", "avx512")}
for _ in range(RUNS):
    for level in list(res):
        o = subprocess.run(
            ["taskset", "-c", CPU, BIN, "bench", "--backend", "cpu", "--size", SIZE,
             "--frames", FRAMES, "--json", "--simd", level],
            capture_output=True, text=True)
        if o.returncode != 0:
            print(f"--simd {level}: {o.stderr.strip()}", file=sys.stderr)
            del res[level]
            continue
        r = json.loads(o.stdout)["results"][0]
        res[level].append({"whole": r["latency"]["median_ms"],
                           **{k: r["stages"][k]["median_ms"] for k in STAGES}})
print(f"{SIZE}, {RUNS} interleaved runs of {FRAMES} frames each, core {CPU}; "
      "medians of the per-run medians")
print("| SIMD level | whole frame | " + " | ".join(STAGES) + " |")
print("|---|---|" + "---|" * len(STAGES))
for level, runs in res.items():
    m = {k: statistics.median(x[k] for x in runs) for k in runs[0]}
    cells = " | ".join(f"{m[k]:.3f} ms" for k in ("whole",) + STAGES)
    print(f"| {level} | {cells} |")
