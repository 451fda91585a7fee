"""The Python reference sampler (PyTorch) timed like `npm run bench` times the app.

    python -m export.bench_ref --model public/models/h36m-web.fp16.onnx [--threads 2] [--configs 10x100,...]

Prints one JSON line per configuration (K samples x steps, one window).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from .config import get_preset
from .diffusion import Completion, TorchDCT, clip_radius, completion_inputs, cosine_alpha_bar, pad_observation, sample_ddim
from .samplers import sample_dpmpp_2m
from .onnx_export import torch_from_onnx

# the same rows as bench/common.ts: (K, steps, sampler, grid)
CONFIGS = ([(K, s, "ddim", "uniform") for K in (1, 10, 50) for s in (100, 20, 10)]
           + [(10, 50, "ddim", "uniform"), (10, 5, "ddim", "uniform")]
           + [(10, s, "dpmpp", "uniform") for s in (20, 10, 5)]
           + [(10, s, "ddim", "linear") for s in (20, 15, 12, 10, 8)] + [(10, 10, "dpmpp", "linear")]
           + [(10, s, "ddim", "signal") for s in (8, 6, 5, 4, 2, 1)])


def key(K: int, steps: int, sampler: str, grid: str = "uniform") -> str:
    return f"{K}x{steps}" + ("" if sampler == "ddim" else sampler) + ("" if grid == "uniform" else grid[:3])


def synthetic_observation(H: int, C: int) -> np.ndarray:
    f = np.arange(H)[:, None]
    c = np.arange(C)[None]
    return 0.2 * np.sin(0.7 * c + 0.1 * f) + np.where(c % 3 == 2, -0.3, 0.0)


def example_observation(man: dict, models_dir: Path, H: int) -> np.ndarray:
    """The first H frames of the app's first example clip (the first of public/examples/<id>/index.json,
    bench/common.ts DEFAULT_EXAMPLE) in model space: root-relative, root dropped [H, C] (what
    bench/common.ts exampleObservation gives)."""
    folder = models_dir.parent / "examples" / (man.get("variant_of") or man["id"])
    first = json.loads((folder / "index.json").read_text())["examples"][0]["file"]
    frames = np.asarray(json.loads((folder / first).read_text())["frames"], dtype=np.float64)[:H]    # [H, J, 3]
    return (frames[:, 1:] - frames[:, :1]).reshape(H, -1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", required=True)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--configs", default="")
    ap.add_argument("--observation", default="example", choices=["example", "synthetic"])
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    man = json.loads(Path(args.model).with_suffix(".json").read_text())
    preset = get_preset(man["training"].get("preset", f"{man['dataset']}-web"))
    net = torch_from_onnx(Path(args.model), preset)
    cfg = preset.dataset
    N, L, C, H = cfg.n_frames, cfg.n_pre, cfg.channels, cfg.t_his
    dct = TorchDCT(N, L)
    ab = cosine_alpha_bar(preset.noise_steps)
    obs = (example_observation(man, Path(args.model).parent, H) if args.observation == "example"
           else synthetic_observation(H, C))
    # the manifest's x0 clipping, as the app samples
    radius = (torch.tensor(clip_radius(man["parents"], man["bone_lengths"], man["x0_clip"]), dtype=torch.float32)
              if man.get("x0_clip") else None)
    known, mask, _ = completion_inputs(obs, N)
    only = set(args.configs.split(",")) if args.configs else None
    for K, steps, sampler, grid in CONFIGS:
        if only and key(K, steps, sampler, grid) not in only:
            continue
        fn = sample_ddim if sampler == "ddim" else sample_dpmpp_2m
        y_known = dct.forward(torch.tensor(known, dtype=torch.float32)[None].repeat(K, 1, 1))
        cond = dct.forward(torch.tensor(pad_observation(obs, N), dtype=torch.float32)[None].repeat(K, 1, 1))
        comp = Completion(y_known, torch.tensor(mask, dtype=torch.float32)[None].repeat(K, 1, 1))
        spent = {"net": 0.0}

        def timed(x, t, c, m):
            t0 = time.perf_counter()
            out = net(x, t, c, m)
            spent["net"] += time.perf_counter() - t0
            return out

        def run(s):
            g = torch.Generator().manual_seed(0)
            x_T = torch.randn((K, L, C), generator=g)
            z = torch.randn((s, K, L, C), generator=g)
            with torch.inference_mode():
                fn(timed, cond, torch.ones(K), comp, ab, s, x_T, z, dct.dct_L, dct.idct_L, grid=grid, clip_radius=radius)

        run(5)   # warm-up
        runs = []
        for _ in range(5):       # the median of 5, as bench/common.ts
            spent["net"] = 0.0
            t0 = time.perf_counter()
            run(steps)
            runs.append(((time.perf_counter() - t0) * 1000, spent["net"] * 1000))
        total, net_ms = sorted(runs)[len(runs) // 2]
        print(json.dumps({"runtime": f"python-torch-{args.threads}t", "sampler": sampler, "grid": grid, "K": K, "steps": steps,
                          "total_ms": total, "per_step_ms": total / steps, "net_ms": net_ms,
                          "outside_share": (total - net_ms) / total}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
