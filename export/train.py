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
    if tc.lr_schedule == "cosine":
        span = max(1, tc.iterations - tc.restart - tc.warmup)
        lr = tc.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, max(0, it - tc.warmup) / span)))
    elif tc.lr_schedule == "step":
        lr = tc.lr * (tc.gamma ** sum(it >= m * tc.iters_per_epoch for m in tc.milestones))
    else:
        raise ValueError(f"unknown lr_schedule {tc.lr_schedule!r}; valid: step, cosine")
    if tc.warmup and 0 <= it < tc.warmup:
        lr *= (it + 1) / tc.warmup
    return lr


def eps_loss(eps_hat: torch.Tensor, eps: torch.Tensor, t: torch.Tensor, ab: torch.Tensor, snr_gamma: float = 0.0) -> torch.Tensor:
    """The eps MSE; with snr_gamma > 0 each sample weighted by min(SNR_t, gamma) / SNR_t (min-SNR-gamma
    for an eps-predicting net, Hang et al. ICCV 2023: the low-noise steps, whose SNR is above gamma,
    count less)."""
    if snr_gamma <= 0:
        return F.mse_loss(eps_hat, eps)
    snr = ab[t] / (1 - ab[t])
    w = torch.clamp(snr, max=snr_gamma) / snr
    return (w * (eps_hat - eps).pow(2).flatten(1).mean(1)).mean()


def ema_update(ema: torch.nn.Module, model: torch.nn.Module, it: int, preset: Preset) -> None:
    tc = preset.train
    with torch.no_grad():
        if it < tc.ema_start:
            for pe, p in zip(ema.parameters(), model.parameters()):
                pe.copy_(p)
        else:
            for pe, p in zip(ema.parameters(), model.parameters()):
                pe.mul_(tc.ema_beta).add_(p, alpha=1 - tc.ema_beta)


def curve_point(ema: torch.nn.Module, preset: Preset, proto: Protocol, every: int = 0, samples: int = 0,
                steps: int = 0, grid: str = "uniform", clip_radius=None) -> dict:
    """Best-of-K ADE/FDE on every Nth test window (seed 1): the learning curve's point. The preset's
    eval settings unless given (export/distill.py passes its student's steps, grid and x0 clip)."""
    from .predict import predict_windows
    tc, cfg = preset.train, preset.dataset
    every, K, steps = every or tc.eval_windows_every, samples or tc.eval_samples, steps or tc.eval_steps
    sub = proto.subset(every)
    ema.eval()
    out = predict_windows(ema, preset, sub.windows[:, :cfg.t_his], K, steps, seed=1, grid=grid,
                          clip_radius=clip_radius)
    fut = out[:, :, cfg.t_his:]
    dist = np.linalg.norm(fut - sub.windows[:, None, cfg.t_his:], axis=3)     # [W, K, F]
    return {"ADE": float(dist.mean(2).min(1).mean()), "FDE": float(dist[:, :, -1].min(1).mean()),
            "windows": len(sub.windows), "K": K, "steps": steps}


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


def init_from_shipped(ck: Path, manifest_path: Path, preset: Preset, params: int, seed: int) -> None:
    """Start a continued run in a fresh `ck` from what the repository holds: a shipped model's
    manifest (public/models/<id>.json) and its ONNX file (the fp32 file when present, else the fp16
    file the repository ships: the same weights, rounded to fp16). The ONNX initializers are the EMA
    weights; they become both the trained weights and the EMA, with a fresh Adam state (its
    moments were not shipped: the preset's warm-up covers that). The iteration and the wall clock
    are the manifest's, and its loss and learning curves become the start of this run's log, so
    the record keeps the whole chain. No folder outside the repository is needed."""
    from .onnx_export import torch_from_onnx
    tc = preset.train
    man = json.loads(manifest_path.read_text())
    tr = man.get("training", {})
    if tr.get("preset") != tc.init_from or tr.get("iterations") != tc.restart:
        raise ValueError(f"{manifest_path} is {tr.get('preset')} at iteration {tr.get('iterations')}; "
                         f"{preset.name} needs {tc.init_from} at iteration {tc.restart}")
    onnx_path = manifest_path.parent / man["onnx"]
    if not onnx_path.is_file():               # the fp32 file is not committed: its fp16 file holds the same weights
        from .fp32 import fp16_path
        onnx_path = fp16_path(onnx_path)
    net = torch_from_onnx(onnx_path, preset)
    ck.mkdir(parents=True, exist_ok=True)
    wall_h = float(tr.get("wall_clock_hours", 0.0))
    links = tr.get("lineage") or [{"from": 0, "to": tc.restart, "wall_clock_hours": wall_h}]

    def hours_at(it: int) -> float:          # the lineage's cumulative hours, linear within a link
        h0 = 0.0
        for l in links:
            if it <= l["to"]:
                return h0 + (l["wall_clock_hours"] - h0) * (it - l["from"]) / max(1, l["to"] - l["from"])
            h0 = l["wall_clock_hours"]
        return wall_h
    rows = [{"it": it, "loss": loss, "wall_h": round(hours_at(it), 4), "from_manifest": True}
            for it, loss in tr.get("loss_curve", [])]
    rows += [{**c, "kind": "curve", "from_manifest": True} for c in tr.get("learning_curve", [])]
    rows.sort(key=lambda r: (r["it"], r.get("kind", "")))
    (ck / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    write_run_config(ck, preset, params, init_from={"manifest": str(manifest_path), "sha256": man.get("sha256"),
                                                     "preset": tc.init_from, "it": tc.restart, "wall_h": wall_h})
    opt = torch.optim.Adam(net.parameters(), lr=tc.lr)
    g = torch.Generator().manual_seed(seed)
    st = {"model": net.state_dict(), "ema": net.state_dict(), "opt": opt.state_dict(), "it": tc.restart,
          "wall": wall_h * 3600, "np_rng": np.random.default_rng(seed).bit_generator.state,
          "drop_rng": np.random.default_rng([seed, 1]).bit_generator.state, "torch_rng": g.get_state(),
          "preset": preset.name}
    tmp = ck / "last.pt.tmp"
    torch.save(st, tmp)
    os.replace(tmp, ck / "last.pt")
    print(f"continuing {tc.init_from} from the shipped {onnx_path} at iteration {tc.restart} "
          f"(fresh optimiser)", flush=True)


def build(preset: Preset) -> TransLinear:
    return TransLinear(preset.model, preset.dataset.n_pre, preset.dataset.channels)


def _dist() -> tuple[int, int, int]:
    """(rank, world size, local rank) under torchrun (RANK/WORLD_SIZE/LOCAL_RANK), else (0, 1, 0)."""
    return (int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)),
            int(os.environ.get("LOCAL_RANK", 0)))


def _rank_seed(seed: int, rank: int, *stream: int):
    """Rank 0 keeps the single-process seeds (a resumed single-process run stays bit-identical);
    the other ranks get streams of their own."""
    return [seed, *stream] if rank == 0 else [seed, *stream, rank]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", required=True, help=f"one of: {', '.join(preset_names())}")
    ap.add_argument("--ckpt-dir", required=True)
    ap.add_argument("--data", default=None, help="folder with the data files (else $HUMANMAC_DATA)")
    ap.add_argument("--minutes", type=float, default=0, help="stop after this many minutes (0 = no limit)")
    ap.add_argument("--iterations", type=int, default=0, help="override the preset's iterations")
    ap.add_argument("--batch", type=int, default=0, help="override the preset's batch (per process)")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--bf16", choices=["on", "off", "preset"], default="preset")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto",
                    help="auto: CUDA when available (one GPU per process under torchrun), else CPU")
    ap.add_argument("--compile", action="store_true",
                    help="torch.compile the training forward (measured +10-14%% it/s here, about 40 s to compile)")
    ap.add_argument("--init-from", default=None,
                    help="a continued preset (train.init_from): the parent run's checkpoint folder, or the "
                         "parent's shipped manifest (public/models/<id>.json: weights from its ONNX file)")
    args = ap.parse_args(argv)

    rank, world, local = _dist()
    say = (lambda *a, **k: print(*a, **k, flush=True)) if rank == 0 else (lambda *a, **k: None)
    try:
        overrides = {}
        if args.iterations:
            overrides["iterations"] = args.iterations
        if args.batch:
            overrides["batch"] = args.batch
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
    cuda = args.device == "cuda" or (args.device == "auto" and torch.cuda.is_available())
    device = torch.device(f"cuda:{local}" if cuda else "cpu")
    if cuda:
        torch.cuda.set_device(device)
    dist = None
    if world > 1:
        import torch.distributed as dist
        dist.init_process_group("nccl" if cuda else "gloo")
    say(f"{world} process(es) on {device.type}: effective batch {tc.batch * world} ({tc.batch} per process)")
    ck.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(args.seed + rank)

    train, proto = load_protocol(cfg, args.data)
    sampler = TrainSampler(train, cfg.n_frames, seed=args.seed if rank == 0 else args.seed + 7919 * rank)
    model = build(preset)
    ema = copy.deepcopy(model).requires_grad_(False)
    it, wall = 0, 0.0
    drop_rng = np.random.default_rng(_rank_seed(args.seed, rank, 1))   # conditioning dropout, checkpointed
    state_path = ck / "last.pt"
    err = ""
    if rank == 0 and tc.init_from and not state_path.exists():
        try:
            src = Path(args.init_from)
            if src.suffix == ".json":
                init_from_shipped(ck, src, preset, count_parameters(model), args.seed)
            else:
                init_continued(ck, src, preset, count_parameters(model))
        except ValueError as e:
            err = str(e)
    if dist is not None:
        flag = [err]
        dist.broadcast_object_list(flag, src=0)
        err = flag[0]
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    opt_state = None
    if state_path.exists():
        st = torch.load(state_path, weights_only=False)
        model.load_state_dict(st["model"]); ema.load_state_dict(st["ema"]); opt_state = st["opt"]
        it, wall = st["it"], st["wall"]
        ranks = st.get("ranks")
        mine = ranks[rank] if ranks and len(ranks) == world else (st if rank == 0 else None)
        if mine is not None:
            sampler.rng.bit_generator.state = mine["np_rng"]
            if "drop_rng" in mine:
                drop_rng.bit_generator.state = mine["drop_rng"]
            torch.set_rng_state(mine["torch_rng"])
        say(f"resumed from {state_path} at iteration {it} ({wall / 3600:.2f} h so far)")
    elif rank == 0:
        write_run_config(ck, preset, count_parameters(model), world_size=world, device=device.type,
                         effective_batch=tc.batch * world, overrides=overrides,
                         gpu=torch.cuda.get_device_name(device) if cuda else None)
    model.to(device)
    ema.to(device)
    opt = torch.optim.Adam(model.parameters(), lr=tc.lr)
    if opt_state is not None:
        opt.load_state_dict(opt_state)
    net = model
    if dist is not None:
        from torch.nn.parallel import DistributedDataParallel
        net = DistributedDataParallel(model, device_ids=[local] if cuda else None)   # broadcasts rank 0's weights
        if opt_state is None:
            ema.load_state_dict(model.state_dict())
    dct = TorchDCT(cfg.n_frames, cfg.n_pre)
    dct.dct_L = dct.dct_L.to(device)
    ab = torch.tensor(cosine_alpha_bar(preset.noise_steps), dtype=torch.float32, device=device)
    log = open(ck / "log.jsonl", "a") if rank == 0 else None

    def streams() -> dict:
        return {"np_rng": sampler.rng.bit_generator.state, "drop_rng": drop_rng.bit_generator.state,
                "torch_rng": torch.get_rng_state()}

    def save():
        ranks = [None] * world
        if dist is not None:
            dist.all_gather_object(ranks, streams())
        else:
            ranks = [streams()]
        if rank != 0:
            return
        tmp = ck / "last.pt.tmp"
        torch.save({"model": model.state_dict(), "ema": ema.state_dict(), "opt": opt.state_dict(), "it": it,
                    "wall": wall, **ranks[0], "ranks": ranks, "world_size": world, "preset": preset.name}, tmp)
        os.replace(tmp, state_path)

    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    t_start = time.time()
    t_last, it_last, losses = time.time(), it, []
    model.train()
    fwd = torch.compile(net) if args.compile else net
    amp = torch.autocast(device.type, dtype=torch.bfloat16, enabled=tc.bf16)

    def stopping() -> bool:
        now = stop["now"] or bool(args.minutes and time.time() - t_start > args.minutes * 60)
        if dist is not None:         # every process stops at the same iteration
            flag = torch.tensor([1.0 if now else 0.0], device=device)
            dist.all_reduce(flag, op=dist.ReduceOp.MAX)
            now = flag.item() > 0
        return now

    while it < tc.iterations and not stopping():
        for g in opt.param_groups:
            g["lr"] = lr_at(it, preset)
        xb = sampler.batch(tc.batch)                                          # [B, N, C]
        x = torch.from_numpy(xb).to(device)
        y0 = dct.forward(x)                                                   # [B, L, C]
        cond = dct.forward(torch.from_numpy(pad_observation(xb[:, :cfg.t_his], cfg.n_frames)).to(device))
        cond_mask = torch.full((tc.batch,), 1.0 if drop_rng.uniform() < tc.mod_train else 0.0, device=device)
        t = torch.randint(1, preset.noise_steps, (tc.batch,)).to(device)
        eps = torch.randn(y0.shape).to(device)
        y_t = q_sample(y0, t, ab, eps)
        with amp:
            eps_hat = fwd(y_t, t, cond, cond_mask)
        loss = eps_loss(eps_hat.float(), eps, t, ab, tc.snr_gamma)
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
            mean = torch.tensor([float(np.mean(losses))], device=device)
            if dist is not None:
                dist.all_reduce(mean)
                mean /= world
            rec = {"it": it, "loss": mean.item(), "lr": lr_at(it - 1, preset), "it_s": round(ips, 3),
                   "wall_h": round(wall / 3600, 4)}
            losses = []
            if log:
                log.write(json.dumps(rec) + "\n"); log.flush()
            say(f"it {it}/{tc.iterations} loss {rec['loss']:.4f} lr {rec['lr']:.2e} {ips:.2f} it/s "
                f"ETA {eta / 3600:.1f} h")
        if it % tc.ckpt_every == 0:
            save()
        if rank == 0 and (it % tc.eval_every == 0 or it == tc.iterations):   # and a last point at the end
            t0 = time.time()
            pt = curve_point(copy.deepcopy(ema).cpu() if cuda else ema, preset, proto)
            model.train()
            pt.update(it=it, eval_s=round(time.time() - t0, 1), kind="curve")
            log.write(json.dumps(pt) + "\n"); log.flush()
            say(f"curve it {it}: ADE {pt['ADE']:.4f} FDE {pt['FDE']:.4f} ({pt['eval_s']} s)")
            t_last += time.time() - t0   # evaluation time is not training time (nor lost from the rate)
    wall += time.time() - t_last
    save()
    say(f"stopped at iteration {it}; checkpoint {state_path}")
    if dist is not None:          # the replicas must not have drifted apart: compare with rank 0's
        flat = torch.cat([p.detach().flatten() for p in model.parameters()])
        ref = flat.clone()
        dist.broadcast(ref, src=0)
        bad = torch.tensor([0.0 if torch.equal(flat, ref) else 1.0], device=device)
        dist.all_reduce(bad)
        dist.destroy_process_group()
        if bad.item():
            print(f"error: {int(bad.item())} of {world} processes ended with parameters unlike rank 0's",
                  file=sys.stderr)
            return 1
        say(f"ranks equal: {world} processes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
