"""Reads a stretchcap session with pyarrow alone, as any lab script would.

Usage: python3 check_session.py SESSION_DIR EXPECTED_JSON
EXPECTED_JSON maps stream name -> expected row count.
Checks: every segment opens, row counts match, schema metadata names the stream and its
version, unit metadata is present where declared, and the manifest describes the session.
"""

import json
import pathlib
import sys

import pyarrow.parquet as pq


def main() -> int:
    session = pathlib.Path(sys.argv[1])
    expected = json.loads(sys.argv[2])
    manifest = json.loads((session / "manifest.json").read_text())
    assert manifest["format_version"] == 1, manifest["format_version"]
    assert manifest["software"]["name"] == "stretchcap"
    assert manifest["state"] == "closed", manifest["state"]
    for stream, rows in expected.items():
        segments = sorted((session / "streams" / stream).glob("seg-*.parquet"))
        assert segments, f"{stream}: no segments"
        total = 0
        for seg in segments:
            table = pq.read_table(seg)
            meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
            assert meta.get("stretchcap.schema") == stream, (seg, meta)
            version = int(meta["stretchcap.schema_version"])
            assert version == manifest["streams"][stream]["schema_version"], (seg, version)
            time_col = meta["stretchcap.time_column"]
            unit = table.schema.field(time_col).metadata[b"unit"].decode()
            assert unit == "ns", (seg, unit)
            total += table.num_rows
        assert total == rows, f"{stream}: {total} rows, expected {rows}"
        print(f"{stream}: {total} rows in {len(segments)} segment(s), schema v{version}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
