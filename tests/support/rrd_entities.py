#!/usr/bin/env python3
"""Reads a rerun recording back and prints, as JSON, every entity path in it with its row count,
timelines and component columns. The twin's recording test calls this (rerun-sdk 0.36.3)."""

import json
import sys

import rerun.experimental as rrx


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: rrd_entities.py FILE.rrd", file=sys.stderr)
        return 2
    entities: dict[str, dict] = {}
    for chunk in rrx.RrdReader(sys.argv[1]).stream().to_chunks():
        path = str(chunk.entity_path).lstrip("/")
        entry = entities.setdefault(
            path, {"rows": 0, "static": False, "timelines": set(), "columns": set()}
        )
        entry["rows"] += chunk.num_rows
        entry["static"] = entry["static"] or bool(chunk.is_static)
        entry["timelines"].update(chunk.timeline_names)
        entry["columns"].update(chunk.to_record_batch().schema.names)
    for entry in entities.values():
        entry["timelines"] = sorted(entry["timelines"])
        entry["columns"] = sorted(entry["columns"])
    json.dump({"entities": entities}, sys.stdout, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
