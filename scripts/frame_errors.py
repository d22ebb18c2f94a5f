#!/usr/bin/env python3
"""Each test frame's mean marker error for one or more models on a labeled take, read with
the Python package (python/) as a lab script would: the mean, the median, how many frames
are over a threshold (20 mm: a body-contact spike round) and what they add to the mean.

    PYTHONPATH=python python3 scripts/frame_errors.py TAKE MODEL [MODEL...] [--over MM]

docs/learning.md cites it for the spike rounds of the calibration study's test takes.
"""
import argparse

import numpy as np
import stretchcap


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("take")
    p.add_argument("models", nargs="+")
    p.add_argument("--over", type=float, default=20.0, help="a frame over this mean error, mm, is counted apart")
    a = p.parse_args()
    take = stretchcap.open_session(a.take)
    synced = take.table("synced_frames", wall_time=False, session_id=False).to_pylist()
    labeled = {
        r["frame"]: r for r in take.table("labeled_frames", wall_time=False, session_id=False).to_pylist() if r["kept"]
    }
    rows = [(r["cells_pf"], labeled[r["round_seq"]]) for r in synced if r["round_seq"] in labeled]
    if not rows:
        raise SystemExit(f"frame_errors: {a.take} has no labeled round")
    cells = np.array([c for c, _ in rows])
    truth = np.array([l["local_mm"] for _, l in rows])
    measured = ~np.array([l["filled"] for _, l in rows])
    for path in a.models:
        predicted = stretchcap.load_model(path).predict(cells).reshape(truth.shape)
        error = np.linalg.norm(predicted - truth, axis=2)
        per_frame = np.array([error[i][measured[i]].mean() for i in range(len(error)) if measured[i].any()])
        big = per_frame > a.over
        print(
            f"{path}: {len(per_frame)} frames, mean {per_frame.mean():.2f} mm, median {np.median(per_frame):.2f} mm; "
            f"{big.sum()} over {a.over:g} mm add {per_frame[big].sum() / len(per_frame):.2f} mm to the mean "
            f"(the others: {per_frame[~big].mean():.2f} mm)"
        )


if __name__ == "__main__":
    main()
