"""Reads one of iom-viz's MCAP recordings with the PyPI `mcap` reader (the other side's
code, not ours) and checks it as Foxglove would see it: every schema is JSON Schema
(checked by `jsonschema`), every message is JSON valid against its channel's schema, the
summary and the metadata record are there. Prints what it found as one JSON object."""
import json
import sys

import jsonschema
from mcap.reader import make_reader


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            raise SystemExit("no summary section")
        schemas = {}
        for sid, s in summary.schemas.items():
            if s.encoding != "jsonschema":
                raise SystemExit(f"schema {s.name}: encoding {s.encoding}")
            doc = json.loads(s.data)
            jsonschema.Draft202012Validator.check_schema(doc)
            if doc.get("title") != s.name:
                raise SystemExit(f"schema {s.name}: title {doc.get('title')}")
            schemas[sid] = jsonschema.Draft202012Validator(doc)
        counts = {}
        events = []
        compression = sorted({c.compression for c in summary.chunk_indexes})
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding != "json":
                raise SystemExit(f"{channel.topic}: encoding {channel.message_encoding}")
            schemas[schema.id].validate(json.loads(message.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/iom/events":
                events.append(json.loads(message.data)["kind"])
        meta = [m for m in reader.iter_metadata()]
    stats = summary.statistics
    print(json.dumps({
        "counts": counts,
        "events": events,
        "schemas": sorted(s.name for s in summary.schemas.values()),
        "message_count": stats.message_count if stats else None,
        "compression": compression,
        "metadata": {m.name: json.loads(m.metadata["meta"]) for m in meta},
    }))


if __name__ == "__main__":
    main(sys.argv[1])
