#!/usr/bin/env python3
"""Print the Markdown tables of docs/benchmarks.md from criterion's results.

One table per criterion group: mean time per iteration, its standard error, and each
row's ratio to a baseline measured in the same run (the ratio is what compares across
machines and loads). A row that declares `Throughput::Elements(N)` is shown per element
(mean and s.e. divided by N, its id followed by "per element, N per iteration"), so a
slice of N mappings reads against the single-call rows. Above each table a line gives when the results were written, the
machine (CPU count and model) and the 1-minute load average when the table was printed:
run it right after `cargo bench`, so that the load describes the run.

usage:
  python3 benches/table.py GROUP [BASELINE_ID]   e.g. geometry baseline/quat_mul
  python3 benches/table.py --all                 every group of docs/benchmarks.md

BASELINE_ID defaults to the group's usual baseline (see GROUPS). Results are read from
$CARGO_TARGET_DIR/criterion, else target/criterion of this repository; --criterion-dir
overrides both.
"""
import argparse
import datetime
import json
import os
import pathlib
import subprocess
import sys
import time

# The groups of docs/benchmarks.md, in its order, with the baseline of each and the bench
# target that writes it.
GROUPS = {
    "geometry": ("baseline/quat_mul", "geometry"),
    "session": ("iom_mapping_only", "session"),
    "frame": ("baseline/empty_frame", "frame"),
    "plots": ("baseline/empty_frame", "plots"),
}

# What a row measures where its id does not say it; printed after the id, as in the docs.
ROW_NOTES = {
    ("frame", "frame/app"): "geometry mode",
    ("frame", "frame/app_lesson"): "lesson mode, Lemma 1 step",
    ("frame", "frame/robot_side_by_side"): (
        "1/60 s = ~17 control steps × 3 lanes, linked geometry, three 3D scenes, panel, summary"
    ),
    ("frame", "frame/robot_side_by_side_plots"): (
        "the same with the live plots open: 3 lanes × 3 plots, 10 s window, "
        "history fed by the simulation"
    ),
    ("geometry", "map_slice/iom"): "the scalar map over the slice",
    ("geometry", "map_batch/iom"): "geometry::batch, AVX lanes where the CPU has them",
    ("geometry", "iom_batch/command"): "R_sd, p_sd, θ_min and status without the distance and margin; AVX lanes",
    ("geometry", "fastmath_slice/atan_ratio_x4"): "wide::f64x4 (SSE2), all five intervals",
    ("plots", "history/record_3_lanes"): "one step of three lanes into the rings",
    ("plots", "decimate/60k_to_2000"): "one line, 60 s, sample by sample",
    ("plots", "decimate/60k_11_series_to_800"): "one lane's row, 60 s, from the blocks",
}

# Printing the table this long after criterion wrote its results means the load average
# no longer describes the run.
STALE_AFTER_S = 15 * 60


def criterion_root(arg):
    if arg:
        return pathlib.Path(arg)
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        return pathlib.Path(target) / "criterion"
    return pathlib.Path(__file__).resolve().parent.parent / "target" / "criterion"


def cpu_model():
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "CPU model unknown"


def commit():
    """The measured code's commit, if this is a git checkout."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=pathlib.Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip() or None
    except (OSError, subprocess.CalledProcessError):
        return None


def machine_line(written_at):
    """`_Measured … · commit … · N CPUs, model · load L (1-min average)_`, the docs' format."""
    when = datetime.datetime.fromtimestamp(written_at, datetime.timezone.utc)
    rev = commit()
    try:
        load = f"{os.getloadavg()[0]:.2f} (1-min average)"
    except OSError:
        load = "not available"
    return (
        f"_Measured {when:%Y-%m-%d %H:%M} UTC"
        + (f" · commit {rev}" if rev else "")
        + f" · {os.cpu_count()} CPUs, {cpu_model()} · load {load}_"
    )


def elements(benchmark):
    """N of a row's `Throughput::Elements(N)`, else None."""
    t = benchmark.get("throughput")
    if isinstance(t, dict):
        n = t.get("Elements")
        if isinstance(n, int) and n > 0:
            return n
    return None


def read_group(root, group):
    """Rows (function id, mean ns, s.e. ns, elements or None) and the newest results'
    time, or an error. Mean and s.e. are per element where the row declares elements."""
    gdir = root / group
    if not gdir.is_dir():
        bench = GROUPS.get(group, (None, group))[1]
        return None, (
            f"no criterion results for group {group!r} in {gdir}: "
            f"run `cargo bench --bench {bench}` first"
        )
    rows, newest = [], 0.0
    for d in sorted(gdir.iterdir()):
        bj, ej = d / "new" / "benchmark.json", d / "new" / "estimates.json"
        if not (bj.is_file() and ej.is_file()):
            continue
        try:
            bench = json.loads(bj.read_text())
            fid = bench["function_id"]
            mean = json.loads(ej.read_text())["mean"]
            n = elements(bench)
            per = n or 1
            rows.append((fid, mean["point_estimate"] / per, mean["standard_error"] / per, n))
        except (OSError, ValueError, KeyError, TypeError) as e:
            return None, f"unreadable criterion result in {d}: {e}"
        newest = max(newest, ej.stat().st_mtime)
    if not rows:
        return None, f"{gdir} holds no finished criterion results (new/estimates.json)"
    return (rows, newest), None


def fmt_time(ns):
    return f"{ns:.1f} ns" if ns < 1e4 else f"{ns * 1e-3:.1f} µs"


def fmt_se(ns, mean_ns):
    # The standard error is given in the unit of its mean.
    return f"{ns:.1f}" if mean_ns < 1e4 else f"{ns * 1e-3:.1f}"


def fmt_ratio(r):
    return f"{r:.2f}" if r < 0.1 else f"{r:.1f}"


def table(root, group, baseline):
    """The table's lines, or an error message."""
    data, err = read_group(root, group)
    if err:
        return None, err
    rows, newest = data
    base = {fid: mean for fid, mean, _, _ in rows}.get(baseline)
    if base is None:
        found = ", ".join(fid for fid, _, _, _ in rows)
        return None, f"baseline {baseline!r} not in group {group!r} (found: {found})"
    if time.time() - newest > STALE_AFTER_S:
        age_min = (time.time() - newest) / 60
        print(
            f"note: {group}: results are {age_min:.0f} min old; the load shown is today's, "
            "not the run's",
            file=sys.stderr,
        )
    out = [
        machine_line(newest),
        "",
        f"| benchmark | mean | ± s.e. | × {baseline} |",
        "|---|---:|---:|---:|",
    ]
    for fid, mean, se, n in rows:
        notes = [x for x in (ROW_NOTES.get((group, fid)),) if x]
        if n:
            notes.append(f"per element, {n} per iteration")
        name = f"`{fid}`" + (f" ({'; '.join(notes)})" if notes else "")
        out.append(f"| {name} | {fmt_time(mean)} | {fmt_se(se, mean)} | {fmt_ratio(mean / base)} |")
    return out, None


def main(argv):
    p = argparse.ArgumentParser(
        description="Print docs/benchmarks.md's tables from criterion's results.",
        epilog="groups: " + ", ".join(f"{g} (baseline {b})" for g, (b, _) in GROUPS.items()),
    )
    p.add_argument("group", nargs="?", help="criterion group, e.g. geometry")
    p.add_argument("baseline", nargs="?", help="function id of the baseline row")
    p.add_argument("--all", action="store_true", help="every group of docs/benchmarks.md")
    p.add_argument("--criterion-dir", help="criterion's output directory")
    a = p.parse_args(argv)
    root = criterion_root(a.criterion_dir)

    if a.all:
        if a.group:
            p.error("--all takes no GROUP")
        jobs = [(g, b) for g, (b, _) in GROUPS.items()]
    elif a.group:
        baseline = a.baseline or GROUPS.get(a.group, (None,))[0]
        if baseline is None:
            p.error(f"group {a.group!r} has no default baseline: give BASELINE_ID")
        jobs = [(a.group, baseline)]
    else:
        p.error("give GROUP [BASELINE_ID] or --all")

    failed = 0
    for i, (group, baseline) in enumerate(jobs):
        lines, err = table(root, group, baseline)
        if err:
            print(f"table.py: {err}", file=sys.stderr)
            failed += 1
            continue
        if i:
            print()
        if a.all:
            print(f"### {group}\n")
        print("\n".join(lines))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
