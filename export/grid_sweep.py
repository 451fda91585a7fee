"""Sweep DDIM time grids of the family t_k = top * (k/S)^p on a window subset: the experiment
behind the signal grid (README, "Accuracy vs cost"). Not used by the app.

    python -m export.grid_sweep --model public/models/h36m-web.fp16.onnx --dataset h36m --steps 8 \\
        --p 1.5,1.25,1,0.8,0.7,0.6,0.5 [--top 991] [--every 100] [--x0-clip 0]

p = 1 is the linear grid, p = 2 the quadratic one; p < 1 puts more steps at high noise. Prints one
JSON line per p, as export.evaluate does (its metrics, on the same windows and seed).
"""
from __future__ import annotations

import argparse
import json
import sys
import types

import numpy as np

from . import diffusion, evaluate, samplers


def power_grid(steps: int, p: float, top: int = 991) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps, previous timesteps) of t_k = top (k/S)^p, rounded and made strictly increasing."""
    k = np.arange(steps + 1) / steps
    pts = np.round(k ** p * top).astype(np.int64)
    pts[0], pts[-1] = 0, top
    for i in range(1, len(pts) - 1):
        pts[i] = max(pts[i], pts[i - 1] + 1)
    for i in range(len(pts) - 2, 0, -1):
        pts[i] = min(pts[i], pts[i + 1] - 1)
    return pts[1:].copy(), pts[:-1].copy()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--p", default="1.5,1.25,1,0.8,0.7,0.6,0.5", help="comma-separated exponents")
    ap.add_argument("--top", type=int, default=991)
    ap.add_argument("--every", type=int, default=100)
    ap.add_argument("--samples", type=int, default=50)
    ap.add_argument("--x0-clip", type=float, default=0.0, help="0 = off (default here)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    original = diffusion.time_grid
    for p in (float(v) for v in args.p.split(",")):
        grid = lambda s, T=1000, kind="uniform", alpha_bar=None, p=p: power_grid(s, p, args.top)  # noqa: E731
        diffusion.time_grid = samplers.time_grid = evaluate.time_grid = grid
        try:
            a = types.SimpleNamespace(model=args.model, dataset=args.dataset, samples=args.samples, steps=args.steps,
                                      sampler="ddim", grid="linear", every=args.every, baseline=None, seed=0,
                                      threads=args.threads, batch_windows=64, data=None, x0_clip=args.x0_clip)
            row = evaluate.evaluate(a)
        finally:
            diffusion.time_grid = samplers.time_grid = evaluate.time_grid = original
        row.update(grid=f"power p={p} top={args.top}", timesteps=power_grid(args.steps, p, args.top)[0].tolist())
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
