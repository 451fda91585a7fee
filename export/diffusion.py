"""Cosine schedule, DCT, and DDIM with DCT-completion (HumanMAC, Algorithm 2).

Pure functions on numpy/torch arrays. All randomness comes in from outside
(`x_T`, `known_noise`) so the TypeScript port can replay a run exactly.

Shapes: spectra are [B, L, C]; motions [B, N, C]; masks [B, N, C] (1 = known).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import torch

# ---------------------------------------------------------------- schedule --


def cosine_alpha_bar(T: int = 1000, s: float = 0.008) -> np.ndarray:
    """alpha_bar indexed 0..T-1 (float64), as the reference computes it."""
    x = np.linspace(0, T, T + 1, dtype=np.float64)
    ab = np.cos(((x / T) + s) / (1 + s) * math.pi * 0.5) ** 2
    ab = ab / ab[0]
    beta = np.clip(1 - ab[1:] / ab[:-1], 0, 0.999)
    return np.cumprod(1 - beta)


GRIDS = ("uniform", "quadratic", "linear", "signal")


def time_grid(steps: int, T: int = 1000, kind: str = "uniform",
              alpha_bar: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps, previous timesteps), increasing; a step goes t[i] -> prev[i].

    uniform: the reference's DDIM grid (steps must divide T; it starts at
    t = T - T/S + 1, e.g. 901 for 10 steps, and spends its last step on 1 -> 0).
    linear: evenly spaced from 0 to the top step 991 ("trailing" spacing: a
    10-step grid runs 991 -> 892 -> ... -> 99 -> 0). quadratic: t grows
    as (k/S)^2 from 0 to the reference's top step 991 (denser at low noise; t=999,
    where alpha_bar = 2.4e-9, would amplify float32 errors 20000-fold in x0). signal: equal
    steps in sqrt(alpha_bar) from 1 down to sqrt(alpha_bar[991]) (denser at high noise: 8 steps
    run 991 -> 912 -> 831 -> ... -> 313 -> 0). (A grid uniform in log-SNR
    was tried and dropped: the clipped cosine schedule's alpha_bar[999] is so
    small that it spends most steps at t > 940.)"""
    if kind == "uniform":
        return ddim_timesteps(steps, T)
    if "," in kind:
        return explicit_grid(kind, steps, T)
    top = round(0.991 * T)
    if not 0 < steps < top:
        raise ValueError(f"steps must be in 1..{top - 1}, got {steps}")
    k = np.arange(steps + 1) / steps
    if kind == "quadratic":
        p = k ** 2 * top
    elif kind == "linear":
        p = k * top
    elif kind == "signal":
        # equal steps in sqrt(alpha_bar), the weight of x0 in x_t: from 1 at t = 0 to
        # sqrt(alpha_bar[top]); each point is the timestep whose sqrt(alpha_bar) is nearest
        ab = cosine_alpha_bar(T) if alpha_bar is None else np.asarray(alpha_bar, dtype=np.float64)
        sab = np.sqrt(ab[: top + 1])
        levels = 1 - k * (1 - sab[top])
        p = np.array([np.argmin(np.abs(sab - v)) for v in levels], dtype=np.float64)
    else:
        raise ValueError(f"unknown time grid {kind!r}; valid: {', '.join(GRIDS)}")
    pts = np.round(p).astype(np.int64)
    pts[0], pts[-1] = 0, top
    for i in range(1, len(pts) - 1):                           # strictly increasing
        pts[i] = max(pts[i], pts[i - 1] + 1)
    for i in range(len(pts) - 2, 0, -1):
        pts[i] = min(pts[i], pts[i + 1] - 1)
    return pts[1:].copy(), pts[:-1].copy()


def explicit_grid(points: str, steps: int, T: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """A grid given as its points, "0,658,991" (the time_grid kind of a distilled stage's student, whose
    grid need not be one of GRIDS): strictly increasing integers from 0 to at most T - 1, steps + 1 of them."""
    try:
        pts = np.array([int(v) for v in points.split(",")], dtype=np.int64)
    except ValueError:
        raise ValueError(f"a grid of points is comma-separated integers, got {points!r}") from None
    if len(pts) != steps + 1 or pts[0] != 0 or pts[-1] > T - 1 or (np.diff(pts) <= 0).any():
        raise ValueError(f"the grid {points!r} is not {steps + 1} strictly increasing points from 0 to at most {T - 1}")
    return pts[1:].copy(), pts[:-1].copy()


def ddim_timesteps(steps: int, T: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps, previous timesteps) in increasing order, e.g. 100 ->
    [1, 11, ..., 991] and [0, 1, 11, ..., 981]."""
    if steps <= 0 or steps >= T or T % steps:
        raise ValueError(f"steps must divide {T} and be less than it, got {steps}")
    c = T // steps
    seq = np.arange(0, T, c) + 1
    prev = np.concatenate([[0], seq[:-1]])
    return seq.astype(np.int64), prev.astype(np.int64)


# --------------------------------------------------------------------- DCT --


def dct_matrix(N: int) -> np.ndarray:
    """Orthonormal DCT-II: D[k, i] = w_k cos(pi (i + 1/2) k / N)."""
    k = np.arange(N)[:, None]
    i = np.arange(N)[None, :]
    w = np.where(k == 0, math.sqrt(1.0 / N), math.sqrt(2.0 / N))
    return w * np.cos(math.pi * (i + 0.5) * k / N)


def idct_matrix(N: int) -> np.ndarray:
    return np.linalg.inv(dct_matrix(N))


def pad_observation(obs: np.ndarray, n_frames: int) -> np.ndarray:
    """[..., H, C] -> [..., N, C], the last observed frame repeated."""
    H = obs.shape[-2]
    last = np.repeat(obs[..., H - 1:H, :], n_frames - H, axis=-2)
    return np.concatenate([obs, last], axis=-2)


# ------------------------------------------------------------------- masks --

GROUP_ORDER = ("right_leg", "left_leg", "torso", "left_arm", "right_arm")


def completion_inputs(obs: np.ndarray, n_frames: int, mode: str = "predict",
                      target: Optional[np.ndarray] = None,
                      reference: Optional[np.ndarray] = None,
                      parts: tuple[str, ...] = (), groups: Optional[dict] = None,
                      ) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
    """The known motion [N, C], its mask [N, C] and (switch only) the late mask.

    - predict: the observation padded by its last frame; mask 1 on frames < H.
    - switch: frames N-M.. hold `target` [M, C]; the frames between the last
      observed pose and the target's first are linearly interpolated (masked out,
      they only keep the truncated spectrum smooth). The late mask (used in the
      last 20 steps) is the observation mask alone.
    - control: the controlled joints' channels follow `reference` [N, C] on every
      frame (mask 1 there); the other channels are the padded observation.
    """
    H, C = obs.shape
    N = n_frames
    known = pad_observation(obs, N).astype(np.float64)
    mask = np.zeros((N, C), np.float64)
    mask[:H] = 1.0
    late = None
    if mode == "predict":
        pass
    elif mode == "switch":
        if target is None or target.ndim != 2 or target.shape[1] != C or not 0 < target.shape[0] <= N - H:
            raise ValueError(f"switch needs a target [M, {C}] with 0 < M <= {N - H}")
        M = target.shape[0]
        gap = N - M - H
        a = obs[H - 1][None]
        b = target[0][None]
        w = (np.arange(1, gap + 1, dtype=np.float64) / (gap + 1))[:, None]
        known[H:N - M] = a * (1 - w) + b * w
        known[N - M:] = target
        late = mask.copy()
        mask[N - M:] = 1.0
    elif mode == "control":
        if reference is None or reference.shape != (N, C):
            raise ValueError(f"control needs a reference motion [{N}, {C}]")
        if not parts:
            raise ValueError("control needs at least one body part")
        for p in parts:
            if groups is None or p not in groups:
                raise ValueError(f"unknown body part {p!r}")
            for j in groups[p]:
                known[:, 3 * j:3 * j + 3] = reference[:, 3 * j:3 * j + 3]
                mask[:, 3 * j:3 * j + 3] = 1.0
        known[:H] = obs
    else:
        raise ValueError(f"unknown mode {mode!r}; valid: predict, switch, control")
    return known, mask, late


# ----------------------------------------------------------------- sampler --

NoiseModel = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


@dataclass
class Completion:
    """What DCT-completion imposes: y_known [B, L, C] (spectrum of the known
    motion), mask [B, N, C], and an optional mask used from step t <= late_t on.

    The reference drops the switch target's mask in the last 20 of 100 DDIM
    steps, i.e. for t <= 191; `late_t` = 200 says the same for any step count
    (with 10 steps: the last 2)."""
    y_known: torch.Tensor
    mask: torch.Tensor
    late_mask: Optional[torch.Tensor] = None
    late_t: int = 200

    def mask_at(self, t: int) -> torch.Tensor:
        return self.mask if (self.late_mask is None or t > self.late_t) else self.late_mask


def clip_radius(parents: list[int], bone_lengths: list[float], margin: float) -> np.ndarray:
    """Per non-root joint: margin x the length of its bone chain to the root, the farthest
    a rigid skeleton can put it from the root (metres) -- the radius for `clip_x0`."""
    chain = [0.0] * len(parents)
    for j in range(1, len(parents)):
        if not 0 <= parents[j] < j:
            raise ValueError(f"parents must list each joint after its parent; joint {j} has parent {parents[j]}")
        chain[j] = chain[parents[j]] + float(bone_lengths[j])
    return margin * np.array(chain[1:], dtype=np.float64)


def clip_x0(x0: torch.Tensor, radius: torch.Tensor, dct_L: torch.Tensor, idct_L: torch.Tensor) -> torch.Tensor:
    """Pose-space x0 clipping (our addition, not in the reference): in the motion of the
    x0 estimate [B, L, C], every joint farther from the root than radius[j] (metres,
    one per non-root joint) is pulled back along its direction to radius[j]; returns
    the clipped spectrum. A joint inside its radius is left as it is."""
    B, L, C = x0.shape
    pose = (idct_L @ x0).reshape(B, -1, C // 3, 3)                              # [B, N, J, 3]
    dist = pose.norm(dim=-1, keepdim=True)
    scale = torch.clamp(radius.to(x0.dtype)[None, None, :, None] / dist.clamp_min(1e-12), max=1.0)
    return dct_L @ (pose * scale).reshape(B, -1, C)


def x0_transform(clip_radius: Optional[torch.Tensor], rigid, dct_L: torch.Tensor, idct_L: torch.Tensor
                 ) -> Optional[Callable[[torch.Tensor], torch.Tensor]]:
    """What a sampler does to each x0 estimate: the rigid projection, else the clip, else nothing."""
    if rigid is not None:
        return lambda x0: rigid.x0(x0, dct_L, idct_L)
    if clip_radius is not None:
        return lambda x0: clip_x0(x0, clip_radius, dct_L, idct_L)
    return None


def ddim_step(x: torch.Tensor, eps: torch.Tensor, ab_t: float, ab_prev: float,
              clip: Optional[Callable[[torch.Tensor], torch.Tensor]] = None
              ) -> tuple[torch.Tensor, torch.Tensor]:
    """One DDIM step with eta = 0: returns (x_{t_prev}, x0 estimate). With `clip`, the
    x0 estimate is clipped and eps re-derived from it, so the step stays on the DDIM path
    of the clipped estimate."""
    x0 = (x - math.sqrt(1 - ab_t) * eps) / math.sqrt(ab_t)                    # Eq. 4
    if clip is not None:
        x0 = clip(x0)
        eps = (x - math.sqrt(ab_t) * x0) / math.sqrt(1 - ab_t)
    return math.sqrt(ab_prev) * x0 + math.sqrt(1 - ab_prev) * eps, x0


def complete(y: torch.Tensor, comp: Completion, mask: torch.Tensor, ab_prev: float,
             z: torch.Tensor, dct_L: torch.Tensor, idct_L: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """DCT-completion at t_prev: (merged spectrum, known motion, unknown motion)."""
    known = idct_L @ (math.sqrt(ab_prev) * comp.y_known + math.sqrt(1 - ab_prev) * z)   # Eq. 5
    unknown = idct_L @ y                                                                # Eq. 6
    merged = mask * known + (1 - mask) * unknown                                         # Eq. 7
    return dct_L @ merged, known, unknown


def sample_ddim(net: NoiseModel, cond: torch.Tensor, cond_mask: torch.Tensor,
                comp: Optional[Completion], alpha_bar: np.ndarray, steps: int,
                x_T: torch.Tensor, known_noise: torch.Tensor,
                dct_L: torch.Tensor, idct_L: torch.Tensor,
                callback: Optional[Callable[[dict], None]] = None, grid: str = "uniform",
                clip_radius: Optional[torch.Tensor] = None, rigid=None) -> torch.Tensor:
    """DDIM (eta 0) with DCT-completion after every step; returns the final
    spectrum [B, L, C]. `known_noise` is [steps, B, L, C], used in step order.
    `clip_radius` [J] turns on pose-space x0 clipping (`clip_x0`); `rigid` (rigid.Rigid)
    projects every x0 estimate onto the observed skeleton instead (a rigid skeleton is
    within reach by construction, so it replaces the clip)."""
    clip = x0_transform(clip_radius, rigid, dct_L, idct_L)
    seq, prev = time_grid(steps, len(alpha_bar), grid, alpha_bar)
    x = x_T
    B = x.shape[0]
    for n, i in enumerate(reversed(range(steps))):
        t, tp = int(seq[i]), int(prev[i])
        ab_t, ab_prev = float(alpha_bar[t]), float(alpha_bar[tp])
        eps = net(x, torch.full((B,), t, dtype=torch.long), cond, cond_mask)
        x, x0 = ddim_step(x, eps, ab_t, ab_prev, clip)
        known = unknown = None
        if comp is not None:
            mask = comp.mask_at(t)
            x, known, unknown = complete(x, comp, mask, ab_prev, known_noise[n], dct_L, idct_L)
        if callback is not None:
            callback({"step": n, "t": t, "t_prev": tp, "x": x, "x0": x0, "eps": eps,
                      "known": known, "unknown": unknown})
    return x


class TorchDCT:
    """The DCT matrices of one dataset as float32 tensors."""

    def __init__(self, n_frames: int, n_pre: int, dtype: torch.dtype = torch.float32):
        D = dct_matrix(n_frames)
        Di = idct_matrix(n_frames)
        self.N, self.L = n_frames, n_pre
        self.dct_L = torch.tensor(D[:n_pre], dtype=dtype)
        self.idct_L = torch.tensor(Di[:, :n_pre], dtype=dtype)

    def forward(self, x: torch.Tensor) -> torch.Tensor:     # [B, N, C] -> [B, L, C]
        return self.dct_L @ x

    def inverse(self, y: torch.Tensor) -> torch.Tensor:     # [B, L, C] -> [B, N, C]
        return self.idct_L @ y


def q_sample(x0: torch.Tensor, t: torch.Tensor, alpha_bar: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
    ab = alpha_bar[t][:, None, None]
    return ab.sqrt() * x0 + (1 - ab).sqrt() * eps
