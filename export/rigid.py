"""Rigid skeletons (ours, not in the reference): every bone of a sample keeps the length
it has in the observed skeleton.

HumanMAC diffuses joint positions, so nothing in the model holds a bone's length:
measured on the shipped H36M net, predicted bones are 3-6 % off their observed length at
the median, single frames up to 55-87 %, and more on retargeted BVH. `project` keeps each
bone's direction, takes its length from the observation and rebuilds the pose by forward
kinematics from the root. It can act on the final samples ("end"), on every step's x0
estimate ("x0": the DDIM / DPM-Solver++ step then follows the projected estimate), or on
both; "off" is the paper's protocol. Port: src/rigid.ts.

Model space: joints 1..J-1 relative to the root, which sits at the origin; C = 3 (J - 1).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

MODES = ("off", "end", "x0", "both")


def at_end(mode: str) -> bool:
    return mode in ("end", "both")


def on_x0(mode: str) -> bool:
    return mode in ("x0", "both")


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown rigid mode {mode!r}; valid: {', '.join(MODES)}")
    return mode


def _joints(x, J: int):
    """[..., C] model space -> [..., J, 3] with the root (zeros) at index 0."""
    p = x.reshape(*x.shape[:-1], J - 1, 3)
    if isinstance(p, torch.Tensor):
        return torch.cat([torch.zeros_like(p[..., :1, :]), p], dim=-2)
    return np.concatenate([np.zeros_like(p[..., :1, :]), p], axis=-2)


def observed_lengths(obs: np.ndarray, parents: Sequence[int]) -> np.ndarray:
    """Bone lengths [..., J] (index 0: 0) of observed frames [..., H, C]: each bone's mean
    length over the frames."""
    J = len(parents)
    p = _joints(np.asarray(obs, dtype=np.float64), J)
    out = np.zeros(p.shape[:-3] + (J,))
    for j in range(1, J):
        out[..., j] = np.linalg.norm(p[..., j, :] - p[..., parents[j], :], axis=-1).mean(axis=-1)
    return out


def project(motion, lengths, parents: Sequence[int], keep=None):
    """Poses [B, F, C] (torch or numpy) with bones of `lengths` [B, J]: each bone keeps its
    direction (a zero-length bone points up, +z) and the pose is rebuilt from the root.
    `keep` [B, F, C] (a completion mask): a joint whose channels are 1 there stays where it is
    (the observation, a held body part, a switch target), and its children are placed from it."""
    J = len(parents)
    torch_in = isinstance(motion, torch.Tensor)
    p = _joints(motion, J)
    lib = torch if torch_in else np
    lengths = lengths.to(p.dtype) if torch_in else np.asarray(lengths, dtype=p.dtype)
    out = [p[..., 0, :]]
    for j in range(1, J):
        d = p[..., j, :] - p[..., parents[j], :]
        n = lib.linalg.norm(d, axis=-1, keepdims=True) if not torch_in else d.norm(dim=-1, keepdim=True)
        up = lib.zeros_like(d)
        up[..., 2] = 1.0
        unit = lib.where(n > 1e-12, d / (n + (n <= 1e-12)), up)
        q = out[parents[j]] + lengths[:, None, j, None] * unit
        if keep is not None:
            k = keep[..., 3 * (j - 1), None] == 1
            q = torch.where(k, p[..., j, :], q) if torch_in else np.where(k, p[..., j, :], q)
        out.append(q)
    q = (torch.stack(out[1:], dim=-2) if torch_in else np.stack(out[1:], axis=-2))
    return q.reshape(motion.shape)


@dataclass
class Rigid:
    """What a sampler needs to project x0 estimates: lengths [B, J] (one row per sample) and parents."""
    lengths: torch.Tensor
    parents: tuple[int, ...]

    def x0(self, x0: torch.Tensor, dct_L: torch.Tensor, idct_L: torch.Tensor) -> torch.Tensor:
        """The x0 estimate [B, L, C] projected in pose space, back as a spectrum (DCT-truncated)."""
        return dct_L @ project(idct_L @ x0, self.lengths, self.parents)


def deviations(motion: np.ndarray, lengths: np.ndarray, parents: Sequence[int]) -> np.ndarray:
    """Relative bone-length deviations |l - l_obs| / l_obs, [..., F, J - 1], of poses [..., F, C]
    against lengths [..., J] (the leading axes of the poses without F; bones of observed length 0 give NaN)."""
    J = len(parents)
    p = _joints(np.asarray(motion, dtype=np.float64), J)
    ref = np.asarray(lengths, dtype=np.float64)
    out = np.empty(p.shape[:-2] + (J - 1,))
    for j in range(1, J):
        lj = np.linalg.norm(p[..., j, :] - p[..., parents[j], :], axis=-1)
        r = ref[..., j][..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            out[..., j - 1] = np.where(r > 0, np.abs(lj - r) / np.where(r > 0, r, 1.0), np.nan)
    return out


class DeviationHistogram:
    """Median and 99th percentile of many bone deviations without holding them: a histogram
    of 0.001 % bins up to 200 %, the rest counted as over."""
    BINS = 200_000
    TOP = 2.0

    def __init__(self):
        self.counts = np.zeros(self.BINS + 1, dtype=np.int64)

    def add(self, dev: np.ndarray) -> None:
        d = dev[np.isfinite(dev)].ravel()
        idx = np.minimum((d / self.TOP * self.BINS).astype(np.int64), self.BINS)
        self.counts += np.bincount(idx, minlength=self.BINS + 1)

    def quantile(self, q: float) -> float:
        total = int(self.counts.sum())
        if total == 0:
            return float("nan")
        k = int(np.searchsorted(np.cumsum(self.counts), q * total, side="left"))
        return (k + 0.5) * self.TOP / self.BINS
