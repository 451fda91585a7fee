"""Conditioned and free samples apart, under cond_per "sample" (docs/sampling.md):

    python -m export.cond_split --model public/models/humaneva-web.fp16.onnx --dataset humaneva [--every 1] [--mod-test 0.5] [--steps N]

Samples every test window (or every Nth) at the model's defaults with round(mod_test K) of the K
samples conditioned, and prints one JSON line: per half, the best-of ADE, the APD within the half,
and the jump at the junction (the acceleration across the last two observed and the first predicted
frame, L2 over the pose vector; mean and 95th percentile), with the ground truth's jump beside it.
Not rigid-projected (the projection keeps the junction)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from .config import DATASETS, get_preset
from .data import load_protocol
from .diffusion import clip_radius
from .metrics import apd
from .ort_net import OrtNet
from .predict import cond_samples, iter_predict_windows


def jump(x: np.ndarray, H: int) -> np.ndarray:
    """[..., N, C] -> [...]: |x_H - 2 x_{H-1} + x_{H-2}|."""
    return np.linalg.norm(x[..., H, :] - 2 * x[..., H - 1, :] + x[..., H - 2, :], axis=-1)


def split(model: Path, dataset: str, every: int = 1, mod_test: float = 0.5, steps: int = 0, K: int = 50,
          threads: int = 2, data=None) -> dict:
    man = json.loads(model.with_suffix(".json").read_text())
    preset = get_preset(man["training"]["preset"])
    steps = steps or man["default_steps"]
    cfg = DATASETS[dataset]
    H = cfg.t_his
    _, proto = load_protocol(cfg, data)
    if every > 1:
        proto = proto.subset(every, 0)
    radius = clip_radius(man["parents"], man["bone_lengths"], man["x0_clip"]) if man.get("x0_clip") else None
    on = cond_samples(K, mod_test).astype(bool)
    acc = {k: [] for k in ("cond", "free", "gt", "ade_cond", "ade_free", "apd_cond", "apd_free")}
    for s, b in iter_predict_windows(OrtNet(model, threads), preset, proto.windows[:, :H], K, steps, seed=0,
                                     grid=man.get("default_grid", "uniform"), clip_radius=radius,
                                     mod_test=mod_test, cond_per="sample"):
        gt = proto.windows[s:s + len(b)]
        acc["gt"] += list(jump(gt, H))
        j = jump(b, H)                                                         # [W, K]
        acc["cond"] += list(j[:, on].ravel())
        acc["free"] += list(j[:, ~on].ravel())
        err = np.linalg.norm(b[:, :, H:] - gt[:, None, H:], axis=-1).mean(-1)  # [W, K]
        for half, m in (("cond", on), ("free", ~on)):
            if m.any():
                acc[f"ade_{half}"] += list(err[:, m].min(1))
            if m.sum() > 1:
                acc[f"apd_{half}"] += [apd(b[w, m, H:]) for w in range(len(b))]
    out = {"model": man["id"], "dataset": dataset, "windows": len(proto.windows), "samples": K, "steps": steps,
           "mod_test": mod_test, "conditioned": int(on.sum())}
    for k, v in acc.items():
        out[k if k.startswith(("ade", "apd")) else f"jump_{k}"] = round(float(np.mean(v)), 4) if v else None
    for k in ("cond", "free", "gt"):
        out[f"jump_{k}_p95"] = round(float(np.percentile(acc[k], 95)), 4) if acc[k] else None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--dataset", required=True, choices=sorted(DATASETS))
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--mod-test", type=float, default=0.5)
    ap.add_argument("--steps", type=int, default=0, help="default: the manifest's")
    ap.add_argument("--samples", type=int, default=50)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--data", help="data folder (else $HUMANMAC_DATA or ../shared/data)")
    a = ap.parse_args(argv)
    print(json.dumps(split(Path(a.model), a.dataset, a.every, a.mod_test, a.steps, a.samples, a.threads, a.data)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
