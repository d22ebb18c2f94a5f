#!/usr/bin/env python3
"""The windows a long take offers the drift tracker, replayed through its rules in a script
(reconstruct/src/baseline.rs, BaselineParams' defaults): 2 s windows whose every round
predicts the markers within 3 mm of the model's prediction from its card's rest baseline,
whose cells' median spread is at most 4 %, at least 10 s apart. For each it prints the
cells' median ratio to the first such window (the reference) and to a held rest take of
the same donning. It does not apply the gains to later predictions, as the tracker does,
so it shows which windows the rules let in, not where the tracker ends.

    PYTHONPATH=python python3 scripts/drift_windows.py LONG_TAKE MODEL REST_TAKE

docs/learning.md cites it (study drift's take: out/sessions/wrist-d1-long, the model
out/sessions/wrist-d1-train/models/mlp, the rest take out/sessions/wrist-d1-rest).
"""
import json
import pathlib
import sys

import numpy as np
import stretchcap


def cells(take):
    t = take.table("cell_frames", wall_time=False, session_id=False)
    complete = np.array(t["complete"].to_pylist())
    time_s = np.array(t["host_time_ns"].to_pylist())[complete] * 1e-9
    return time_s - time_s[0], np.array(t["cells_pf"].to_pylist())[complete]


def main():
    if len(sys.argv) != 4:
        raise SystemExit(__doc__)
    long_take, model_dir, rest_take = sys.argv[1:]
    time_s, readings = cells(stretchcap.open_session(long_take))
    model = stretchcap.load_model(model_dir)
    card = json.loads((pathlib.Path(model_dir) / "model.json").read_text())
    card_rest = np.array(card["rest_cells_pf"])
    held_rest = np.median(cells(stretchcap.open_session(rest_take))[1], axis=0)
    rest_markers = model.predict(card_rest[None, :]).reshape(-1, 3)
    held_markers = model.predict(held_rest[None, :]).reshape(-1, 3)
    ratio = held_rest / card_rest
    print(
        f"held rest / card rest: median {np.median(ratio):.4f}, 10th-90th percentile "
        f"{np.percentile(ratio, 10):.3f}-{np.percentile(ratio, 90):.3f}; predictions "
        f"{np.linalg.norm(rest_markers - held_markers, axis=1).mean():.2f} mm apart"
    )
    predicted = model.predict(readings).reshape(len(readings), -1, 3)
    near = np.linalg.norm(predicted - rest_markers, axis=2).mean(axis=1)
    window, since, last, reference = [], None, None, None
    for i, t in enumerate(time_s):
        if near[i] > 3.0:
            window, since = [], None
            continue
        since = t if since is None else since
        window.append(i)
        while t - time_s[window[0]] > 2.0:
            window.pop(0)
        if t - since < 2.0 or len(window) < 8 or (last is not None and t - last < 10.0):
            continue
        w = readings[window]
        median = np.median(w, axis=0)
        lo, hi = np.percentile(w, 10, axis=0, method="lower"), np.percentile(w, 90, axis=0, method="lower")
        spread = np.median((hi - lo) / median)
        if spread > 0.04:
            continue
        kind = "reference" if reference is None else "rest"
        reference = median if reference is None else reference
        print(
            f"{kind:9} {time_s[window[0]]:7.1f}-{t:7.1f} s  spread {100 * spread:.1f} %  "
            f"reference / reading {np.median(reference / median):.4f}  held rest / reading {np.median(held_rest / median):.4f}"
        )
        last, window, since = t, [], None


if __name__ == "__main__":
    main()
