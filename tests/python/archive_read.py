"""Reads a stretchcap archive with the `deltalake` Python package (delta-rs), as a lab
script would, and prints one JSON object: rows per stream table and session, and the
sessions table's rows.

    python3 archive_read.py ARCHIVE_DIR
"""

import json
import pathlib
import sys

from deltalake import DeltaTable


def main(root: str) -> None:
    root_path = pathlib.Path(root)
    streams = {}
    for table_dir in sorted((root_path / "streams").iterdir()):
        table = DeltaTable(str(table_dir)).to_pyarrow_table()
        per_session = {}
        for sid in table.column("session_id").to_pylist():
            per_session[sid] = per_session.get(sid, 0) + 1
        streams[table_dir.name] = per_session
    sessions = DeltaTable(str(root_path / "sessions")).to_pyarrow_table().to_pylist()
    print(json.dumps({"streams": streams, "sessions": sessions}))


if __name__ == "__main__":
    main(sys.argv[1])
