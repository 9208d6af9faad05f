"""Dump what an iom-viz .rrd holds, read with Rerun's own reader (rerun-sdk,
rerun.experimental.RrdReader), as JSON on stdout for tests/rerun_live.rs to check.

usage: rerun_dump.py FILE.rrd

Prints {"recordings": [application ids], "static": [entity paths], "rows": {entity: rows
on the stamp timeline}, "slave_desired": {lane: [[stamp_ns, [x, y, z, w]], ...]},
"events": [texts on /events]}.
"""

import json
import sys
from collections import defaultdict

import pyarrow as pa
import rerun.experimental as rx


def main():
    r = rx.RrdReader(sys.argv[1])
    recs = r.recordings()
    out = {
        "recordings": [x.application_id for x in recs],
        "static": [],
        "rows": defaultdict(int),
        "slave_desired": defaultdict(list),
        "events": [],
    }
    static = set()
    for rec in recs:
        for ch in r.stream(store=rec):
            if ch.is_static:
                static.add(ch.entity_path)
                continue
            b = ch.to_record_batch()
            if "stamp" not in b.schema.names:
                continue
            stamps = b.column("stamp").cast(pa.int64()).to_pylist()
            out["rows"][ch.entity_path] += sum(s is not None for s in stamps)
            parts = ch.entity_path.strip("/").split("/")
            if (
                len(parts) == 3
                and parts[0] == "world"
                and parts[2] == "slave_desired"
                and "Transform3D:quaternion" in b.schema.names
            ):
                for s, q in zip(stamps, b.column("Transform3D:quaternion").to_pylist()):
                    if s is not None and q:
                        out["slave_desired"][parts[1]].append([s, list(q[0])])
            if ch.entity_path == "/events" and "TextLog:text" in b.schema.names:
                out["events"] += [t[0] if isinstance(t, list) else t for t in b.column("TextLog:text").to_pylist() if t]
    out["static"] = sorted(static)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
