"""A trained stretchcap regressor in Python: ``model.json`` (the card) and
``weights.safetensors`` of a model directory.

``Model.predict(cells_pf)`` maps an N x cells array of capacitances (pF) to N x markers x 3
marker positions (mm, the sensor's local frame) as the Rust model does: inputs
standardized in float32 with the card's means and scales, the network evaluated, targets
scaled back. ``Model.module`` is the network as a ``torch.nn.Module`` on standardized inputs
(PyTorch needed only for it): Linear -> ReLU -> BatchNorm1d per hidden layer, then Linear,
in evaluation mode, for fine-tuning or export.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
from safetensors.numpy import load_file


class ModelError(Exception):
    """A model directory that cannot be read, named with what is wrong."""


class Model:
    """A regressor read from a model directory (or its ``model.json``)."""

    def __init__(self, path):
        path = pathlib.Path(path)
        self.dir = path.parent if path.name == "model.json" else path
        card_path = self.dir / "model.json"
        try:
            self.card = json.loads(card_path.read_text())
        except FileNotFoundError:
            raise ModelError(f"{self.dir}: not a model directory (no model.json)") from None
        meta = self.card["regressor"]
        self.kind: str = meta["kind"]
        self.n_inputs: int = meta["n_inputs"]
        self.n_outputs: int = meta["n_outputs"]
        self.markers: int = self.n_outputs // 3
        self._in_mean = np.asarray(meta["inputs"]["mean"], np.float32)
        self._in_scale = np.asarray(meta["inputs"]["scale"], np.float32)
        self._out_mean = np.asarray(meta["targets"]["mean"], np.float32)
        self._out_scale = np.asarray(meta["targets"]["scale"], np.float32)
        self._meta = meta
        self.weights = load_file(str(self.dir / "weights.safetensors"))
        if self.kind not in ("mlp", "linear", "svr"):
            raise ModelError(f"{card_path}: unknown model kind {self.kind!r}")

    def __repr__(self) -> str:
        hidden = self._meta.get("mlp", {}) or {}
        return f"Model({self.kind}, {self.n_inputs} cells -> {self.markers} markers, hidden={hidden.get('hidden')})"

    def standardize(self, cells_pf) -> np.ndarray:
        """The network's inputs for raw cells (pF): ``(x - mean) / scale`` in float32."""
        x = np.asarray(cells_pf, np.float32)
        if x.ndim != 2 or x.shape[1] != self.n_inputs:
            raise ModelError(f"cells_pf has shape {x.shape}; the model reads N x {self.n_inputs}")
        return (x - self._in_mean) / self._in_scale

    def unstandardize(self, z) -> np.ndarray:
        """Marker positions (N x markers x 3, mm) from the network's standardized outputs."""
        y = np.asarray(z, np.float32) * self._out_scale + self._out_mean
        return y.reshape(len(y), self.markers, 3)

    def predict(self, cells_pf) -> np.ndarray:
        """Marker positions (N x markers x 3, mm) for an N x cells array of pF."""
        z = self.standardize(cells_pf).astype(np.float64)
        w = self.weights
        if self.kind == "mlp":
            eps = float(self._meta["mlp"]["batch_norm_eps"])
            h = z
            for i in range(len(self._meta["mlp"]["hidden"])):
                h = np.maximum(h @ w[f"hidden.{i}.weight"].T.astype(np.float64) + w[f"hidden.{i}.bias"], 0.0)
                mean, var = w[f"norm.{i}.running_mean"], w[f"norm.{i}.running_var"]
                h = (h - mean) / np.sqrt(var.astype(np.float64) + eps) * w[f"norm.{i}.weight"] + w[f"norm.{i}.bias"]
            out = h @ w["out.weight"].T.astype(np.float64) + w["out.bias"]
            return self.unstandardize(out)
        if self.kind == "linear":
            y = z @ w["linear.weights"] + w["linear.intercept"].reshape(-1)
            return y.astype(np.float32).reshape(len(y), self.markers, 3)
        support, coef, rho = w["svr.support"].astype(np.float64), w["svr.coef"], w["svr.rho"].reshape(-1)
        gamma = float(self._meta["svr"]["gamma"])
        # Squared distances from differences (not |a|^2 + |b|^2 - 2ab, which cancels), a
        # block of rows at a time to bound memory.
        out = np.empty((len(z), coef.shape[1]))
        step = max(1, 2_000_000 // max(1, support.size))
        for i in range(0, len(z), step):
            d2 = ((z[i : i + step, None, :] - support[None, :, :]) ** 2).sum(-1)
            out[i : i + step] = np.exp(-gamma * d2) @ coef - rho
        return self.unstandardize(out)

    @property
    def module(self):
        """The MLP (or the linear map) as a ``torch.nn.Module`` on standardized inputs,
        in evaluation mode; its outputs are standardized targets (see ``unstandardize``)."""
        import torch
        from torch import nn

        w = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in self.weights.items()}
        if self.kind == "linear":
            m = nn.Linear(self.n_inputs, self.n_outputs, dtype=torch.float64)
            with torch.no_grad():
                m.weight.copy_(w["linear.weights"].T)
                m.bias.copy_(w["linear.intercept"].reshape(-1))
            return m.eval()
        if self.kind != "mlp":
            raise ModelError(f"{self.dir}: a {self.kind} model has no torch module (use predict)")
        cfg = self._meta["mlp"]
        layers, prev = [], self.n_inputs
        for i, h in enumerate(cfg["hidden"]):
            linear, norm = nn.Linear(prev, h), nn.BatchNorm1d(h, eps=float(cfg["batch_norm_eps"]))
            with torch.no_grad():
                linear.weight.copy_(w[f"hidden.{i}.weight"])
                linear.bias.copy_(w[f"hidden.{i}.bias"])
                norm.weight.copy_(w[f"norm.{i}.weight"])
                norm.bias.copy_(w[f"norm.{i}.bias"])
                norm.running_mean.copy_(w[f"norm.{i}.running_mean"])
                norm.running_var.copy_(w[f"norm.{i}.running_var"])
            layers += [linear, nn.ReLU(), norm]
            prev = h
        out = nn.Linear(prev, self.n_outputs)
        with torch.no_grad():
            out.weight.copy_(w["out.weight"])
            out.bias.copy_(w["out.bias"])
        return nn.Sequential(*layers, out).eval()


def load_model(path) -> Model:
    """Reads the model directory ``path`` (or its ``model.json``)."""
    return Model(path)
