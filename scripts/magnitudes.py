#!/usr/bin/env python3
"""The "typical magnitudes on a real gel" table of docs/output-fields.md, made from
`tacflow features` JSON lines of the GelSight Mini sample sequence on stdin (frame k of the
sequence is output line k: frame 0 is the reference and line 0).

usage: tacflow features ../shared/samples/gsmini-press-slide/frame_0*.png | scripts/magnitudes.py

Rows: |Curl|, |Divergence| (px per px), |mean dz| and |mean dx| (px, and mm at the GelSight
Mini's 18.6 mm across 320 px). Columns: the largest value without contact (frames 0-55), and
the median, 95th percentile (nearest rank) and largest in contact (frames 60-205). A test
(crates/tacflow-cli/tests/it/cli_newcomer.rs) checks that the page's table is this output.
"""
import json
import math
import statistics
import sys

# The sensor's scale: 18.6 mm of gel across the 320 px width (`--sensor gelsight-mini`).
MM_PER_PX = 18.6 / 320
# Frames without contact, and frames in contact (the press and slide), by index.
STILL = range(0, 56)
CONTACT = range(60, 206)


def percentile(values, q):
    s = sorted(values)
    return s[max(0, math.ceil(q * len(s)) - 1)]


def main():
    rows = [json.loads(line) for line in sys.stdin if line.strip()]
    if len(rows) < CONTACT.stop:
        sys.exit(f"magnitudes.py: {len(rows)} frames, expected at least {CONTACT.stop}")
    quantities = [
        ("\\|Curl\\|", lambda r: abs(r["curl"]), "{:.2g}", False),
        ("\\|Divergence\\|", lambda r: abs(r["divergence"]), "{:.2g}", False),
        ("\\|mean dz\\| (px)", lambda r: abs(r["mean_displacement_px"][1]), "{:.2f}", True),
        ("\\|mean dx\\| (px)", lambda r: abs(r["mean_displacement_px"][0]), "{:.2f}", True),
    ]
    print("| | no contact (frames 0-55): largest | contact (frames 60-205): median, 95th percentile, largest |")
    print("|---|---|---|")
    for name, get, fmt, mm in quantities:
        still = max(get(rows[k]) for k in STILL)
        contact = [get(rows[k]) for k in CONTACT]
        stats = [statistics.median(contact), percentile(contact, 0.95), max(contact)]

        def cell(values):
            text = ", ".join(fmt.format(v) for v in values)
            if mm:
                text += " (" + ", ".join(f"{v * MM_PER_PX:.3f}" for v in values) + " mm)"
            return text

        print(f"| {name} | {cell([still])} | {cell(stats)} |")


if __name__ == "__main__":
    main()
