#!/usr/bin/env python3
"""Which test rounds a model extrapolates from: the rounds whose cells lie far outside the
training inputs' spread (|z| above a limit in some cell), and what they cost.

For each labeled session given, it prints the worst marker error and that round's largest
|z|, how many kept rounds exceed the limit, their worst marker errors, and the mean marker
error with and without them. It reads the sessions and the model with the repository's
Python package (`python/`), so the predictions are the model's own (f32).

    python3 scripts/spike_rounds.py MODEL SESSION... [--limit 8]

`docs/learning.md` (Results, in- against out-of-session) cites it for the new donnings'
222-261 mm worst markers, run as
`python3 scripts/spike_rounds.py out/sessions/wrist-d1-train/models/mlp out/sessions/wrist-d1-test out/sessions/wrist-d2-new out/sessions/wrist-d3-new out/sessions/wrist-d4-new`.
"""

import argparse
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "python"))
import stretchcap  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model")
    p.add_argument("sessions", nargs="+")
    p.add_argument("--limit", type=float, default=8.0, help="|z| beyond which a round counts as outside (default 8)")
    a = p.parse_args()
    model = stretchcap.load_model(a.model)
    for path in a.sessions:
        s = stretchcap.open_session(path)
        synced = s.table("synced_frames", wall_time=False, session_id=False)
        labeled = s.table("labeled_frames", wall_time=False, session_id=False)
        by_round = {r: i for i, r in enumerate(synced["round_seq"].to_pylist())}
        rows = [(by_round[f], i) for i, (f, k) in enumerate(zip(labeled["frame"].to_pylist(), labeled["kept"].to_pylist())) if k and f in by_round]
        if not rows:
            print(f"{path}: no kept round")
            continue
        cells = np.array([synced["cells_pf"][i].as_py() for i, _ in rows])
        truth = np.array([labeled["local_mm"][j].as_py() for _, j in rows])
        predicted = model.predict(cells).reshape(truth.shape)
        err = np.linalg.norm(predicted - truth, axis=2)
        z = np.abs(model.standardize(cells)).max(axis=1)
        outside = z > a.limit
        worst = int(np.argmax(err.max(axis=1)))
        kept_mean = err[~outside].mean() if (~outside).any() else float("nan")
        print(
            f"{pathlib.Path(path).name}: worst marker {err.max():.1f} mm (round {rows[worst][0]}, max |z| {z[worst]:.1f}); "
            f"{int(outside.sum())} of {len(rows)} rounds beyond |z| {a.limit:g}, their worst markers "
            f"{[round(float(v), 1) for v in err.max(axis=1)[outside]]}; mean {err.mean():.3f} mm, "
            f"{kept_mean:.3f} mm without them"
        )


if __name__ == "__main__":
    main()
