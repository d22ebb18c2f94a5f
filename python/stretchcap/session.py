"""A recorded session, read-only: each stream's Parquet segments and the rows still in its
write-ahead logs, as one pyarrow table per stream.

A session directory holds ``manifest.json`` and ``streams/NAME/`` with ``seg-NNNNNN.parquet``
segments and ``wal-NNNNNN.arrows`` write-ahead logs (Arrow IPC streams, one batch per
flush). A WAL and a segment with the same number hold the same rows (compaction writes the
segment, then deletes the WAL), so for each number the segment is read if it exists and
the WAL otherwise. A WAL being written, or left by a killed writer, ends in a torn batch at
most; its intact batches are read and the tail is reported in ``Session.torn_tails``.
Nothing is written, locked or recovered: a session that a writer holds is read as it is.
"""

from __future__ import annotations

import json
import pathlib
import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

SCHEMA_KEY = b"stretchcap.schema"
TIME_COLUMN_KEY = b"stretchcap.time_column"
SESSION_ID_KEY = b"stretchcap.session_id"
_FILE = re.compile(r"^(seg|wal)-(\d+)\.(parquet|arrows)$")


class SessionError(Exception):
    """A session file that cannot be read, named with what is wrong."""


@dataclass
class StreamFiles:
    """The files of one stream, by sequence number."""

    segments: Dict[int, pathlib.Path] = field(default_factory=dict)
    wals: Dict[int, pathlib.Path] = field(default_factory=dict)

    def sequence(self) -> List[int]:
        return sorted(set(self.segments) | set(self.wals))


def stream_files(stream_dir: pathlib.Path) -> StreamFiles:
    """Segments and WALs of a stream folder (unfinished ``.tmp`` compactions and the
    quarantine folder left out)."""
    files = StreamFiles()
    if not stream_dir.is_dir():
        return files
    for path in stream_dir.iterdir():
        m = _FILE.match(path.name)
        if not m or (m.group(1) == "seg") != (m.group(3) == "parquet"):
            continue
        (files.segments if m.group(1) == "seg" else files.wals)[int(m.group(2))] = path
    return files


def read_wal(path: pathlib.Path):
    """The intact batches of a WAL, its schema, and the bytes of a torn tail (0 if none).

    Raises FileNotFoundError if the WAL is gone (compacted meanwhile)."""
    data = path.read_bytes()
    if not data:
        return None, [], 0
    batches = []
    stream = pa.BufferReader(pa.py_buffer(data))
    try:
        reader = pa.ipc.open_stream(stream)
    except pa.ArrowInvalid:
        # A header cut short: the writer was killed while creating it.
        return None, [], len(data)
    while True:
        try:
            batches.append(reader.read_next_batch())
        except StopIteration:
            return reader.schema, batches, 0
        except (pa.ArrowInvalid, OSError):
            return reader.schema, batches, len(data) - _intact_length(data, len(batches))


def _intact_length(data: bytes, batches: int) -> int:
    """Bytes of the schema message and the first ``batches`` record batches."""
    stream = pa.BufferReader(pa.py_buffer(data))
    reader = pa.ipc.MessageReader.open_stream(stream)
    for _ in range(batches + 1):
        reader.read_next_message()
    return stream.tell()


def _time_column(schema: pa.Schema) -> Optional[str]:
    meta = schema.metadata or {}
    name = meta.get(TIME_COLUMN_KEY)
    return name.decode() if name else None


class Session:
    """One session directory, opened read-only (see the module's doc)."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        manifest = self.path / "manifest.json"
        try:
            self.manifest = json.loads(manifest.read_text())
        except FileNotFoundError:
            raise SessionError(f"{self.path}: not a stretchcap session (no manifest.json)") from None
        except json.JSONDecodeError as e:
            raise SessionError(f"{manifest}: not valid JSON: {e}") from None
        self.id: str = self.manifest["session_id"]
        self.state: str = self.manifest["state"]
        self.wall_origin_ns: int = int(self.manifest["anchors"]["wall_origin_ns"])
        #: Torn WAL tails met by the last reads: file -> bytes not read.
        self.torn_tails: Dict[str, int] = {}

    def __repr__(self) -> str:
        return f"Session({self.id!r}, state={self.state!r}, streams={self.streams})"

    @property
    def streams(self) -> List[str]:
        """The streams the manifest or the folder names, sorted."""
        names = set(self.manifest.get("streams", {}))
        root = self.path / "streams"
        if root.is_dir():
            names |= {p.name for p in root.iterdir() if p.is_dir()}
        return sorted(names)

    def table(self, stream: str, wall_time: bool = True, session_id: bool = True) -> pa.Table:
        """Every row of ``stream`` in order: its segments, then rows still in WALs.

        Columns keep their units as field metadata (``b"unit"``). With ``wall_time``, a
        ``wall_time`` column (timestamp, µs, UTC) from the session's wall-clock anchor and
        the stream's time column (which keeps nanoseconds); with ``session_id``, a ``session_id`` column. The table's
        schema metadata carries ``stretchcap.session_id``."""
        if stream not in self.streams:
            raise SessionError(f"{self.path}: no stream {stream!r} (streams: {', '.join(self.streams)})")
        tables, schema = self._read(stream)
        if schema is None:
            return pa.table({})
        table = pa.Table.from_batches([], schema=schema) if not tables else pa.concat_tables(tables)
        table = table.replace_schema_metadata({**(schema.metadata or {}), SESSION_ID_KEY: self.id.encode()})
        time = _time_column(schema)
        if wall_time and time and time in table.column_names and "wall_time" not in table.column_names:
            # Microseconds: Python's datetime holds no finer, and to_pylist() of nanosecond
            # timestamps fails without pandas; the time column keeps the nanoseconds.
            ns = pc.add(pc.cast(table[time], pa.int64()), pa.scalar(self.wall_origin_ns, pa.int64()))
            us = pc.divide(ns, pa.scalar(1000, pa.int64()))
            wall = pc.cast(us, pa.timestamp("us", tz="UTC"))
            table = table.append_column(pa.field("wall_time", wall.type, metadata={b"unit": b"us"}), wall)
        if session_id:
            ids = pa.array([self.id] * table.num_rows, pa.string())
            table = table.append_column("session_id", ids)
        return table

    def pandas(self, stream: str, **kw):
        """``table(stream)`` as a pandas DataFrame (pandas needed)."""
        return self.table(stream, **kw).to_pandas()

    def polars(self, stream: str, **kw):
        """``table(stream)`` as a polars DataFrame (polars needed)."""
        import polars

        return polars.from_arrow(self.table(stream, **kw))

    def _read(self, stream: str):
        stream_dir = self.path / "streams" / stream
        tables: List[pa.Table] = []
        schema: Optional[pa.Schema] = None
        files = stream_files(stream_dir)
        for seq in files.sequence():
            segment = files.segments.get(seq)
            if segment is None:
                try:
                    wal_schema, batches, torn = read_wal(files.wals[seq])
                except FileNotFoundError:
                    # Compacted between the listing and now: its segment is there.
                    segment = stream_files(stream_dir).segments.get(seq)
                    if segment is None:
                        raise SessionError(f"{files.wals[seq]}: vanished without a segment") from None
                else:
                    if torn:
                        self.torn_tails[str(files.wals[seq])] = torn
                    if wal_schema is not None:
                        schema = schema or wal_schema
                        if batches:
                            tables.append(pa.Table.from_batches(batches, schema=wal_schema))
                    continue
            try:
                t = pq.read_table(segment)
            except (pa.ArrowInvalid, OSError) as e:
                raise SessionError(f"{segment}: cannot read the segment: {e}") from None
            schema = schema or t.schema
            tables.append(t)
        if schema is not None:
            tables = [t.cast(schema) if not t.schema.equals(schema, check_metadata=False) else t for t in tables]
        return tables, schema


def open_session(path) -> Session:
    """Opens the session directory ``path`` read-only."""
    return Session(path)
