"""The efficiency table: short training runs compared at equal CPU time (docs/training.md).

    python -m export.efficiency runs/h36m-eff-base runs/h36m-eff-minsnr ... [--every 20 --samples 10]

For each run folder (`export.train --ckpt-dir`): its preset, iterations, wall time and throughput
(from its log), the mean training loss over the last 500 iterations (not comparable across loss
weightings), its learning curve, and its EMA scored on every Nth test window at the preset's own
sampling defaults (steps, grid, x0 clip, rigid), all runs with the same seed and the same windows.
Prints a markdown table, then one JSON line per run.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from .config import get_preset
from .data import BONE_LENGTHS, SKELETONS, load_protocol
from .diffusion import clip_radius
from .metrics import NAMES, summarize, window_metrics
from .predict import predict_windows
from .record import load as load_run
from .train import build


def read_run(ck: Path) -> dict:
    """What a run folder says of itself: preset, iteration, hours, it/s, late loss, curve."""
    cfg, loss, curve = load_run(ck)           # a resumed run's re-logged iterations counted once
    if not loss:
        raise ValueError(f"{ck}/log.jsonl has no loss rows")
    last_it = loss[-1]["it"]
    late = [r["loss"] for r in loss if r["it"] > last_it - 500]
    rates = [r["it_s"] for r in loss if "it_s" in r]
    return {"run": ck.name, "preset": cfg["preset"]["name"], "it": last_it, "wall_h": loss[-1]["wall_h"],
            "it_s": rates[-1] if rates else None, "late_loss": float(np.mean(late)),
            "curve": [(r["it"], r["ADE"], r["FDE"]) for r in curve]}


def score_ema(ck: Path, preset, proto, every: int, K: int, seed: int = 1) -> dict:
    """The run's EMA net on every `every`th test window at the preset's sampling defaults."""
    st = torch.load(ck / "last.pt", weights_only=False, map_location="cpu")   # a GPU run scores here too
    net = build(preset)
    net.load_state_dict(st["ema"])
    net.eval()
    cfg = preset.dataset
    _, parents = SKELETONS[cfg.name]
    radius = None if preset.x0_clip is None else clip_radius(parents, BONE_LENGTHS[cfg.name], preset.x0_clip)
    sub = proto.subset(every)
    H = cfg.t_his
    out = predict_windows(net, preset, sub.windows[:, :H], K, preset.default_steps, seed=seed,
                          grid=preset.default_grid, clip_radius=radius, rigid=preset.rigid, parents=parents,
                          mod_test=preset.mod_test, cond_per=preset.cond_per)
    row = summarize([window_metrics(out[w, :, H:], sub.windows[w, H:], sub.mm_gt[w]) for w in range(len(out))])
    return {**row, "windows": len(sub.windows), "K": K, "steps": preset.default_steps, "grid": preset.default_grid,
            "it": st["it"]}


def table(results: list[dict]) -> str:
    its = sorted({it for r in results for it, _, _ in r["curve"]})
    head = (["run", "iterations", "wall h", "it/s", "late loss"] + [f"curve ADE {it // 1000}k" if it % 1000 == 0
                                                                     else f"curve ADE {it}" for it in its]
            + list(NAMES))
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        c = {it: a for it, a, _ in r["curve"]}
        cells = [r["run"], str(r["it"]), f"{r['wall_h']:.3f}", "" if r["it_s"] is None else f"{r['it_s']:.2f}",
                 f"{r['late_loss']:.4f}"] + [f"{c[it]:.4f}" if it in c else "" for it in its]
        cells += [f"{r['score'][k]:.4f}" for k in NAMES]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run folders (export.train --ckpt-dir)")
    ap.add_argument("--every", type=int, default=20, help="every Nth test window (default 20)")
    ap.add_argument("--samples", type=int, default=10, help="samples per window (default 10)")
    ap.add_argument("--data", default=None, help="folder with the data files (else $HUMANMAC_DATA)")
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    results, protos = [], {}
    for f in args.runs:
        ck = Path(f)
        try:
            r = read_run(ck)
            preset = get_preset(r["preset"])
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
            print(f"error: {ck}: not a finished training run ({e})", file=sys.stderr)
            return 2
        name = preset.dataset.name
        if name not in protos:
            protos[name] = load_protocol(preset.dataset, args.data)[1]
        r["score"] = score_ema(ck, preset, protos[name], args.every, args.samples)
        results.append(r)
        print(f"{ck}: {json.dumps(r['score'])}", file=sys.stderr, flush=True)
    print(table(results))
    for r in results:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
