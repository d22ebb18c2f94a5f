#!/usr/bin/env python3
"""Time PyTorch on the paper's MLP beside `stretchcap bench train`, in one run (issue 22).

The same network as the regressor (92 cells -> Linear -> ReLU -> BatchNorm for widths
2048, 2048, 2048, 1024 -> Linear to 63 outputs), the same batch (256), optimizer (Adam,
lr 1e-4, L2 1e-5 added to the gradient, which is what torch.optim.Adam's weight_decay
does), the same synthetic set size (8,800 rows, the last 15 % for validation) and the same
thread count. Measured as `bench train` measures: a training step is forward + backward +
optimizer (median of 10 after one warm-up), an epoch is one shuffled pass over the
training rows plus an evaluation-mode pass over the validation rows, inference is one row
in evaluation mode (median of 300 after 10 warm-ups).

It runs `stretchcap bench train --json` first, then PyTorch, and prints both with the
ratios (candle over PyTorch: below 1 means candle is faster). Optional: needs PyTorch from
PyPI (`pip install torch`); not part of CI.

    python3 scripts/torch_compare.py [--bin target/release/stretchcap] [--threads 2] [--json]
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time


def torch_figures(threads, cells=92, markers=21, hidden=(2048, 2048, 2048, 1024), rows=8800, batch=256):
    import torch
    from torch import nn

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    layers, prev = [], cells
    for h in hidden:
        layers += [nn.Linear(prev, h), nn.ReLU(), nn.BatchNorm1d(h)]
        prev = h
    layers.append(nn.Linear(prev, 3 * markers))
    net = nn.Sequential(*layers)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4, weight_decay=1e-5)
    params = sum(p.numel() for p in net.parameters())

    x = torch.rand(batch, cells) * 2 - 1
    y = torch.rand(batch, 3 * markers) * 2 - 1
    fb, step_opt = [], []
    net.train()
    for i in range(11):
        t = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        loss = ((net(x) - y) ** 2).mean()
        loss.backward()
        t_fb = time.perf_counter() - t
        t = time.perf_counter()
        opt.step()
        t_opt = time.perf_counter() - t
        if i > 0:
            fb.append(t_fb * 1e3)
            step_opt.append(t_opt * 1e3)
    steps = [a + b for a, b in zip(fb, step_opt)]

    data_x = torch.rand(rows, cells) * 20 + 20
    data_y = torch.rand(rows, 3 * markers) * 40
    n_train = rows - round(rows * 0.15)
    tx, ty, vx, vy = data_x[:n_train], data_y[:n_train], data_x[n_train:], data_y[n_train:]
    t = time.perf_counter()
    net.train()
    order = torch.randperm(n_train)
    for s in range(0, n_train, batch):
        idx = order[s : s + batch]
        opt.zero_grad(set_to_none=True)
        loss = ((net(tx[idx]) - ty[idx]) ** 2).mean()
        loss.backward()
        opt.step()
    net.eval()
    with torch.inference_mode():
        err = (net(vx) - vy).reshape(len(vx), markers, 3).norm(dim=2).mean().item()
    epoch_s = time.perf_counter() - t

    row = data_x[:1]
    lat = []
    with torch.inference_mode():
        for i in range(310):
            t = time.perf_counter()
            net(row)
            d = (time.perf_counter() - t) * 1e3
            if i >= 10:
                lat.append(d)
    lat.sort()
    return {
        "torch_version": torch.__version__,
        "threads": threads,
        "parameters": params,
        "forward_backward_ms": statistics.median(fb),
        "adam_ms": statistics.median(step_opt),
        "step_ms": statistics.median(steps),
        "epoch_s": epoch_s,
        "epoch_validation_error": err,
        "infer_ms_median": statistics.median(lat),
        "infer_ms_p95": lat[int(0.95 * (len(lat) - 1))],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default="target/release/stretchcap")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    a = ap.parse_args()

    env = dict(os.environ, RAYON_NUM_THREADS=str(a.threads))
    out = subprocess.run([a.bin, "bench", "train", "--json"], env=env, check=True, capture_output=True, text=True)
    candle = json.loads(out.stdout)
    torch = torch_figures(a.threads)
    keys = ["step_ms", "epoch_s", "infer_ms_median"]
    ratios = {k: candle[k] / torch[k] for k in keys}
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {platform.system()}"
    doc = {"machine": machine, "threads": a.threads, "candle": candle, "pytorch": torch, "candle_over_pytorch": ratios}
    if a.json:
        print(json.dumps(doc, indent=2))
        return
    print(f"paper-size MLP ({torch['parameters']:,} parameters), batch 256, {a.threads} threads; {machine}")
    print(f"PyTorch {torch['torch_version']}")
    print("| measure | candle (stretchcap) | PyTorch | candle / PyTorch |")
    print("|---|---:|---:|---:|")
    print(f"| forward + backward (ms) | {candle['forward_backward_ms']:.1f} | {torch['forward_backward_ms']:.1f} | {candle['forward_backward_ms'] / torch['forward_backward_ms']:.2f} |")
    print(f"| optimizer (ms) | {candle['fused_adam_ms']:.1f} | {torch['adam_ms']:.1f} | {candle['fused_adam_ms'] / torch['adam_ms']:.2f} |")
    print(f"| training step (ms) | {candle['step_ms']:.1f} | {torch['step_ms']:.1f} | {ratios['step_ms']:.2f} |")
    print(f"| epoch (s) | {candle['epoch_s']:.2f} | {torch['epoch_s']:.2f} | {ratios['epoch_s']:.2f} |")
    print(f"| batch-1 inference, median (ms) | {candle['infer_ms_median']:.2f} | {torch['infer_ms_median']:.2f} | {ratios['infer_ms_median']:.2f} |")


if __name__ == "__main__":
    sys.exit(main())
