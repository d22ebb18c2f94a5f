"""Reads a session with the stretchcap Python package (python/, on PYTHONPATH) and prints
one JSON object: rows per stream (WAL rows included), the torn WAL tails met, and checks of
what a lab script relies on (units as field metadata, a wall_time column, the session id).

Usage: python3 open_session.py SESSION_DIR
"""

import json
import sys

import pyarrow.compute as pc

import stretchcap


def main() -> int:
    s = stretchcap.open_session(sys.argv[1])
    rows = {}
    for name in s.streams:
        t = s.table(name)
        rows[name] = t.num_rows
        if t.num_rows == 0:
            continue
        time = t.schema.metadata[b"stretchcap.time_column"].decode()
        assert t.schema.field(time).metadata[b"unit"] == b"ns", (name, t.schema.field(time))
        assert t.schema.metadata[b"stretchcap.session_id"].decode() == s.id
        assert pc.all(pc.equal(t["session_id"], s.id)).as_py()
        wall_us = pc.cast(t["wall_time"], "int64").to_pylist()
        host_ns = t[time].to_pylist()
        assert all(w == (s.wall_origin_ns + h) // 1000 for w, h in zip(wall_us, host_ns)), name
        t.slice(0, 3).to_pylist()  # plain Python rows, wall_time as datetime
    print(json.dumps({"session_id": s.id, "state": s.state, "rows": rows, "torn_tails": s.torn_tails}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
