"""Every session under a folder as one DuckDB relation, read from footers and WALs only."""

from __future__ import annotations

import pathlib
from typing import Dict, List, Optional

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from .session import Session, SessionError, _time_column, read_wal, stream_files


def _segment_summary(path: pathlib.Path):
    """Rows and host-time span of a segment from its footer (row-group statistics)."""
    meta = pq.read_metadata(path)
    schema = pq.read_schema(path)
    time = _time_column(schema)
    first = last = None
    if time is not None:
        col = schema.get_field_index(time)
        for g in range(meta.num_row_groups):
            stats = meta.row_group(g).column(col).statistics
            if stats is None or not stats.has_min_max:
                # No statistics: read the one column.
                values = pq.read_table(path, columns=[time])[time]
                lo, hi = pc.min(values).as_py(), pc.max(values).as_py()
            else:
                lo, hi = stats.min, stats.max
            first = lo if first is None else min(first, lo)
            last = hi if last is None else max(last, hi)
    return meta.num_rows, first, last


def _stream_summary(stream_dir: pathlib.Path):
    rows, first, last = 0, None, None
    files = stream_files(stream_dir)
    for seq in files.sequence():
        if seq in files.segments:
            n, lo, hi = _segment_summary(files.segments[seq])
        else:
            try:
                schema, batches, _ = read_wal(files.wals[seq])
            except FileNotFoundError:
                continue
            time = _time_column(schema) if schema is not None else None
            n, lo, hi = sum(b.num_rows for b in batches), None, None
            if time and n:
                values = pa.chunked_array([b.column(time) for b in batches])
                lo, hi = pc.min(values).as_py(), pc.max(values).as_py()
        rows += n
        if lo is not None:
            first = lo if first is None else min(first, lo)
            last = hi if last is None else max(last, hi)
    return rows, first, last


def _layout(config) -> Optional[str]:
    if not isinstance(config, dict):
        return None
    session = config.get("session")
    if isinstance(session, dict) and isinstance(session.get("layout"), str):
        return session["layout"]
    layout = config.get("layout")
    return layout if isinstance(layout, str) else None


def session_rows(root) -> pa.Table:
    """One row per session under ``root`` (searched recursively): id, path, state, software
    version, layout, first and last wall time, duration, and ``rows_STREAM`` per stream."""
    root = pathlib.Path(root)
    found: List[Dict] = []
    streams: set = set()
    for manifest in sorted(root.rglob("manifest.json")):
        if "streams" in manifest.parent.parts[len(root.parts):]:
            continue
        try:
            s = Session(manifest.parent)
        except SessionError:
            continue
        row = {
            "session_id": s.id,
            "path": str(s.path),
            "state": s.state,
            "software_version": s.manifest.get("software", {}).get("version"),
            "layout": _layout(s.manifest.get("config")),
        }
        first = last = None
        for name in s.streams:
            n, lo, hi = _stream_summary(s.path / "streams" / name)
            row[f"rows_{name}"] = n
            streams.add(name)
            if lo is not None:
                first = lo if first is None else min(first, lo)
                last = hi if last is None else max(last, hi)
        origin = s.wall_origin_ns
        row["first_wall_time"] = None if first is None else origin + int(first)
        row["last_wall_time"] = None if last is None else origin + int(last)
        row["duration_s"] = None if first is None else (int(last) - int(first)) / 1e9
        found.append(row)
    columns = {
        "session_id": pa.array([r["session_id"] for r in found], pa.string()),
        "path": pa.array([r["path"] for r in found], pa.string()),
        "state": pa.array([r["state"] for r in found], pa.string()),
        "software_version": pa.array([r["software_version"] for r in found], pa.string()),
        "layout": pa.array([r["layout"] for r in found], pa.string()),
        "first_wall_time": pa.array([r["first_wall_time"] for r in found], pa.timestamp("ns", tz="UTC")),
        "last_wall_time": pa.array([r["last_wall_time"] for r in found], pa.timestamp("ns", tz="UTC")),
        "duration_s": pa.array([r["duration_s"] for r in found], pa.float64()),
    }
    for name in sorted(streams):
        columns[f"rows_{name}"] = pa.array([r.get(f"rows_{name}") for r in found], pa.int64())
    return pa.table(columns)


def sessions(root, connection=None):
    """``session_rows(root)`` as a DuckDB relation (on ``connection``, or DuckDB's default)."""
    import duckdb

    table = session_rows(root)
    con = connection if connection is not None else duckdb.default_connection()
    return con.from_arrow(table)
