"""Read an iom-viz .rrd back with Rerun's own reader (rerun-sdk, rerun.experimental.RrdReader)
and check it against what the Rust side expects (tests/rerun_rrd.rs writes the JSON).

usage: rerun_check.py FILE.rrd EXPECTED.json

Checks: one recording (application id iom-viz) and a blueprint with the robot, ball,
time-series and text-log views; every documented entity path of every lane; the rows per
timeline (stamp and sim_time) of each plot and 3D entity; world/<lane>/slave_desired's
quaternions against the session's R_sd (1e-6: Rerun stores f32); tracking_error against
|log(R_s^T R_sd)| (1e-12: stored as f64); and the event log.
"""

import json
import sys
from collections import defaultdict

import pyarrow as pa
import rerun.experimental as rx


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def ns(col):
    return col.cast(pa.int64()).to_pylist()


def main():
    rrd, expected_path = sys.argv[1], sys.argv[2]
    with open(expected_path) as f:
        exp = json.load(f)
    r = rx.RrdReader(rrd)
    recs = r.recordings()
    if len(recs) != 1:
        fail(f"expected one recording, got {recs}")
    if recs[0].application_id != "iom-viz":
        fail(f"application id {recs[0].application_id!r}")

    # Blueprint: the view classes and that every lane has its views.
    bps = r.blueprints()
    if not bps:
        fail("no blueprint in the file")
    classes = defaultdict(list)
    for ch in r.stream(store=bps[0]):
        b = ch.to_record_batch()
        if "ViewBlueprint:class_identifier" in b.schema.names:
            d = b.select(["ViewBlueprint:class_identifier", "ViewBlueprint:display_name"]).to_pydict()
            for c, n in zip(d["ViewBlueprint:class_identifier"], d["ViewBlueprint:display_name"]):
                classes[c[0]].append(n[0] if n else "")
    for c in ["3D", "TimeSeries", "TextLog"]:
        if not classes.get(c):
            fail(f"blueprint has no {c} view: {dict(classes)}")
    for lane in exp["lanes"]:
        if f"ball {lane}" not in classes["3D"]:
            fail(f"no ball view for {lane}")
        rows = [n for n in classes["TimeSeries"] if n.startswith(f"{lane}: ")]
        if len(rows) != 5:
            fail(f"{lane}: {len(rows)} plot rows in the blueprint, expected 5")

    # Data: the temporal and static chunks of every entity.
    temporal = defaultdict(list)
    static = set()
    for ch in r.stream(store=recs[0]):
        if ch.is_static:
            static.add(ch.entity_path)
        else:
            temporal[ch.entity_path].append(ch.to_record_batch())

    def rows(entity, column):
        """(stamp, sim_time, value) of the rows where `column` is set, sorted by sim_time."""
        out = []
        for b in temporal.get(entity, []):
            names = b.schema.names
            if "stamp" not in names or "sim_time" not in names:
                fail(f"{entity}: a chunk without the stamp/sim_time timelines: {names}")
            if column not in names:
                continue
            st, sim = ns(b.column("stamp")), ns(b.column("sim_time"))
            vals = b.column(column).to_pylist()
            for s, t, v in zip(st, sim, vals):
                if None in (s, t):
                    fail(f"{entity}: a row missing a timeline")
                if v is not None:
                    out.append((s, t, v))
        out.sort(key=lambda x: x[1])
        return out

    if "/ball/boundary" not in static:
        fail("no static /ball/boundary")
    if "/ball/boundary" in temporal:
        fail("/ball/boundary logged on a timeline")
    events = rows("/events", "TextLog:text")
    if len(events) < exp["events_min"]:
        fail(f"{len(events)} entries on /events, expected >= {exp['events_min']}")

    spatial = {
        "world/{}/master": "Transform3D:quaternion",
        "world/{}/slave": "Transform3D:quaternion",
        "world/{}/slave_desired": "Transform3D:quaternion",
        "world/{}/kappa": "Arrows3D:vectors",
        "ball/{}/log_m": "Points3D:positions",
        "ball/{}/log_s": "Points3D:positions",
        "ball/{}/log_sd": "Points3D:positions",
        "ball/{}/gamma": "LineStrips3D:strips",
        "ball/{}/gamma_perp": "LineStrips3D:strips",
    }
    checked = 0
    for lane, e in exp["lanes"].items():
        steps = e["steps"]
        for plot in exp["plot_names"]:
            ent = f"/plots/{lane}/{plot}"
            if ent not in static:
                fail(f"{ent}: no static SeriesLines")
            got = rows(ent, "Scalars:scalars")
            want = e["plots"][plot]
            if len(got) != want:
                fail(f"{ent}: {len(got)} rows, expected {want}")
            width = 1 if plot in ("tracking_error", "kappa_misalignment", "theta_min", "degenerate_margin") else 3
            if any(len(v) != width for _, _, v in got):
                fail(f"{ent}: rows not of width {width}")
        for pattern, column in spatial.items():
            ent = "/" + pattern.format(lane)
            got = rows(ent, column)
            if len(got) != e["spatial_rows"]:
                fail(f"{ent}: {len(got)} rows on stamp/sim_time, expected {e['spatial_rows']}")
        links = [rows(f"/world/{lane}/robot/link{j}", "Transform3D:quaternion") for j in range(1, 6)]
        n = len(links[0])
        if not (1 <= n <= e["spatial_rows"]) or any(len(l) != n for l in links):
            fail(f"{lane}: link rows {[len(l) for l in links]}")
        for j in range(1, 6):
            for leaf in ["arm", "axle"]:
                if f"/world/{lane}/robot/link{j}/{leaf}" not in static:
                    fail(f"/world/{lane}/robot/link{j}/{leaf} not static")

        # R_sd: every logged row against the session's value at its stamp.
        want = {row[0]: row[1:] for row in e["r_sd"]}
        for s, t, q in rows(f"/world/{lane}/slave_desired", "Transform3D:quaternion"):
            if s not in want:
                fail(f"{lane}: slave_desired at stamp {s} ns, which is no step")
            q = q[0]
            d = max(abs(a - b) for a, b in zip(q, want[s]))
            if d > 1e-6:
                fail(f"{lane}: slave_desired at {s} ns is {q}, R_sd is {want[s]} (max diff {d:.2e})")
            checked += 1
        got = rows(f"/plots/{lane}/tracking_error", "Scalars:scalars")
        want_te = e["tracking_error"]
        if [g[0] for g in got] != [w[0] for w in want_te]:
            fail(f"{lane}: tracking_error stamps differ from the steps'")
        for (s, t, v), (_, w) in zip(got, want_te):
            if abs(v[0] - w) > 1e-12:
                fail(f"{lane}: tracking_error at {s} ns is {v[0]}, expected {w}")
        if any(s != t for s, t, _ in got):
            fail(f"{lane}: stamp and sim_time differ for a run that starts at 0")
    print(f"ok: {len(exp['lanes'])} lanes, {checked} R_sd rows within 1e-6, {len(events)} events")


if __name__ == "__main__":
    main()
