#!/usr/bin/env python3
"""Wall-time speed-up of `tacflow features --jobs 2` over `--jobs 1` (issue 17's dataset
target): RUNS interleaved A/B runs pinned to the cores CPUS (taskset -c CPUS, e.g. 0,1 for
two), the load average at each start, and the ratio of the medians.

usage: scripts/jobs_speedup.py TACFLOW_BINARY RUNS CPUS -- FEATURES_ARGS...

e.g. eight tracked sequences, and one untracked sequence (small.avi as docs/sources-and-cameras.md
makes it; s219.avi is the same without -stream_loop):
  scripts/jobs_speedup.py target/release/tacflow 5 0,1 -- s219.avi s219.avi s219.avi s219.avi s219.avi s219.avi s219.avi s219.avi
  scripts/jobs_speedup.py target/release/tacflow 5 0,1 -- --no-tracking small.avi
"""
import statistics, subprocess, sys, time

BIN, RUNS, CPUS = sys.argv[1], int(sys.argv[2]), sys.argv[3]
ARGS = sys.argv[sys.argv.index('--') + 1:]
res = {1: [], 2: []}
for _ in range(RUNS):
    for j in (1, 2):
        l0 = open('/proc/loadavg').read().split()[0]
        t = time.monotonic()
        r = subprocess.run(['taskset', '-c', CPUS, BIN, 'features', *ARGS, '--jobs', str(j)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert r.returncode == 0, r.stderr
        res[j].append((time.monotonic() - t, l0))
for j in (1, 2):
    print(f'--jobs {j}: wall {[round(w, 2) for w, _ in res[j]]} s, load {[l for _, l in res[j]]}')
m1, m2 = (statistics.median(w for w, _ in res[j]) for j in (1, 2))
print(f'median {m1:.2f} s vs {m2:.2f} s: speed-up {m1 / m2:.2f}x on cores {CPUS}')
