"""Probes of a distillation stage (docs/distillation.md, "Where the student misses"). Not a test:
they print numbers.

    python -m export.distill_probe steps --student runs/<dir>/stage1.pt --stage 1 [--teacher-stage <stage1.pt>]
    python -m export.distill_probe top --student runs/<dir>/stage1.pt --iterations 600 --out runs/top.pt

`steps`: per student step, the x0 error of a stage's EMA student against that stage's targets (two
teacher steps, the completion between them, as export/distill.py trains it), on held-out batches drawn
as the training draws them: the error, the targets' spread (their variance over the batch) and the
ratio, in pose space over the frames the completion leaves to the sample. Stage 1's teacher is the
shipped net; stage 2's is stage 1's student (`--teacher-stage`).

`top`: trains a stage-1 student on its top step only (pure noise to two teacher steps; constant lr,
EMA as in the preset) and prints the EMA's held-out top-step error every 100 iterations; `--out` keeps
the EMA for export.onnx_export.
"""
from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from .config import get_preset
from .data import GROUPS, TrainSampler, load_protocol
from .diffusion import TorchDCT, cosine_alpha_bar, pad_observation
from .distill import problems, shipped_net, stage_grid, stepper_for, teacher_target
from .onnx_export import load_ema


class Probe:
    """A student preset's sampler pieces and its shipped teacher, as export/distill.py builds them."""

    def __init__(self, preset_name: str, teacher_manifest: str, data: str | None):
        self.preset = get_preset(preset_name)
        self.cfg, self.dc = self.preset.dataset, self.preset.distill
        man_path = Path(teacher_manifest)
        self.man = json.loads(man_path.read_text())
        self.shipped = shipped_net(man_path, self.man, self.preset).eval().requires_grad_(False)
        self.ab = cosine_alpha_bar(self.preset.noise_steps)
        self.dct = TorchDCT(self.cfg.n_frames, self.cfg.n_pre)
        self.st = stepper_for(self.man, self.ab, self.dct)
        self.train, _ = load_protocol(self.cfg, data)
        self.groups = GROUPS[self.cfg.name]

    def net(self, path: str) -> torch.nn.Module:
        return load_ema(self.preset, Path(path))

    def grid(self, stage: int):
        span = self.dc.span
        steps = int(self.man["default_steps"]) // span ** stage
        return tuple(torch.tensor(a) for a in stage_grid(steps, self.preset.default_grid, self.ab, span))

    def batch(self, teacher, grid, j: int | None, sampler, rng, g):
        """One training batch at student step j (None: the top), with its targets."""
        cfg, dct, st = self.cfg, self.dct, self.st
        seq, mid, prev = grid
        S = len(seq)
        j = S - 1 if j is None else j
        xb = sampler.batch(self.dc.batch)
        B = xb.shape[0]
        known, mask = problems(xb, cfg, self.dc, self.groups, rng)
        y0 = dct.forward(torch.from_numpy(xb))
        y_known = dct.forward(torch.tensor(known, dtype=torch.float32))
        mask_t = torch.tensor(mask, dtype=torch.float32)
        cond = dct.forward(torch.from_numpy(pad_observation(xb[:, :cfg.t_his], cfg.n_frames)))
        cm = torch.ones(B)
        t, t2 = (torch.full((B,), int(a[j])) for a in (seq, prev))
        tm = mid[j].expand(B, *mid.shape[1:])                   # [B] or [B, span - 1]
        noise = torch.randn(y0.shape, generator=g)
        if j == S - 1:
            x = noise                                               # the sampler starts from pure noise
        else:
            a, s = st.coef(t)
            x = st.complete(a * y0 + s * noise, y_known, mask_t, t, torch.randn(y0.shape, generator=g))
        with torch.no_grad():
            target = teacher_target(teacher, st, x, t, tm, t2, cond, cm, y_known, mask_t)
        return x, t, cond, cm, mask_t, target

    def error(self, net, b) -> tuple[float, float]:
        """The x0 MSE of `net` on a batch and the targets' spread, pose space, free frames only."""
        x, t, cond, cm, mask_t, target = b
        free = 1 - mask_t
        with torch.no_grad():
            x0 = self.st.x0(x, net(x, t, cond, cm), t)
            err = float((self.dct.inverse(x0 - target) * free).pow(2).sum() / free.sum())
            tp = self.dct.inverse(target)
            mu = (tp * free).sum(0, keepdim=True) / free.sum(0, keepdim=True).clamp_min(1)
            spread = float(((tp - mu) * free).pow(2).sum() / free.sum())
        return err, spread


def step_errors(p: Probe, student, teacher, stage: int, batches: int = 3, seed: int = 99) -> list[dict]:
    """Per student step of `stage` (1-based): its x0 error, the targets' spread and their ratio, `batches` each."""
    grid = p.grid(stage)
    sampler = TrainSampler(p.train, p.cfg.n_frames, seed=seed)
    rng, g = np.random.default_rng(seed), torch.Generator().manual_seed(seed)
    rows = []
    for j in range(len(grid[0])):
        e = v = 0.0
        for _ in range(batches):
            de, dv = p.error(student, p.batch(teacher, grid, j, sampler, rng, g))
            e, v = e + de, v + dv
        rows.append({"step": j, "t": int(grid[0][j]), "t_next": int(grid[2][j]), "x0_mse": e / batches,
                     "spread": v / batches, "ratio": e / v})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("probe", choices=["steps", "top"])
    ap.add_argument("--preset", default="h36m-web-2step-x0")
    ap.add_argument("--teacher", default="public/models/h36m-web.json", help="the shipped teacher's manifest")
    ap.add_argument("--student", required=True, help="a stage's file (<ckpt-dir>/stage<k>.pt) or student.pt")
    ap.add_argument("--stage", type=int, default=1)
    ap.add_argument("--teacher-stage", default=None, help="stage 2: stage 1's file (its student teaches)")
    ap.add_argument("--batches", type=int, default=3, help="held-out batches per step")
    ap.add_argument("--iterations", type=int, default=600)
    ap.add_argument("--lr", type=float, default=5e-5)
    ap.add_argument("--out", default=None)
    ap.add_argument("--data", default=None)
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    p = Probe(args.preset, args.teacher, args.data)
    student = p.net(args.student)
    if args.probe == "steps":
        teacher = p.shipped if args.stage == 1 else p.net(args.teacher_stage)
        for r in step_errors(p, student, teacher, args.stage, args.batches):
            print(json.dumps(r), flush=True)
        return 0
    grid = p.grid(1)
    ev = (TrainSampler(p.train, p.cfg.n_frames, seed=99), np.random.default_rng(5), torch.Generator().manual_seed(5))
    held = [p.batch(p.shipped, grid, None, *ev) for _ in range(args.batches)]

    def held_ratio(net):
        e = v = 0.0
        for b in held:
            de, dv = p.error(net.eval(), b)
            e, v = e + de, v + dv
        return e / v

    ema = copy.deepcopy(student).requires_grad_(False)
    student.train()
    opt = torch.optim.Adam(student.parameters(), lr=args.lr)
    tr = (TrainSampler(p.train, p.cfg.n_frames, seed=11), np.random.default_rng(12), torch.Generator().manual_seed(13))
    print(json.dumps({"it": 0, "held_ratio": held_ratio(ema)}), flush=True)
    t0, losses = time.time(), []
    for it in range(1, args.iterations + 1):
        x, t, cond, cm, mask_t, target = p.batch(p.shipped, grid, None, *tr)
        student.train()
        err = p.dct.inverse(p.st.x0(x, student(x, t, cond, cm), t) - target) * (1 - mask_t)
        loss = err.pow(2).sum() / (1 - mask_t).sum().clamp_min(1.0)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(student.parameters(), p.dc.grad_clip)
        opt.step()
        with torch.no_grad():
            for pe, q in zip(ema.parameters(), student.parameters()):
                pe.mul_(p.dc.ema_beta).add_(q, alpha=1 - p.dc.ema_beta)
        losses.append(loss.item())
        if it % 100 == 0 or it == args.iterations:
            print(json.dumps({"it": it, "train_loss": round(float(np.mean(losses)), 6), "held_ratio": held_ratio(ema),
                              "s_per_it": round((time.time() - t0) / it, 3)}), flush=True)
            losses = []
    if args.out:
        torch.save({"ema": ema.state_dict(), "it": args.iterations, "preset": p.preset.name}, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
