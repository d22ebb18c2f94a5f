"""Reads a stretchcap archive with the `deltalake` Python package (delta-rs), as a lab
script would, and prints one JSON object: rows per stream table and session, and the
sessions table's rows.

    python3 archive_read.py ARCHIVE_DIR
"""

import json
import os
import pathlib
import sys
import warnings

from deltalake import DeltaTable


def main(root: str) -> None:
    # deltalake deprecates its pyarrow engine for to_pyarrow_table; the rows are the same.
    warnings.simplefilter("ignore", DeprecationWarning)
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
    sys.stdout.flush()
    # deltalake 1.7's native threads abort the interpreter's teardown now and then
    # ("terminate called without an active exception", exit 134) after everything was read
    # and printed; leave without that teardown.
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv[1])
