#!/usr/bin/env python3
"""Measures the frame-source targets of docs/sources-and-cameras.md: prints, per case, the
median over RUNS runs pinned to the cores CPUS (taskset -c CPUS; default 0, one core), with the
load average at each start.

usage: scripts/io_targets.py TACFLOW_BINARY SMALL_AVI BIG_AVI [RUNS] [CPUS]

CPUS: a taskset core list: 0 for one core, 0,1 for two.

SMALL_AVI: a 320x240 MJPEG AVI; BIG_AVI: a 3280x2464 MJPEG AVI at 25 frames/s (that page gives
the ffmpeg commands that make both from the shared samples)."""
import json, os, resource, statistics, subprocess, sys, time

BIN = sys.argv[1]
SMALL, BIG = sys.argv[2], sys.argv[3]
RUNS = int(sys.argv[4]) if len(sys.argv) > 4 else 3
CPUS = sys.argv[5] if len(sys.argv) > 5 else '0'

def load():
    return open('/proc/loadavg').read().split()[0]

def cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime

def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]

def run(args, stream=False):
    c0, t0, l0 = cpu(), time.monotonic(), load()
    p = subprocess.Popen(['taskset', '-c', CPUS, BIN] + args, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    rows = []
    for line in p.stdout:
        rows.append((time.monotonic(), json.loads(line)))
    err = p.stderr.read()
    p.wait()
    assert p.returncode == 0, err
    return rows, time.monotonic() - t0, cpu() - c0, l0

def latency(path):
    res = []
    for _ in range(RUNS):
        rows, wall, cpus, l0 = run(['features', '--preset', 'gelsight-mini', '--realtime', path])
        lat = [r['latency_ms'] for _, r in rows]
        # Camera-equivalent: from the frame's due time on the replay schedule (frame 0 arrives
        # on time) to the line read here; includes any slip of the schedule.
        a0, r0 = rows[0]
        start = a0 - r0['latency_ms'] / 1e3 - r0['timestamp_s']
        sched = [(a - (start + r['timestamp_s'])) * 1e3 for a, r in rows]
        steady = slice(25, None)  # after the first second (the reference calibration)
        dropped = sum(r['dropped_before'] for _, r in rows)
        res.append(dict(frames=len(rows), wall=wall, cpu=cpus, load=l0,
                        p50=pct(lat[steady], .5), p99=pct(lat[steady], .99), max=max(lat[steady]),
                        p99_all=pct(lat, .99), sched_p99=pct(sched[steady], .99),
                        sched_max=max(sched[steady]), dropped=dropped,
                        cpu_ms_per_frame=cpus / len(rows) * 1e3))
    return res

def throughput(args):
    res = []
    for _ in range(RUNS):
        rows, wall, cpus, l0 = run(args)
        res.append(dict(frames=len(rows), wall=wall, cpu=cpus, load=l0, fps=len(rows) / wall,
                        cpu_fps=len(rows) / cpus))
    return res

def med(rs, k):
    return statistics.median(r[k] for r in rs)

out = {'cpus': CPUS}
out['small'] = throughput(['features', SMALL])
out['big_fast'] = throughput(['features', '--preset', 'gelsight-mini', BIG])
out['big_rt'] = latency(BIG)
print(json.dumps(out, indent=1))
for k, rs in out.items():
    if k == 'cpus':
        print('cores', rs)
        continue
    keys = [x for x in rs[0] if x != 'frames']
    print(k, 'frames', rs[0]['frames'], ' '.join(f'{x}={med(rs, x) if x != "load" else [r["load"] for r in rs]}' for x in keys))
