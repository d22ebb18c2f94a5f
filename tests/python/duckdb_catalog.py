"""DuckDB over sessions: the units in a segment's Parquet footer (parquet_kv_metadata, no
Arrow needed) and stretchcap.sessions(root), one row per session. Prints one JSON object.

Usage: python3 duckdb_catalog.py ROOT SESSION_DIR
"""

import json
import pathlib
import sys

import duckdb

import stretchcap


def main() -> int:
    root, session = sys.argv[1], pathlib.Path(sys.argv[2])
    segment = sorted((session / "streams" / "mocap_frames").glob("seg-*.parquet"))[0]
    kv = dict(
        (k.decode(), v.decode())
        for k, v in duckdb.sql(f"SELECT key, value FROM parquet_kv_metadata('{segment}')").fetchall()
        if not k.startswith(b"ARROW:")
    )
    rel = stretchcap.sessions(root)
    listed = rel.order("session_id").fetchall()
    columns = rel.columns
    sessions = [dict(zip(columns, (v.isoformat() if hasattr(v, "isoformat") else v for v in r))) for r in listed]
    print(json.dumps({"kv": kv, "sessions": sessions}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
