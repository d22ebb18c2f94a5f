"""An XDF file exported by `stretchcap export xdf`, read by pyxdf with its defaults, holds
the session's samples and timestamps: cells (pF), marker slots (track id, x, y, z mm, NaN
padded) and host time in seconds. Prints one JSON object of samples compared per stream.

Usage: python3 xdf_roundtrip.py SESSION_DIR FILE.xdf
"""

import json
import sys

import numpy as np
import pyxdf

import stretchcap


def markers(frame, slots):
    out = []
    for m in frame[:slots]:
        out += [m["track_id"], m["x_mm"], m["y_mm"], m["z_mm"]]
    return out + [np.nan] * (4 * slots - len(out))


def main() -> int:
    session, path = stretchcap.open_session(sys.argv[1]), sys.argv[2]
    streams, _ = pyxdf.load_xdf(path)
    by_name = {s["info"]["name"][0]: s for s in streams}
    report = {}
    for name in ("cell_frames", "synced_frames", "mocap_frames"):
        x = by_name[name]
        rows = session.table(name).to_pylist()
        ns = np.array([r["host_time_ns"] for r in rows], dtype=np.uint64)
        times = ns.astype(np.float64) * 1e-9
        channels = int(x["info"]["channel_count"][0])
        if name == "cell_frames":
            want = np.array([r["cells_pf"] for r in rows], dtype=np.float64)
        elif name == "synced_frames":
            slots = (channels - len(rows[0]["cells_pf"])) // 4
            want = np.array([r["cells_pf"] + markers(r["markers"], slots) for r in rows], dtype=np.float64)
        else:
            want = np.array([markers(r["markers"], channels // 4) for r in rows], dtype=np.float64)
        got = x["time_series"]
        assert got.shape == want.shape, (name, got.shape, want.shape)
        assert np.array_equal(got, want, equal_nan=True), name
        assert np.array_equal(x["time_stamps"], times), (name, np.abs(x["time_stamps"] - times).max())
        labels = x["info"]["desc"][0]["channels"][0]["channel"]
        units = {c["unit"][0] for c in labels}
        desc = x["info"]["desc"][0]["stretchcap"][0]
        assert desc["session_id"][0] == session.id
        report[name] = {"samples": len(rows), "channels": channels, "units": sorted(u for u in units if u)}
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
