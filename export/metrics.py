"""The paper's metrics. Distances are the L2 norm over a frame's whole C-vector."""
from __future__ import annotations

import numpy as np


def apd(pred: np.ndarray) -> float:
    """pred [K, F, C]: mean pairwise L2 distance between the flattened samples."""
    K = pred.shape[0]
    if K < 2:
        return 0.0
    flat = pred.reshape(K, -1).astype(np.float64)
    sq = (flat ** 2).sum(1)
    d = np.sqrt(np.maximum(sq[:, None] + sq[None] - 2 * flat @ flat.T, 0))
    return float(d.sum() / (K * (K - 1)))


def ade_fde(pred: np.ndarray, gt: np.ndarray) -> tuple[float, float]:
    """pred [K, F, C], gt [F, C]: (min over samples of the mean over frames of the
    per-frame distance, min over samples of the distance at the last frame)."""
    dist = np.linalg.norm(pred.astype(np.float64) - gt[None].astype(np.float64), axis=2)  # [K, F]
    return float(dist.mean(1).min()), float(dist[:, -1].min())


def mm_ade_fde(pred: np.ndarray, mm: np.ndarray) -> tuple[float, float]:
    """The same against each multimodal future mm [M, F, C], averaged over them."""
    p = pred.astype(np.float64).transpose(1, 0, 2)                  # [F, K, C]
    g = mm.astype(np.float64).transpose(1, 0, 2)                    # [F, M, C]
    # |g - p|^2 = |g|^2 + |p|^2 - 2 g.p, one batched matrix product per frame instead of an
    # [M, K, F, C] difference (the full H36M set: 20 min of scoring -> about 1)
    sq = (g ** 2).sum(2)[:, :, None] + (p ** 2).sum(2)[:, None, :] - 2 * (g @ p.transpose(0, 2, 1))
    dist = np.sqrt(np.maximum(sq, 0)).transpose(1, 2, 0)            # [M, K, F]
    return float(dist.mean(2).min(1).mean()), float(dist[:, :, -1].min(1).mean())


def window_metrics(pred: np.ndarray, gt: np.ndarray, mm: np.ndarray) -> np.ndarray:
    a, f = ade_fde(pred, gt)
    ma, mf = mm_ade_fde(pred, mm)
    return np.array([apd(pred), a, f, ma, mf])


NAMES = ("APD", "ADE", "FDE", "MMADE", "MMFDE")


def summarize(rows: list[np.ndarray]) -> dict[str, float]:
    m = np.mean(np.stack(rows), axis=0)
    return {k: round(float(v), 4) for k, v in zip(NAMES, m)}
