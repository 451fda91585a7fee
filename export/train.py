"""Train TransLinear with HumanMAC's only loss (Algorithm 1), resumably.

    python -m export.train --preset h36m-web --ckpt-dir runs/h36m-web [--minutes 120]

Kill it and start it again with the same arguments: it continues from the last
checkpoint. Writes `<ckpt-dir>/log.jsonl` (loss, lr, it/s; ADE/FDE on a fixed
subset of test windows every `eval_every` iterations: the learning curve).
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import os
import platform
import signal
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from .config import Preset, get_preset, preset_names, to_dict
from .data import Protocol, TrainSampler, load_protocol
from .diffusion import TorchDCT, cosine_alpha_bar, pad_observation, q_sample
from .metrics import NAMES
from .model import TransLinear, count_parameters


def lr_at(it: int, preset: Preset) -> float:
    tc = preset.train
    it = it - tc.restart
    lr = tc.lr * (tc.gamma ** sum(it >= m * tc.iters_per_epoch for m in tc.milestones))
    if tc.warmup and 0 <= it < tc.warmup:
        lr *= (it + 1) / tc.warmup
    return lr


def ema_update(ema: torch.nn.Module, model: torch.nn.Module, it: int, preset: Preset) -> None:
    tc = preset.train
    with torch.no_grad():
        if it < tc.ema_start:
            for pe, p in zip(ema.parameters(), model.parameters()):
                pe.copy_(p)
        else:
            for pe, p in zip(ema.parameters(), model.parameters()):
                pe.mul_(tc.ema_beta).add_(p, alpha=1 - tc.ema_beta)


def curve_point(ema: torch.nn.Module, preset: Preset, proto: Protocol) -> dict:
    from .predict import predict_windows
    tc, cfg = preset.train, preset.dataset
    sub = proto.subset(tc.eval_windows_every)
    ema.eval()
    samples = predict_windows(ema, preset, sub.windows[:, :cfg.t_his], tc.eval_samples, tc.eval_steps, seed=1)
    fut = samples[:, :, cfg.t_his:]
    dist = np.linalg.norm(fut - sub.windows[:, None, cfg.t_his:], axis=3)     # [W, K, F]
    return {"ADE": float(dist.mean(2).min(1).mean()), "FDE": float(dist[:, :, -1].min(1).mean()),
            "windows": len(sub.windows), "K": tc.eval_samples, "steps": tc.eval_steps}


def write_run_config(ck: Path, preset: Preset, params: int, **extra) -> None:
    """`ck/config.json`: the preset at the run's first start, the net's size and the host."""
    (ck / "config.json").write_text(json.dumps({"preset": to_dict(preset), "params": params,
                                                "host": platform.processor() or platform.machine(),
                                                "threads": torch.get_num_threads(), **extra}, indent=1))


def init_continued(ck: Path, parent: Path, preset: Preset, params: int) -> None:
    """Start a continued run (train.init_from) in `ck` from the parent run's folder: its
    checkpoint (weights, EMA, Adam state, iteration, wall clock) becomes this run's
    last.pt, its log up to that iteration becomes this run's log (so the record has the
    whole learning curve), and config.json notes the parent. Only for a fresh `ck`
    (the caller checks that `ck/last.pt` does not exist yet)."""
    tc = preset.train
    for f in ("last.pt", "log.jsonl"):
        if not (parent / f).is_file():
            raise ValueError(f"--init-from {parent}: no {f} there (it must be a finished {tc.init_from} run's folder)")
    st = torch.load(parent / "last.pt", weights_only=False)
    if st.get("preset") != tc.init_from or st["it"] != tc.restart:
        raise ValueError(f"{parent / 'last.pt'} is {st.get('preset')} at iteration {st['it']}; "
                         f"{preset.name} needs {tc.init_from} at iteration {tc.restart}")
    ck.mkdir(parents=True, exist_ok=True)
    rows = [l for l in (parent / "log.jsonl").read_text().splitlines()
            if l.strip() and json.loads(l)["it"] <= tc.restart]
    (ck / "log.jsonl").write_text("".join(r + "\n" for r in rows))
    write_run_config(ck, preset, params, init_from={"dir": str(parent), "preset": tc.init_from, "it": st["it"],
                                                     "wall_h": round(st["wall"] / 3600, 4)})
    st["preset"] = preset.name
    tmp = ck / "last.pt.tmp"
    torch.save(st, tmp)
    os.replace(tmp, ck / "last.pt")          # last: a kill before this leaves the folder fresh
    print(f"continuing {tc.init_from} from {parent / 'last.pt'} at iteration {st['it']}", flush=True)


def build(preset: Preset) -> TransLinear:
    return TransLinear(preset.model, preset.dataset.n_pre, preset.dataset.channels)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", required=True, help=f"one of: {', '.join(preset_names())}")
    ap.add_argument("--ckpt-dir", required=True)
    ap.add_argument("--data", default=None, help="folder with the data files (else $HUMANMAC_DATA)")
    ap.add_argument("--minutes", type=float, default=0, help="stop after this many minutes (0 = no limit)")
    ap.add_argument("--iterations", type=int, default=0, help="override the preset's iterations")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--bf16", choices=["on", "off", "preset"], default="preset")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--compile", action="store_true",
                    help="torch.compile the training forward (measured +10-14%% it/s here, about 40 s to compile)")
    ap.add_argument("--init-from", default=None,
                    help="a continued preset (train.init_from): the parent run's checkpoint folder")
    args = ap.parse_args(argv)

    try:
        overrides = {}
        if args.iterations:
            overrides["iterations"] = args.iterations
        if args.bf16 != "preset":
            overrides["bf16"] = args.bf16 == "on"
        preset = get_preset(args.preset, **overrides)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.threads:
        torch.set_num_threads(args.threads)
    tc, cfg = preset.train, preset.dataset
    ck = Path(args.ckpt_dir)
    if tc.init_from and not (ck / "last.pt").exists() and not args.init_from:
        print(f"error: {preset.name} continues {tc.init_from}: give its checkpoint folder with --init-from",
              file=sys.stderr)
        return 2
    if args.init_from and not tc.init_from:
        print(f"error: --init-from is for continued presets; {preset.name} starts from scratch", file=sys.stderr)
        return 2
    ck.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(args.seed)

    train, proto = load_protocol(cfg, args.data)
    sampler = TrainSampler(train, cfg.n_frames, seed=args.seed)
    model = build(preset)
    ema = copy.deepcopy(model).requires_grad_(False)
    opt = torch.optim.Adam(model.parameters(), lr=tc.lr)
    it, wall = 0, 0.0
    state_path = ck / "last.pt"
    if tc.init_from and not state_path.exists():
        try:
            init_continued(ck, Path(args.init_from), preset, count_parameters(model))
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    if state_path.exists():
        st = torch.load(state_path, weights_only=False)
        model.load_state_dict(st["model"]); ema.load_state_dict(st["ema"]); opt.load_state_dict(st["opt"])
        it, wall = st["it"], st["wall"]
        sampler.rng.bit_generator.state = st["np_rng"]
        torch.set_rng_state(st["torch_rng"])
        print(f"resumed from {state_path} at iteration {it} ({wall / 3600:.2f} h so far)", flush=True)
    else:
        write_run_config(ck, preset, count_parameters(model))
    dct = TorchDCT(cfg.n_frames, cfg.n_pre)
    ab = torch.tensor(cosine_alpha_bar(preset.noise_steps), dtype=torch.float32)
    log = open(ck / "log.jsonl", "a")

    def save():
        tmp = ck / "last.pt.tmp"
        torch.save({"model": model.state_dict(), "ema": ema.state_dict(), "opt": opt.state_dict(), "it": it,
                    "wall": wall, "np_rng": sampler.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                    "preset": preset.name}, tmp)
        os.replace(tmp, state_path)

    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    t_start = time.time()
    t_last, it_last, losses = time.time(), it, []
    model.train()
    fwd = torch.compile(model) if args.compile else model
    while it < tc.iterations and not stop["now"]:
        if args.minutes and time.time() - t_start > args.minutes * 60:
            break
        for g in opt.param_groups:
            g["lr"] = lr_at(it, preset)
        x = torch.from_numpy(sampler.batch(tc.batch))                        # [B, N, C]
        y0 = dct.forward(x)                                                  # [B, L, C]
        cond = dct.forward(torch.from_numpy(pad_observation(x[:, :cfg.t_his].numpy(), cfg.n_frames)))
        cond_mask = torch.full((tc.batch,), 1.0 if np.random.uniform() < tc.mod_train else 0.0)
        t = torch.randint(1, preset.noise_steps, (tc.batch,))
        eps = torch.randn_like(y0)
        y_t = q_sample(y0, t, ab, eps)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=tc.bf16):
            eps_hat = fwd(y_t, t, cond, cond_mask)
        loss = F.mse_loss(eps_hat.float(), eps)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        ema_update(ema, model, it, preset)
        it += 1
        losses.append(loss.item())
        if it % 50 == 0 or it == tc.iterations:
            now = time.time()
            ips = (it - it_last) / max(now - t_last, 1e-9)
            wall += now - t_last
            t_last, it_last = now, it
            eta = (tc.iterations - it) / max(ips, 1e-9)
            rec = {"it": it, "loss": float(np.mean(losses)), "lr": lr_at(it - 1, preset), "it_s": round(ips, 3),
                   "wall_h": round(wall / 3600, 4)}
            losses = []
            log.write(json.dumps(rec) + "\n"); log.flush()
            print(f"it {it}/{tc.iterations} loss {rec['loss']:.4f} lr {rec['lr']:.2e} {ips:.2f} it/s "
                  f"ETA {eta / 3600:.1f} h", flush=True)
        if it % tc.ckpt_every == 0:
            save()
        if it % tc.eval_every == 0 or it == tc.iterations:   # and a last point at the end
            t0 = time.time()
            pt = curve_point(ema, preset, proto)
            model.train()
            pt.update(it=it, eval_s=round(time.time() - t0, 1), kind="curve")
            log.write(json.dumps(pt) + "\n"); log.flush()
            print(f"curve it {it}: ADE {pt['ADE']:.4f} FDE {pt['FDE']:.4f} ({pt['eval_s']} s)", flush=True)
            t_last = time.time()   # evaluation time is not training time
    wall += time.time() - t_last
    save()
    print(f"stopped at iteration {it}; checkpoint {state_path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
