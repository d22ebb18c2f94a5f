"""A trained model read in Python reproduces the Rust model's predictions: for each
(MODEL_DIR, SESSION_DIR) pair, the session's model_predictions against load_model's predict
on the same rounds' cells (cell_frames, matched by board epoch and round), and, where
PyTorch is installed, against its torch module (MLP and linear; an SVR has none). Prints one JSON object with the largest
differences in mm.

Usage: python3 load_model.py MODEL_DIR SESSION_DIR [MODEL_DIR SESSION_DIR ...]
"""

import json
import sys

import numpy as np

import stretchcap


def main() -> int:
    out = {}
    try:
        import torch
    except ImportError:
        torch = None
    args = sys.argv[1:]
    for model_dir, session_dir in zip(args[::2], args[1::2]):
        model = stretchcap.load_model(model_dir)
        s = stretchcap.open_session(session_dir)
        cells = {r["round_seq"]: r["cells_pf"] for r in s.table("cell_frames").select(["round_seq", "cells_pf"]).to_pylist()}
        preds = s.table("model_predictions").select(["round_seq", "markers_mm"]).to_pylist()
        x = np.array([cells[p["round_seq"]] for p in preds])
        rust = np.array([p["markers_mm"] for p in preds], np.float64)
        ours = model.predict(x)
        row = {"kind": model.kind, "rounds": len(preds), "numpy_max_diff_mm": float(np.abs(ours - rust).max())}
        if torch is not None and model.kind in ("mlp", "linear"):
            with torch.no_grad():
                z = torch.from_numpy(model.standardize(x))
                module = model.module
                z = z.to(next(module.parameters()).dtype)
                y = model.unstandardize(module(z).numpy())
            row["torch_max_diff_mm"] = float(np.abs(y - rust).max())
        out[model_dir] = row
    print(json.dumps({"torch": None if torch is None else torch.__version__, "models": out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
