"""Regenerate tests/fixtures/ (never edit them by hand):

    python -m export.fixtures [--out DIR]

- dct.json: DCT rows D[:L] and inverse columns for both datasets' N and L
- schedule.json: alpha_bar (1000) and DDIM time grids
- tiny.onnx + tiny.json: a random-weight net on the H36M skeleton (manifest too)
- traces/<name>.json + .bin: full sampling runs with injected noise, one per
  entry of TRACES (their names in traces/index.json).
- traces/e2e-cli.json + .bin: the CLI's whole path from a raw clip of world positions:
  windowing, completion inputs, the TypeScript noise streams and conditioning draws
  (src/rng.ts, ported here as TsRng) from a seed, sampling, and world samples out.
  Inputs: observation, target / reference motion, parts, x_T, per-step noise;
  outputs after each step: eps, x0, x (the sample after completion), and the
  known / unknown motions of the completion step.

The net inside the traces is the tiny ONNX model run by onnxruntime (the same
kernels the TypeScript side uses), and the sampler runs in float64 here as it
does in TypeScript (the net sees float32 in both), so the traces test the
sampler, not float rounding; tests/python checks PyTorch vs ORT separately.
The observations are synthetic (sines around a random pose): no data clip.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import torch

from .config import get_preset
from .data import BONE_LENGTHS, GROUPS, SKELETONS
from .diffusion import (Completion, TorchDCT, completion_inputs, cosine_alpha_bar, dct_matrix, time_grid,
                        clip_radius, ddim_timesteps, idct_matrix, pad_observation, sample_ddim)
from .rigid import Rigid, at_end, observed_lengths, on_x0, project
from .samplers import sample_dpmpp_2m
from .model import TransLinear, randomize_
from .onnx_export import export_onnx, manifest_for
from .ort_net import OrtNet
from .model import count_parameters

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "fixtures"


def synthetic_motion(N: int, C: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 0.3, C)
    f = rng.uniform(0.2, 2.0, C)
    ph = rng.uniform(0, 2 * np.pi, C)
    t = np.arange(N)[:, None] / 50.0
    return (base + 0.08 * np.sin(2 * np.pi * f * t + ph)).astype(np.float32)


M32 = 0xFFFFFFFF


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & M32


class TsRng:
    """src/rng.ts in Python, draw for draw: xoshiro128** seeded by splitmix32, uniforms from the
    top 24 bits, normals by Box-Muller (cos first, sin kept as the spare)."""

    def __init__(self, seed: int):
        x = (int(seed) & M32) ^ 0x9E3779B9
        self.s = []
        for _ in range(4):
            x = (x + 0x9E3779B9) & M32
            z = x
            z = ((z ^ (z >> 16)) * 0x85EBCA6B) & M32
            z = ((z ^ (z >> 13)) * 0xC2B2AE35) & M32
            self.s.append((z ^ (z >> 16)) & M32)
        self.spare = None

    def next_u32(self) -> int:
        s = self.s
        r = (_rotl((s[1] * 5) & M32, 7) * 9) & M32
        t = (s[1] << 9) & M32
        s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 11)
        return r

    def uniform(self) -> float:
        return (self.next_u32() >> 8) / 16777216

    def normal(self) -> float:
        if self.spare is not None:
            v, self.spare = self.spare, None
            return v
        u = 0.0
        while u == 0.0:
            u = self.uniform()
        v = self.uniform()
        r = math.sqrt(-2 * math.log(u))
        self.spare = r * math.sin(2 * math.pi * v)
        return r * math.cos(2 * math.pi * v)

    def normals(self, n: int) -> np.ndarray:
        return np.array([self.normal() for _ in range(n)], dtype=np.float64)


def ts_cond_draws(seed: int, windows: int, mod_test: float) -> list[int]:
    """src/predict.ts `condDraws`: per-window conditioning from its own stream."""
    rng = TsRng(((int(seed) & M32) ^ 0x5BD1E995) & M32)
    return [1 if rng.uniform() < mod_test else 0 for _ in range(windows)]


@dataclass(frozen=True)
class TraceSpec:
    """One parity trace: a sampling run of the tiny net with injected noise."""
    sampler: str
    mode: str
    steps: int
    seed: int
    grid: str = "uniform"
    x0_clip: Optional[float] = None
    samples: int = 3
    rigid: str = "off"

    @property
    def name(self) -> str:
        return (f"{self.sampler}-{self.mode}" + ("" if self.grid == "uniform" else f"-{self.grid}")
                + ("" if self.x0_clip is None else "-clip") + ("" if self.rigid == "off" else f"-rigid-{self.rigid}"))


# The one list of parity traces: written here, listed in traces/index.json, replayed by
# tests/unit/parity.test.ts (TypeScript) and tests/python/test_onnx.py (PyTorch).
TRACES = (
    *(TraceSpec(s, m, steps=10, seed=11) for s in ("ddim", "dpmpp") for m in ("predict", "switch", "control")),
    TraceSpec("dpmpp", "switch", steps=8, seed=12, grid="quadratic"),
    TraceSpec("ddim", "control", steps=8, seed=13, grid="quadratic"),
    TraceSpec("ddim", "predict", steps=12, seed=14, grid="linear"),
    TraceSpec("ddim", "switch", steps=12, seed=15, grid="linear"),
    TraceSpec("dpmpp", "control", steps=12, seed=16, grid="linear"),
    TraceSpec("ddim", "predict", steps=6, seed=17, grid="signal"),
    TraceSpec("ddim", "control", steps=8, seed=18, grid="signal"),
    TraceSpec("dpmpp", "switch", steps=8, seed=19, grid="signal"),
    TraceSpec("ddim", "predict", steps=5, seed=20, grid="signal", x0_clip=0.5),
    TraceSpec("dpmpp", "control", steps=8, seed=21, grid="signal", x0_clip=0.5),
    TraceSpec("ddim", "predict", steps=6, seed=22, grid="signal", rigid="both"),
    TraceSpec("dpmpp", "control", steps=8, seed=23, grid="signal", rigid="x0"),
    TraceSpec("ddim", "switch", steps=6, seed=24, grid="signal", x0_clip=0.5, rigid="end"),
)


def write_trace(out: Path, name: str, meta: dict, arrays: dict[str, np.ndarray]) -> None:
    (out / "traces").mkdir(parents=True, exist_ok=True)
    index, blobs, off = {}, [], 0
    for k, v in arrays.items():
        a = np.ascontiguousarray(v, dtype=np.float32)
        index[k] = {"shape": list(a.shape), "offset": off}
        blobs.append(a.tobytes())
        off += a.size
    (out / "traces" / f"{name}.bin").write_bytes(b"".join(blobs))
    (out / "traces" / f"{name}.json").write_text(json.dumps({**meta, "arrays": index}, indent=1) + "\n")


def run_trace(out: Path, net, preset, spec: TraceSpec) -> None:
    sampler, mode, steps, K, seed, grid, x0_clip = (spec.sampler, spec.mode, spec.steps, spec.samples, spec.seed,
                                                   spec.grid, spec.x0_clip)
    cfg = preset.dataset
    N, L, C, H = cfg.n_frames, cfg.n_pre, cfg.channels, cfg.t_his
    motion = synthetic_motion(N, C, seed)
    obs = motion[:H]
    target = reference = None
    parts: tuple[str, ...] = ()
    if mode == "switch":
        target = synthetic_motion(cfg.t_pred // 2, C, seed + 100)
    elif mode == "control":
        reference = motion
        parts = ("left_arm", "right_leg")
    known, mask, late = completion_inputs(obs, N, mode, target=target, reference=reference,
                                          parts=parts, groups=GROUPS[cfg.name])
    f64 = torch.float64
    dct = TorchDCT(N, L, dtype=f64)
    ab = cosine_alpha_bar(preset.noise_steps)
    g = torch.Generator().manual_seed(seed)
    # noise drawn in float32 (what the fixture stores), used in float64
    x_T = torch.randn((K, L, C), generator=g).to(f64)
    z = torch.randn((steps, K, L, C), generator=g).to(f64)
    kt = torch.tensor(known, dtype=f64)[None].repeat(K, 1, 1)
    y_known = dct.forward(kt)
    cond = dct.forward(torch.tensor(pad_observation(obs.astype(np.float64), N), dtype=f64)[None].repeat(K, 1, 1))
    cond_mask = torch.tensor([1.0] * (K - 1) + [0.0])       # one unconditioned sample
    comp = Completion(y_known, torch.tensor(mask, dtype=f64)[None].repeat(K, 1, 1),
                      None if late is None else torch.tensor(late, dtype=f64)[None].repeat(K, 1, 1))
    rec: dict[str, list] = {"eps": [], "x0": [], "x": [], "known": [], "unknown": [], "t": []}

    def cb(d):
        for k in ("eps", "x0", "x", "known", "unknown"):
            rec[k].append(d[k].numpy())
        rec["t"].append(d["t"])

    fn = sample_ddim if sampler == "ddim" else sample_dpmpp_2m
    radius = None
    if x0_clip is not None:
        radius = torch.tensor(clip_radius(SKELETONS[cfg.name][1], BONE_LENGTHS[cfg.name], x0_clip), dtype=f64)
    parents = SKELETONS[cfg.name][1]
    lengths = torch.tensor(observed_lengths(obs, parents), dtype=f64)[None].repeat(K, 1)
    rig = Rigid(lengths, tuple(parents)) if on_x0(spec.rigid) else None
    with torch.no_grad():
        y = fn(net, cond, cond_mask, comp, ab, steps, x_T, z, dct.dct_L, dct.idct_L, callback=cb, grid=grid,
               clip_radius=radius, rigid=rig)
    if radius is not None and rig is None:      # the clip must have acted, or the trace would not test it
        far = max(float((np.linalg.norm((dct.idct_L.numpy() @ a).reshape(K, N, -1, 3), axis=-1)
                         > radius.numpy() - 1e-9).mean()) for a in rec["x0"])
        if far == 0:
            raise RuntimeError(f"x0_clip {x0_clip} never acted in trace {sampler}-{mode}")
    final = dct.inverse(y)
    if at_end(spec.rigid):
        final = project(final, lengths, parents, keep=torch.tensor(mask, dtype=f64)[None].repeat(K, 1, 1))
    final = final.numpy()
    arrays = {"observation": obs, "x_T": x_T.numpy(), "noise": z.numpy(), "cond": cond[0].numpy(),
              "cond_mask": cond_mask.numpy(), "known_motion": known, "mask": mask,
              "eps": np.stack(rec["eps"]), "x0": np.stack(rec["x0"]), "x": np.stack(rec["x"]),
              "known": np.stack(rec["known"]), "unknown": np.stack(rec["unknown"]), "final_motion": final}
    if late is not None:
        arrays["late_mask"] = late
    if target is not None:
        arrays["target"] = target
    if reference is not None:
        arrays["reference"] = reference
    meta = {"sampler": sampler, "mode": mode, "steps": steps, "samples": K, "parts": list(parts),
            "timesteps": rec["t"], "model": "tiny.json", "late_t": comp.late_t, "grid": grid}
    if x0_clip is not None:
        meta["x0_clip"] = x0_clip
    if spec.rigid != "off":
        meta["rigid"] = spec.rigid
    write_trace(out, spec.name, meta, arrays)


def e2e_trace(out: Path, net, preset, steps: int = 6, K: int = 3, seed: int = 7, grid: str = "signal",
              mod_test: float = 0.5) -> None:
    """The CLI's path from a raw clip (world positions, moving root) to world samples, for two
    windows, with the noise and conditioning draws that src/rng.ts makes from `seed`."""
    from .data import to_model_space
    cfg = preset.dataset
    N, L, C, H = cfg.n_frames, cfg.n_pre, cfg.channels, cfg.t_his
    J = C // 3 + 1
    T, starts = 160, [0, 23]
    rel = synthetic_motion(T, C, seed=30).reshape(T, J - 1, 3)
    root = np.stack([0.6 * np.arange(T) / 50.0, 0.2 * np.sin(np.arange(T) / 20.0), 0.9 + 0.02 * np.cos(np.arange(T) / 7.0)],
                    axis=1).astype(np.float32)
    clip = np.concatenate([root[:, None], root[:, None] + rel], axis=1).astype(np.float32)       # [T, J, 3]
    W = len(starts)
    draws = ts_cond_draws(seed, W, mod_test)
    if sorted(draws) != [0, 1]:
        raise RuntimeError(f"seed {seed}: conditioning draws {draws}; pick a seed with one of each")
    f64 = torch.float64
    dct = TorchDCT(N, L, dtype=f64)
    B = W * K
    rng = TsRng(seed)                                  # src/sampler.ts seededNoise: x_T, then each step's z
    x_T = torch.tensor(rng.normals(B * L * C).reshape(B, L, C), dtype=f64)
    z = torch.tensor(np.stack([rng.normals(B * L * C).reshape(B, L, C) for _ in range(steps)]), dtype=f64)
    known, masks, conds = [], [], []
    for s0 in starts:
        obs = to_model_space(clip[s0:s0 + H]).astype(np.float64)
        kn, mk, _ = completion_inputs(obs, N)
        known.append(kn); masks.append(mk); conds.append(pad_observation(obs, N))
    rep = lambda a: torch.tensor(np.stack(a), dtype=f64).repeat_interleave(K, 0)
    comp = Completion(dct.forward(rep(known)), rep(masks))
    cond = dct.forward(rep(conds))
    cond_mask = torch.tensor(draws, dtype=f64).repeat_interleave(K, 0)
    ab = cosine_alpha_bar(preset.noise_steps)
    with torch.no_grad():
        y = sample_ddim(net, cond, cond_mask, comp, ab, steps, x_T, z, dct.dct_L, dct.idct_L, grid=grid)
    motion = dct.inverse(y).numpy().reshape(W, K, N, J - 1, 3)
    world = np.empty((W, K, N, J, 3))
    for w, s0 in enumerate(starts):
        r = clip[s0 + H - 1, 0].astype(np.float64)
        world[w, :, :, 0] = r
        world[w, :, :, 1:] = r + motion[w]
    write_trace(out, "e2e-cli", {"starts": starts, "seed": seed, "steps": steps, "samples": K, "grid": grid,
                            "sampler": "ddim", "mod_test": mod_test, "cond_used": draws, "model": "tiny.json"},
                {"clip": clip, "world_samples": world})


def write_fixtures(out: Path = OUT) -> None:
    """Write every fixture into `out` (tests/fixtures by default)."""
    out.mkdir(parents=True, exist_ok=True)
    preset = get_preset("tiny-test")
    dct = {}
    for name, (N, L) in {"h36m": (125, 20), "humaneva": (75, 10)}.items():
        D, Di = dct_matrix(N), idct_matrix(N)
        dct[name] = {"N": N, "L": L, "dct_L": D[:L].tolist(), "idct_L": Di[:, :L].tolist()}
    (out / "dct.json").write_text(json.dumps(dct))
    ab = cosine_alpha_bar(1000)
    grids = {str(s): {"timesteps": ddim_timesteps(s)[0].tolist(), "prev": ddim_timesteps(s)[1].tolist()}
             for s in (100, 50, 20, 10, 5)}
    # the non-uniform grids by kind and step count (the TS timeGrid must build the same ones)
    other = {kind: {str(s): dict(zip(("timesteps", "prev"), (a.tolist() for a in time_grid(s, 1000, kind))))
                    for s in (1, 2, 5, 6, 8, 10, 12, 15, 20, 100, 500, 990)} for kind in ("linear", "quadratic", "signal")}
    (out / "schedule.json").write_text(json.dumps({"alpha_bar": ab.tolist(), "grids": grids, "other_grids": other}))
    net = randomize_(TransLinear(preset.model, preset.dataset.n_pre, preset.dataset.channels), seed=7, std=0.04)
    onnx_path = out / "tiny.onnx"
    export_onnx(net, preset, onnx_path)
    man = manifest_for(preset, onnx_path, count_parameters(net),
                       {"preset": "tiny-test", "note": "random weights, for tests only"}, [])
    man["id"] = "tiny"
    (out / "tiny.json").write_text(json.dumps(man, indent=1) + "\n")
    ort_net = OrtNet(onnx_path, threads=1)
    for spec in TRACES:
        run_trace(out, ort_net, preset, spec)
    e2e_trace(out, ort_net, preset)
    (out / "traces" / "index.json").write_text(json.dumps([t.name for t in TRACES], indent=1) + "\n")


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(description="Regenerate the test fixtures (never edit them by hand).")
    ap.add_argument("--out", type=Path, default=OUT, help="folder to write (default: tests/fixtures)")
    args = ap.parse_args(argv)
    write_fixtures(args.out)
    print(f"wrote fixtures to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
