"""Progressive distillation (Salimans & Ho, ICLR 2022) of a shipped sampler into a student
that takes half as many network calls per stage, with DCT-completion inside the teacher's steps.

    python -m export.distill --preset h36m-web-2step --teacher public/models/h36m-web.json \
        --ckpt-dir runs/h36m-web-2step [--minutes 80] [--threads 2]

The teacher is the shipped model at its default sampler (DDIM, eta 0, on the manifest's time grid,
with its x0 clip). A stage trains a student for S/2 steps on the grid's every other point: one
student step t -> t'' must land where two teacher steps t -> t' -> t'' land, the teacher's
DCT-completion at t' included (so the student learns the completed trajectory, not the raw one).
With `DistillConfig.span` > 2 (preset h36m-web-2step-direct) a student step spans that many teacher
steps instead of two, the completion at each point between included (8 steps into 2 in one stage).
The target is the x0 that makes a single DDIM step reach the teacher's x_t''
(x0~ = (x_t'' - s'' / s x_t) / (a'' - s'' / s a)), with the completion at t' continuing the noise the
known part of x_t carries (so the target is a function of x_t; see `teacher_target`); the loss is the student's x0 error on the
frames and channels the completion at t'' leaves to the sample (the rest is overwritten there),
weighted by max(SNR, 1) ("truncated SNR"). The student keeps the eps output of the ONNX contract.
With `DistillConfig.x0_from` (preset h36m-web-2step-x0) the student predicts x0 itself at the steps
t >= x0_from through a second head (model.TopX0TransLinear; started at a least-squares fit,
`fit_x0_head`): there an eps net's x0 is 70x as sensitive as its eps.
Each stage starts from the previous stage's student (the first from the teacher, or with `--init` from a
shipped student's manifest or a finished run's student.pt) and the next stage's teacher is this stage's
EMA student.
With `DistillConfig.energy` (presets h36m-web-2step-energy, h36m-web-2step-energy-end) part of each batch
is groups of one window and problem with several noises at the top step, and an energy distance between
the student's and the teacher's samples of each group (`energy_distance`) joins the loss, so the student
matches the spread of the teacher's samples and not only each sample; `energy_end` scores the final
samples too, the student's steps end to end against the teacher's whole sampler.

Problems are drawn as the app poses them: prediction, motion switch (a still target pose over the
last M frames, the frames between interpolated and free) and part control (a random set of body
parts following the window's own motion), with the probabilities of the preset's DistillConfig.

Kill it and start it again with the same arguments: it continues from `<ckpt-dir>/last.pt`
(student, EMA, Adam state, stage, every random stream); the teacher always comes from the repository.
Writes `<ckpt-dir>/log.jsonl` (loss per 50 iterations; ADE/FDE of the student on every 100th test
window at each stage's end), `<ckpt-dir>/stage<k>.pt` (each stage's EMA student) and, once the last
stage ends, `<ckpt-dir>/student.pt` and `<ckpt-dir>/record.json` (the training record for
`export.onnx_export --record`; the same command on a finished folder writes them again).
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

from .config import DistillConfig, Preset, get_preset, preset_names, to_dict
from .data import GROUPS, TrainSampler, load_protocol
from .diffusion import TorchDCT, clip_radius, clip_x0, cosine_alpha_bar, pad_observation, time_grid
from .model import TopX0TransLinear, TransLinear, count_parameters


def stage_grid(steps: int, grid: str, ab: np.ndarray, span: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a student of `steps` steps, each spanning `span` teacher steps: (t, the teacher's intermediate
    points, t''), one row per student step, increasing. With span 2 the intermediate points are one array
    (t'); otherwise [steps, span - 1], each row in the order the teacher passes them (descending). The
    student's grid must be every `span`-th point of the teacher's (true for the signal, linear and
    quadratic grids, which place k / S of the way)."""
    seq_s, prev_s = time_grid(steps, len(ab), grid, ab)
    seq_t, prev_t = time_grid(span * steps, len(ab), grid, ab)
    if not (np.array_equal(seq_s, seq_t[span - 1::span]) and np.array_equal(prev_s, prev_t[0::span])):
        raise ValueError(f"the {steps}-step {grid} grid is not every {'other' if span == 2 else f'{span}th'} "
                         f"point of the {span * steps}-step one")
    mids = np.stack([seq_t[span * i:span * i + span - 1][::-1] for i in range(steps)])
    return seq_s, (mids[:, 0] if span == 2 else mids), prev_s


def problems(xb: np.ndarray, cfg, dc: DistillConfig, groups: dict, rng: np.random.Generator
             ) -> tuple[np.ndarray, np.ndarray]:
    """Known motion and mask [B, N, C] per window, as the app's three modes build them
    (export.diffusion.completion_inputs), drawn per row: switch with p_switch, control with p_control."""
    B, N, C = xb.shape
    H = cfg.t_his
    known = np.repeat(xb[:, H - 1:H], N, axis=1).astype(np.float64)
    known[:, :H] = xb[:, :H]
    mask = np.zeros((B, N, C))
    mask[:, :H] = 1.0
    u = rng.uniform(size=B)
    parts = sorted(groups)
    for b in range(B):
        if u[b] < dc.p_switch:
            M = int(rng.integers(dc.switch_min, cfg.t_pred // 2 + 1))
            pose = xb[b, N - M]                                    # a still target pose
            gap = N - M - H
            w = (np.arange(1, gap + 1) / (gap + 1))[:, None]
            known[b, H:N - M] = xb[b, H - 1] * (1 - w) + pose * w
            known[b, N - M:] = pose
            mask[b, N - M:] = 1.0
        elif u[b] < dc.p_switch + dc.p_control:
            chosen = [p for p in parts if rng.uniform() < 0.4] or [parts[int(rng.integers(len(parts)))]]
            for p in chosen:
                for j in groups[p]:
                    known[b, :, 3 * j:3 * j + 3] = xb[b, :, 3 * j:3 * j + 3]
                    mask[b, :, 3 * j:3 * j + 3] = 1.0
    return known, mask


class Stepper:
    """DDIM (eta 0) steps with per-row timesteps, the x0 clip and DCT-completion, as
    export.diffusion.sample_ddim takes them (one row of a batch may sit at any step)."""

    def __init__(self, ab: np.ndarray, dct: TorchDCT, radius: torch.Tensor | None):
        self.ab = torch.tensor(ab, dtype=torch.float64)
        self.dct, self.radius = dct, radius

    def coef(self, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        ab = self.ab[t].float()[:, None, None]
        return ab.sqrt(), (1 - ab).sqrt()

    def x0(self, x: torch.Tensor, eps: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        a, s = self.coef(t)
        return (x - s * eps) / a

    def step(self, x: torch.Tensor, eps: torch.Tensor, t: torch.Tensor, tp: torch.Tensor) -> torch.Tensor:
        a, s = self.coef(t)
        x0 = (x - s * eps) / a
        if self.radius is not None:
            x0 = clip_x0(x0, self.radius, self.dct.dct_L, self.dct.idct_L)
            eps = (x - a * x0) / s
        ap, sp = self.coef(tp)
        return ap * x0 + sp * eps

    def complete(self, y: torch.Tensor, y_known: torch.Tensor, mask: torch.Tensor, tp: torch.Tensor,
                 z: torch.Tensor) -> torch.Tensor:
        ap, sp = self.coef(tp)
        known = self.dct.inverse(ap * y_known + sp * z)
        return self.dct.forward(mask * known + (1 - mask) * self.dct.inverse(y))


def shipped_net(man_path: Path, man: dict, preset: Preset) -> torch.nn.Module:
    """The shipped teacher's net, rebuilt from its ONNX file (the fp32 file, else the fp16 one)."""
    from .fp32 import fp16_path
    from .onnx_export import torch_from_onnx
    onnx_path = man_path.parent / man["onnx"]
    return torch_from_onnx(onnx_path if onnx_path.is_file() else fp16_path(onnx_path), preset)


def stepper_for(man: dict, ab: np.ndarray, dct: TorchDCT) -> Stepper:
    """The teacher's sampler steps: DDIM with the manifest's x0 clip (if any)."""
    radius = None
    if man.get("x0_clip") is not None:
        radius = torch.tensor(clip_radius(man["parents"], man["bone_lengths"], float(man["x0_clip"])), dtype=torch.float32)
    return Stepper(ab, dct, radius)


def teacher_target(teacher, st: Stepper, x, t, tm, t2, cond, cm, y_known, mask, z=None) -> torch.Tensor:
    """The x0 whose single DDIM step t -> t'' lands on the teacher's steps t -> t' (-> ...) -> t''.

    `tm` holds the teacher's intermediate points per row: [B] (one, progressive halving) or [B, m] (m, in
    the order the teacher passes them; DistillConfig.span). The completion at each of them noises the known
    motion with `z`; by default (None) with the noise the known part of x_t already carries,
    z = (x_t - a y_known) / s, which continues it on its own DDIM path. Fresh noise there makes the target
    random given x_t: the student then learns its mean, and measured on every 100th test window (K = 10)
    its samples lost diversity (4 steps: APD 4.67 against the teacher's 5.60 at 4 steps, ADE 0.4523
    against 0.4481), so the default keeps the target a function of x_t."""
    with torch.no_grad():
        if z is None:
            a, s = st.coef(t)
            z = (x - a * y_known) / s
        xc, tc = x, t
        for tn in tm.reshape(len(t), -1).T:
            xc = st.step(xc, teacher(xc, tc, cond, cm), tc, tn)
            xc, tc = st.complete(xc, y_known, mask, tn, z), tn
        x2 = st.step(xc, teacher(xc, tc, cond, cm), tc, t2)
        a, s = st.coef(t)
        a2, s2 = st.coef(t2)
        return (x2 - (s2 / s) * x) / (a2 - (s2 / s) * a)


def fit_x0_head(student: TopX0TransLinear, teacher, st: Stepper, dct: TorchDCT, cfg, dc: DistillConfig,
                grid: tuple, groups: dict, train, seed: int, batches: int = 16, ridge: float = 1e-2
                ) -> tuple[float, float]:
    """Start the student's x0 head (model.TopX0TransLinear) at the least-squares fit of the first stage's
    top-step targets (two teacher steps from pure noise) on the last layer's tokens, so the student
    begins near the teacher there too. Its own random streams: the run's stay as they are.
    Returns the fit's RMS error and the targets' RMS (what a head predicting 0 would miss by), DCT space."""
    sampler = TrainSampler(train, cfg.n_frames, seed=seed + 7)
    rng = np.random.default_rng([seed, 3])
    g = torch.Generator().manual_seed(seed + 3)
    seq, mid, prev = (torch.tensor(a) for a in grid)
    was = student.training
    student.eval()
    H, Y = [], []
    with torch.no_grad():
        for _ in range(batches):
            xb = sampler.batch(dc.batch)
            B = xb.shape[0]
            known, mask = problems(xb, cfg, dc, groups, rng)
            y_known = dct.forward(torch.tensor(known, dtype=torch.float32))
            mask_t = torch.tensor(mask, dtype=torch.float32)
            cond = dct.forward(torch.from_numpy(pad_observation(xb[:, :cfg.t_his], cfg.n_frames)))
            cm = torch.ones(B)
            x = torch.randn(y_known.shape, generator=g)
            t, t2 = (torch.full((B,), int(a[-1])) for a in (seq, prev))
            tm = mid[-1].expand(B, *mid.shape[1:])
            Y.append(teacher_target(teacher, st, x, t, tm, t2, cond, cm, y_known, mask_t).reshape(-1, y_known.shape[-1]))
            H.append(student.features(x, t, cond, cm).reshape(-1, student.cfg.d_model))
    Hm = torch.cat(H).double()
    Hm = torch.cat([Hm, torch.ones(len(Hm), 1, dtype=torch.float64)], 1)
    Ym = torch.cat(Y).double()
    A = Hm.T @ Hm
    W = torch.linalg.solve(A + ridge * torch.eye(len(A), dtype=torch.float64) * A.diagonal().mean(), Hm.T @ Ym)
    with torch.no_grad():
        student.x0_out.weight.copy_(W[:-1].T.float())
        student.x0_out.bias.copy_(W[-1].float())
    student.train(was)
    return float((Hm @ W - Ym).pow(2).mean().sqrt()), float(Ym.pow(2).mean().sqrt())


def draw_steps(S: int, B: int, p_top: float, g: torch.Generator) -> torch.Tensor:
    """The student step (0 .. S-1, S-1 the top) each row of a batch trains: uniform, and with `p_top` > 0 a row
    goes to the top step with that probability. The top step (pure noise to two teacher steps) is where a
    student misses: the first stage's EMA student of h36m-web-2step-x0 missed the top step's targets by an x0
    MSE of 0.47 of their spread, and each lower step by 0.3-1 % of it (export.distill_probe steps)."""
    j = torch.randint(0, S, (B,), generator=g)
    if p_top > 0:
        j = torch.where(torch.rand(B, generator=g) < p_top, torch.full_like(j, S - 1), j)
    return j


def energy_distance(S: torch.Tensor, T: torch.Tensor, distinct: bool = False) -> torch.Tensor:
    """The energy distance (Szekely) between the student's samples S and the teacher's T of each group,
    [G, m, D] each: 2 E|S - T| - E|S - S'| - E|T - T'|, the within-set means over distinct pairs (unbiased),
    one value per group [G]. It is 0 in expectation exactly when the two sets come from one distribution,
    and unlike a squared error per pair it rewards the student's samples for spreading as the teacher's do.
    `distinct`: the cross mean skips the pairs (S_i, T_i), for sets whose row i shares one noise (paired
    samples are close, and counting them biases the estimate below 0)."""
    cross = _mean_distance(S, T, distinct)
    return 2 * cross - spread(S) - spread(T)


def _mean_distance(A: torch.Tensor, B: torch.Tensor, distinct: bool) -> torch.Tensor:
    """Mean distance between the rows of A and of B per group [G, m, D] -> [G]; over i != j with `distinct`."""
    d = ((A[:, :, None] - B[:, None]) ** 2).sum(-1).add(1e-12).sqrt()
    m = A.shape[1]
    return (d * (1 - torch.eye(m, dtype=A.dtype))).sum((1, 2)) / (m * (m - 1)) if distinct else d.mean((1, 2))


def spread(X: torch.Tensor) -> torch.Tensor:
    """Mean distance between distinct samples of each group [G, m, D] -> [G]."""
    return _mean_distance(X, X, True)


def best_of_distance(S: torch.Tensor, Y: torch.Tensor) -> torch.Tensor:
    """Distance from each group's data Y [G, D] to the nearest of its samples S [G, m, D] -> [G]."""
    return ((S - Y[:, None]) ** 2).sum(-1).add(1e-12).sqrt().min(dim=1).values


def energy_settings_error(dc: DistillConfig) -> str | None:
    """What is wrong with a config's energy settings, in one line, or None."""
    if dc.energy_cross not in ("all", "distinct"):
        return f"energy_cross must be 'all' or 'distinct', not {dc.energy_cross!r}"
    if dc.energy_end and not dc.energy:
        return "energy_end needs the energy groups (energy > 0)"
    if dc.best and not dc.energy_end:
        return "best scores the final samples of energy_end (energy_end > 0)"
    if dc.energy and not (2 <= dc.energy_group <= dc.energy_rows <= dc.batch):
        return (f"the energy groups need 2 <= energy_group ({dc.energy_group}) <= energy_rows ({dc.energy_rows}) "
                f"<= batch ({dc.batch})")
    return None


def lr_at(it: int, dc: DistillConfig) -> float:
    """Linear warm-up, then cosine decay to 0 over the stage."""
    if it < dc.warmup:
        return dc.lr * (it + 1) / dc.warmup
    return dc.lr * 0.5 * (1 + math.cos(math.pi * (it - dc.warmup) / max(1, dc.iterations - dc.warmup)))


def curve_point(net, preset: Preset, proto, steps: int, radius) -> dict:
    """The student's ADE/FDE on every 100th test window, K = 10, at its steps, grid and x0 clip."""
    from .train import curve_point as point
    return point(net, preset, proto, every=100, samples=10, steps=steps, grid=preset.default_grid,
                 clip_radius=None if radius is None else radius.numpy())


def record(ck: Path) -> dict:
    """The training record of a finished distillation (`<ckpt-dir>`): its config, iterations, wall clock,
    loss curve (every 10th logged point) and the stage-end ADE/FDE points, for the student's manifest."""
    cfg = json.loads((ck / "config.json").read_text())
    rows = [json.loads(l) for l in (ck / "log.jsonl").read_text().splitlines() if l.strip()]
    losses = [r for r in rows if "loss" in r]
    dc = cfg["preset"]["distill"]
    per = dc["iterations"]
    st = torch.load(ck / "student.pt", weights_only=False)
    return {"preset": cfg["preset"]["name"], "distilled_from": cfg["teacher"], "chain": cfg["chain"],
            **({"init": cfg["init"]} if "init" in cfg else {}),
            "iterations": st["it"], "iterations_per_stage": per, "wall_clock_hours": round(st["wall"] / 3600, 3),
            "hardware": f"{cfg['host']}, {cfg['threads']} CPU threads", "threads": cfg["threads"], "config": dc,
            "loss_curve": [[(r["stage"] - 1) * per + r["it"], round(r["loss"], 5)] for r in losses[::10]],
            "stage_curve": [{k: r[k] for k in ("stage", "steps", "ADE", "FDE", "windows", "K")} for r in rows
                            if r.get("kind") == "curve"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", required=True, help=f"a student preset (with distill settings): {', '.join(preset_names())}")
    ap.add_argument("--teacher", required=True, help="the teacher's shipped manifest (public/models/<id>.json)")
    ap.add_argument("--ckpt-dir", required=True)
    ap.add_argument("--init", default=None, help="start the student from a shipped student's manifest "
                    "(public/models/h36m-web-2step.json) or a finished run's student.pt instead of the teacher")
    ap.add_argument("--data", default=None, help="folder with the data files (else $HUMANMAC_DATA)")
    ap.add_argument("--minutes", type=float, default=0, help="stop after this many minutes (0 = no limit)")
    ap.add_argument("--iterations", type=int, default=0, help="override the iterations per stage")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stop-after", type=int, default=0, help="stop after this many iterations in this invocation (tests)")
    ap.add_argument("--no-curve", action="store_true", help="skip the stage-end ADE/FDE point (tests)")
    args = ap.parse_args(argv)
    try:
        preset = get_preset(args.preset)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    dc = preset.distill
    if dc is None:
        print(f"error: {preset.name} has no distill settings", file=sys.stderr)
        return 2
    if args.iterations:
        import dataclasses
        dc = dataclasses.replace(dc, iterations=args.iterations)
    if args.threads:
        torch.set_num_threads(args.threads)
    man_path = Path(args.teacher)
    man = json.loads(man_path.read_text())
    if man.get("dataset") != preset.dataset.name:
        print(f"error: {man_path} is a {man.get('dataset')} model; {preset.name} is {preset.dataset.name}", file=sys.stderr)
        return 2
    cfg = preset.dataset
    teacher_steps = int(man["default_steps"])
    span = dc.span
    chain = [teacher_steps // span ** k for k in range(dc.halvings + 1)]
    cut = "halved" if span == 2 else f"divided by {span}"
    if teacher_steps % span ** dc.halvings:
        print(f"error: {teacher_steps} steps cannot be {cut} {dc.halvings} times", file=sys.stderr)
        return 2
    if chain[-1] != preset.default_steps:
        print(f"error: {teacher_steps} steps {cut} {dc.halvings} times is {chain[-1]}, "
              f"but {preset.name} samples with {preset.default_steps}", file=sys.stderr)
        return 2
    bad = energy_settings_error(dc)
    if bad:
        print(f"error: {preset.name}: {bad}", file=sys.stderr)
        return 2
    if man.get("default_grid") != preset.default_grid:
        print(f"error: the teacher samples on the {man.get('default_grid')} grid, {preset.name} on {preset.default_grid}",
              file=sys.stderr)
        return 2
    ab_np = cosine_alpha_bar(preset.noise_steps)
    grids = [stage_grid(c // span, preset.default_grid, ab_np, span) for c in chain[:-1]]

    ck = Path(args.ckpt_dir)
    ck.mkdir(parents=True, exist_ok=True)
    train, proto = load_protocol(cfg, args.data)
    sampler = TrainSampler(train, cfg.n_frames, seed=args.seed)
    prob_rng = np.random.default_rng([args.seed, 2])
    g = torch.Generator().manual_seed(args.seed)
    torch.manual_seed(args.seed)                             # the student's dropout
    shipped = shipped_net(man_path, man, preset)
    if dc.x0_from:                                           # the teacher's weights, and an x0 head at the top
        student = TopX0TransLinear(preset.model, cfg.n_pre, cfg.channels, ab_np, dc.x0_from)
        missing, _ = student.load_state_dict(shipped.state_dict(), strict=False)
        assert all(k.startswith("x0_out.") or k.startswith("eps_") for k in missing), missing
        student.train()
    else:
        student = copy.deepcopy(shipped).train()
    init = None
    if args.init:
        init_path = Path(args.init)
        if init_path.suffix == ".pt":                        # a finished run's student.pt (its EMA)
            from .onnx_export import load_ema, sha256
            start, init_man = load_ema(preset, init_path), {"sha256": sha256(init_path)}
        else:
            init_man = json.loads(init_path.read_text())
            start = shipped_net(init_path, init_man, preset)
        a, b = start.state_dict(), student.state_dict()
        if a.keys() != b.keys() or ("eps_eps" in b and not torch.equal(a["eps_eps"], b["eps_eps"])):
            print(f"error: {init_path} is not a student of {preset.name}'s layout", file=sys.stderr)
            return 2
        student.load_state_dict(a)
        student.train()
        init = {"manifest" if init_path.suffix != ".pt" else "checkpoint": str(init_path), "sha256": init_man.get("sha256")}
        before = (init_man.get("training") if init_path.suffix != ".pt" else
                  json.loads((init_path.parent / "record.json").read_text()) if (init_path.parent / "record.json").is_file()
                  else None)
        if before:                                           # the start's own training record, so the lineage is whole
            init["training"] = before
    if not dc.dropout:
        for mod in student.modules():
            if isinstance(mod, torch.nn.Dropout):
                mod.p = 0.0
    ema = copy.deepcopy(student).requires_grad_(False)
    teacher = copy.deepcopy(shipped).eval().requires_grad_(False)
    stage, it, wall = 0, 0, 0.0
    opt = torch.optim.Adam(student.parameters(), lr=dc.lr)
    state_path = ck / "last.pt"
    if state_path.exists():
        s = torch.load(state_path, weights_only=False)
        if s.get("teacher_sha256") != man.get("sha256"):
            print(f"error: {state_path} distils another teacher ({s.get('teacher_sha256')}); start a new --ckpt-dir",
                  file=sys.stderr)
            return 2
        stage, it, wall = s["stage"], s["it"], s["wall"]
        student.load_state_dict(s["student"]); ema.load_state_dict(s["ema"])
        if "x0_out.weight" in s["teacher"]:                  # a later stage: the previous student teaches
            teacher = copy.deepcopy(ema).eval().requires_grad_(False)
        teacher.load_state_dict(s["teacher"])
        opt.load_state_dict(s["opt"])
        sampler.rng.bit_generator.state = s["np_rng"]
        prob_rng.bit_generator.state = s["prob_rng"]
        g.set_state(s["torch_rng"])
        if "cpu_rng" in s:
            torch.set_rng_state(s["cpu_rng"])
        print(f"resumed from {state_path}: stage {stage + 1}/{len(grids)}, iteration {it}", flush=True)
    else:
        (ck / "config.json").write_text(json.dumps({
            "preset": to_dict(preset), "teacher": {"manifest": str(man_path), "sha256": man.get("sha256"),
                                                   "steps": teacher_steps, "grid": man.get("default_grid")},
            "chain": chain, "params": count_parameters(student), "seed": args.seed, **({"init": init} if init else {}),
            "host": platform.processor() or platform.machine(), "threads": torch.get_num_threads()}, indent=1))
    dct = TorchDCT(cfg.n_frames, cfg.n_pre)
    st = stepper_for(man, ab_np, dct)
    radius = st.radius
    groups = GROUPS[cfg.name]
    if dc.x0_from and not state_path.exists() and init is None:
        rms, rms0 = fit_x0_head(student, teacher, st, dct, cfg, dc, grids[0], groups, train, args.seed)
        ema.load_state_dict(student.state_dict())
        print(f"x0 head at t >= {dc.x0_from}: least-squares start, RMS {rms:.4f} on the top step's targets "
              f"(theirs {rms0:.4f})", flush=True)
    log = open(ck / "log.jsonl", "a")
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    t_start = time.time()
    amp = torch.autocast("cpu", dtype=torch.bfloat16, enabled=dc.bf16)

    def save():
        tmp = ck / "last.pt.tmp"
        torch.save({"stage": stage, "it": it, "wall": wall, "student": student.state_dict(), "ema": ema.state_dict(),
                    "teacher": teacher.state_dict(), "opt": opt.state_dict(), "np_rng": sampler.rng.bit_generator.state,
                    "prob_rng": prob_rng.bit_generator.state, "torch_rng": g.get_state(),
                    "cpu_rng": torch.get_rng_state(), "teacher_sha256": man.get("sha256"), "preset": preset.name}, tmp)
        os.replace(tmp, state_path)

    t_last, it_last, losses, eds, ratios, eds_end, ratios_end = time.time(), it, [], [], [], [], []
    bos, bos_t = [], []
    done_here = 0
    while stage < len(grids) and not stop["now"]:
        seq, mid, prev = (torch.tensor(a) for a in grids[stage])
        S = len(seq)
        tseq, tprev = (torch.tensor(a) for a in time_grid(chain[stage], len(ab_np), preset.default_grid, ab_np))
        while it < dc.iterations:
            if (stop["now"] or (args.minutes and time.time() - t_start > args.minutes * 60)
                    or (args.stop_after and done_here >= args.stop_after)):
                stop["now"] = True
                break
            for pg in opt.param_groups:
                pg["lr"] = lr_at(it, dc)
            G, m = (dc.energy_rows // dc.energy_group, dc.energy_group) if dc.energy else (0, 0)
            Bu = dc.batch - G * m
            xb = sampler.batch(Bu + G)
            known, mask = problems(xb, cfg, dc, groups, prob_rng)
            if G:                                            # energy groups: one window and problem, m noises
                rows = np.r_[np.arange(Bu), np.repeat(np.arange(Bu, Bu + G), m)]
                xb, known, mask = xb[rows], known[rows], mask[rows]
            B = xb.shape[0]
            y0 = dct.forward(torch.from_numpy(xb))
            y_known = dct.forward(torch.tensor(known, dtype=torch.float32))
            mask_t = torch.tensor(mask, dtype=torch.float32)
            cond = dct.forward(torch.from_numpy(pad_observation(xb[:, :cfg.t_his], cfg.n_frames)))
            cm = torch.ones(B)
            j = draw_steps(S, B, dc.p_top, g)
            j[Bu:] = S - 1                                   # the energy groups sit at the top step
            t, tm, t2 = seq[j], mid[j], prev[j]
            noise = torch.randn(y0.shape, generator=g)
            z0 = torch.randn(y0.shape, generator=g)
            a, s = st.coef(t)
            x = st.complete(a * y0 + s * noise, y_known, mask_t, t, z0)
            top = (j == S - 1)[:, None, None]
            x = torch.where(top, noise, x)                   # the sampler starts from pure noise, uncompleted
            target = teacher_target(teacher, st, x, t, tm, t2, cond, cm, y_known, mask_t)
            with amp:
                eps = student(x, t, cond, cm)
            x0 = st.x0(x, eps.float(), t)
            err = dct.inverse(x0 - target) * (1 - mask_t)     # what the completion at t'' leaves to the sample
            snr = (a ** 2 / s ** 2).clamp_min(1.0)
            loss = (snr * err.pow(2)).sum() / (1 - mask_t).sum().clamp_min(1.0)
            total = loss
            if G:                                            # pose space, free part, per element (RMS-like)
                free = 1 - mask_t[Bu:]
                n = free.sum((1, 2)).clamp_min(1.0).sqrt()[:, None, None]
                Sx = (dct.inverse(x0[Bu:]) * free / n).reshape(G, m, -1)
                Tx = (dct.inverse(target[Bu:]) * free / n).reshape(G, m, -1)
                ed = energy_distance(Sx, Tx, dc.energy_cross == "distinct").mean()
                total = loss + dc.energy * ed
                eds.append(ed.item())
                ratios.append((spread(Sx.detach()) / spread(Tx).clamp_min(1e-9)).mean().item())
            if G and dc.energy_end:                          # the final samples: student's S steps vs teacher's
                xs, xt = x[Bu:], x[Bu:]
                ys, ms, c, c_m = y_known[Bu:], mask_t[Bu:], cond[Bu:], cm[Bu:]
                with torch.no_grad():
                    for i in reversed(range(len(tseq))):
                        ti, tpi = (torch.full((G * m,), int(v)) for v in (tseq[i], tprev[i]))
                        xt = st.step(xt, teacher(xt, ti, c, c_m), ti, tpi)
                        xt = st.complete(xt, ys, ms, tpi, torch.randn(xt.shape, generator=g))
                for i in reversed(range(S)):
                    ti, tpi = (torch.full((G * m,), int(v)) for v in (seq[i], prev[i]))
                    if i == S - 1:
                        e = eps[Bu:].float()
                    else:
                        with amp:
                            e = student(xs, ti, c, c_m).float()
                    xs = st.step(xs, e, ti, tpi)
                    xs = st.complete(xs, ys, ms, tpi, torch.randn(xs.shape, generator=g))
                Fs = (dct.inverse(xs) * free / n).reshape(G, m, -1)
                Ft = (dct.inverse(xt) * free / n).reshape(G, m, -1)
                ed_end = energy_distance(Fs, Ft, dc.energy_cross == "distinct").mean()
                total = total + dc.energy_end * ed_end
                if dc.best:                                  # the nearest final sample of each group to the data
                    Y = (torch.from_numpy(np.ascontiguousarray(xb[Bu:])).float() * free / n).reshape(G, m, -1)[:, 0]
                    bo = best_of_distance(Fs, Y).mean()
                    total = total + dc.best * bo
                    bos.append(bo.item())
                    bos_t.append(best_of_distance(Ft, Y).mean().item())
                eds_end.append(ed_end.item())
                ratios_end.append((spread(Fs.detach()) / spread(Ft).clamp_min(1e-9)).mean().item())
            opt.zero_grad(set_to_none=True)
            total.backward()
            torch.nn.utils.clip_grad_norm_(student.parameters(), dc.grad_clip)
            opt.step()
            with torch.no_grad():
                for pe, p in zip(ema.parameters(), student.parameters()):
                    pe.mul_(dc.ema_beta).add_(p, alpha=1 - dc.ema_beta)
            it += 1
            done_here += 1
            losses.append(loss.item())
            if it % 50 == 0:
                now = time.time()
                ips = (it - it_last) / max(now - t_last, 1e-9)
                wall += now - t_last
                t_last, it_last = now, it
                rec = {"stage": stage + 1, "steps": S, "it": it, "loss": float(np.mean(losses)), "lr": lr_at(it - 1, dc),
                       "it_s": round(ips, 3), "wall_h": round(wall / 3600, 4)}
                if eds:                                      # the energy term, and the student's spread / the teacher's
                    rec.update(energy=float(np.mean(eds)), spread=float(np.mean(ratios)))
                if eds_end:
                    rec.update(energy_end=float(np.mean(eds_end)), spread_end=float(np.mean(ratios_end)))
                if bos:                                      # the student's best of m against the teacher's, to the data
                    rec.update(best=float(np.mean(bos)), best_teacher=float(np.mean(bos_t)))
                losses, eds, ratios, eds_end, ratios_end = [], [], [], [], []
                bos, bos_t = [], []
                log.write(json.dumps(rec) + "\n"); log.flush()
                print(f"stage {stage + 1}/{len(grids)} ({span * S} -> {S} steps) it {it}/{dc.iterations} "
                      f"loss {rec['loss']:.5f}"
                      + (f" energy {rec['energy']:.5f} spread {rec['spread']:.3f}" if "energy" in rec else "")
                      + (f" end {rec['energy_end']:.5f} spread {rec['spread_end']:.3f}" if "energy_end" in rec else "")
                      + (f" best {rec['best']:.4f} (teacher {rec['best_teacher']:.4f})" if "best" in rec else "")
                      + f" lr {rec['lr']:.2e} {ips:.2f} it/s", flush=True)
            if it % dc.ckpt_every == 0:
                save()
        if stop["now"]:
            break
        torch.save({"ema": ema.state_dict(), "steps": S, "stage": stage + 1}, ck / f"stage{stage + 1}.pt")
        if not args.no_curve:
            t0 = time.time()
            pt = curve_point(ema, preset, proto, S, radius)
            pt.update(stage=stage + 1, it=it, kind="curve", eval_s=round(time.time() - t0, 1))
            log.write(json.dumps(pt) + "\n"); log.flush()
            print(f"stage {stage + 1}: {S} steps, ADE {pt['ADE']:.4f} FDE {pt['FDE']:.4f}", flush=True)
            t_last = time.time()
        # the next stage: this stage's EMA student teaches, and the student starts from it
        teacher = copy.deepcopy(ema).eval().requires_grad_(False)
        student.load_state_dict(ema.state_dict())
        opt = torch.optim.Adam(student.parameters(), lr=dc.lr)
        stage, it = stage + 1, 0
        it_last = 0
        save()
    wall += time.time() - t_last
    save()
    done = stage >= len(grids)
    if done:
        torch.save({"ema": ema.state_dict(), "it": dc.iterations * dc.halvings, "wall": wall, "preset": preset.name}, ck / "student.pt")
        (ck / "record.json").write_text(json.dumps(record(ck), indent=1) + "\n")
    print(f"{'finished' if done else 'stopped'}: stage {min(stage + 1, len(grids))}/{len(grids)}, "
          f"iteration {it}; checkpoint {state_path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
