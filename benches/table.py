#!/usr/bin/env python3
"""Print a Markdown table of criterion results (mean ns per iteration) for one group,
with each row's ratio to a baseline measured in the same run.

usage: python3 benches/table.py GROUP BASELINE_ID   (e.g. geometry baseline/quat_mul)
"""
import json
import pathlib
import sys

group, baseline = sys.argv[1], sys.argv[2]
root = pathlib.Path("target/criterion") / group
rows = []
for d in sorted(root.iterdir()):
    bj, ej = d / "new" / "benchmark.json", d / "new" / "estimates.json"
    if not (bj.exists() and ej.exists()):
        continue
    fid = json.loads(bj.read_text())["function_id"]
    est = json.loads(ej.read_text())
    rows.append((fid, est["mean"]["point_estimate"], est["mean"]["standard_error"]))
base = {f: m for f, m, _ in rows}.get(baseline)
if base is None:
    sys.exit(f"baseline {baseline!r} not found in {root}")
print(f"| benchmark | mean | ± s.e. | × {baseline} |")
print("|---|---:|---:|---:|")
for fid, mean, se in rows:
    unit, scale = ("ns", 1.0) if mean < 1e4 else ("µs", 1e-3)
    print(f"| `{fid}` | {mean * scale:.1f} {unit} | {se * scale:.1f} | {mean / base:.1f} |")
