#!/usr/bin/env python3
"""How a rest calibration should scale the readings, judged on labeled takes of new
donnings: no scaling, each cell by its own rest ratio, or every cell by the median ratio
(the sheet's common change). Each new donning's rest take (first SECONDS) is compared with
a rest take of the training donning (its first 10 s), and the model's pooled mean marker
error is read on the donnings' labeled takes of one KIND, with the Python package.

    PYTHONPATH=python python3 scripts/rest_scalings.py WORK [KIND] [SECONDS]

WORK is study calibration's folder (out/sessions): its model wrist-d1-train/models/mlp,
the rest takes wrist-dN-rest and the labeled takes wrist-dN-KIND. KIND is cal (the
calibration takes, default: where docs/learning.md chose the common scaling) or new (the
test takes).
"""
import pathlib
import sys

import numpy as np
import stretchcap


def rest(path, seconds):
    t = stretchcap.open_session(path).table("cell_frames", wall_time=False, session_id=False)
    complete = np.array(t["complete"].to_pylist())
    time_s = np.array(t["host_time_ns"].to_pylist())[complete] * 1e-9
    cells = np.array(t["cells_pf"].to_pylist())[complete]
    return np.median(cells[time_s - time_s[0] <= seconds], axis=0)


def labeled(path):
    take = stretchcap.open_session(path)
    synced = take.table("synced_frames", wall_time=False, session_id=False).to_pylist()
    frames = {
        r["frame"]: r for r in take.table("labeled_frames", wall_time=False, session_id=False).to_pylist() if r["kept"]
    }
    rows = [(r["cells_pf"], frames[r["round_seq"]]) for r in synced if r["round_seq"] in frames]
    cells = np.array([c for c, _ in rows])
    return cells, np.array([f["local_mm"] for _, f in rows]), ~np.array([f["filled"] for _, f in rows])


def frame_errors(model, cells, truth, measured):
    error = np.linalg.norm(model.predict(cells).reshape(truth.shape) - truth, axis=2)
    return np.array([error[i][measured[i]].mean() for i in range(len(error)) if measured[i].any()])


def main():
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    work = pathlib.Path(sys.argv[1])
    kind = sys.argv[2] if len(sys.argv) > 2 else "cal"
    seconds = float(sys.argv[3]) if len(sys.argv) > 3 else 3.0
    model = stretchcap.load_model(work / "wrist-d1-train" / "models" / "mlp")
    reference = rest(work / "wrist-d1-rest", 10.0)
    pooled = {"none": [], "per cell": [], "common": []}
    for donning in sorted(int(p.name.split("-")[1][1:]) for p in work.glob(f"wrist-d*-{kind}")):
        ratio = reference / rest(work / f"wrist-d{donning}-rest", seconds)
        common = np.median(ratio)
        lo, hi = np.percentile(ratio / common, [10, 90])
        print(f"donning {donning}: common ratio {common:.3f}, each cell's around it {lo:.3f}-{hi:.3f} (10th-90th)")
        cells, truth, measured = labeled(work / f"wrist-d{donning}-{kind}")
        for name, gain in [("none", 1.0), ("per cell", ratio), ("common", common)]:
            pooled[name].append(frame_errors(model, cells * gain, truth, measured))
    for name, errors in pooled.items():
        print(f"{kind} takes, {name:8}: pooled mean {np.concatenate(errors).mean():.2f} mm")


if __name__ == "__main__":
    main()
