#!/usr/bin/env python3
"""How still a simulated sheet's cells are in its rest pauses: for 2 s windows (1 s apart),
the cells' spread (10th to 90th percentile over the median) as the board read them and as
the truth model gave them, with the largest driving value in the window (0 in a pause).

    stretchcap simulate --scenario wrist --duration 60 --rest-pauses 15,5 --out /tmp/pz --no-c3d
    python3 scripts/pause_spread.py /tmp/pz

This is what docs/learning.md cites for the drift tracker's stillness test.
"""
import glob
import json
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


def stream(session, name):
    files = sorted(glob.glob(f"{session}/streams/{name}/*.parquet"))
    if not files:
        sys.exit(f"pause_spread: {session} has no {name} segments")
    return pa.concat_tables([pq.read_table(f) for f in files])


def spread(x):
    lo, hi, med = np.percentile(x, 10, 0), np.percentile(x, 90, 0), np.median(x, 0)
    return (hi - lo) / med


def main(session, window_s=2.0):
    cells, truth = stream(session, "cell_frames"), stream(session, "truth_rounds")
    t = np.array(cells["host_time_ns"].to_pylist(), dtype=float) / 1e9
    t -= t[0]
    read = np.array(cells["cells_pf"].to_pylist())
    model = np.array(truth["model_pf"].to_pylist())
    drive = np.abs(np.array(truth["drive"].to_pylist()))
    rows = []
    for t0 in np.arange(0.0, t[-1] - window_s, 1.0):
        w = (t >= t0) & (t < t0 + window_s)
        s, m = spread(read[w]), spread(model[w])
        rows.append({
            "window_start_s": float(t0),
            "rounds": int(w.sum()),
            "drive_max": round(float(drive[w].max()), 3),
            "cells_spread_median_pct": round(100 * float(np.median(s)), 2),
            "cells_spread_max_pct": round(100 * float(s.max()), 2),
            "truth_spread_max_pct": round(100 * float(m.max()), 2),
        })
    print(json.dumps({"session": session, "window_s": window_s, "rows": rows}, indent=1))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: pause_spread.py SESSION")
    main(sys.argv[1])
