"""DPM-Solver++(2M) (Lu et al. 2022), data-prediction multistep form, with
DCT-completion. The known part is imposed on each step's x0 estimate (clean
known motion) and on the sample (known motion noised to t_prev), so fewer steps
keep the observation exact.

Same time grid and calling convention as `diffusion.sample_ddim`.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np
import torch

from .diffusion import Completion, complete, time_grid, x0_transform


def _impose_x0(x0: torch.Tensor, comp: Completion, mask: torch.Tensor,
               dct_L: torch.Tensor, idct_L: torch.Tensor) -> torch.Tensor:
    known = idct_L @ comp.y_known
    return dct_L @ (mask * known + (1 - mask) * (idct_L @ x0))


def sample_dpmpp_2m(net, cond: torch.Tensor, cond_mask: torch.Tensor, comp: Optional[Completion],
                    alpha_bar: np.ndarray, steps: int, x_T: torch.Tensor, known_noise: torch.Tensor,
                    dct_L: torch.Tensor, idct_L: torch.Tensor,
                    callback: Optional[Callable[[dict], None]] = None, grid: str = "uniform",
                    clip_radius: Optional[torch.Tensor] = None, rigid=None) -> torch.Tensor:
    transform = x0_transform(clip_radius, rigid, dct_L, idct_L)
    seq, prev = time_grid(steps, len(alpha_bar), grid, alpha_bar)
    x = x_T
    B = x.shape[0]
    x0_prev: Optional[torch.Tensor] = None
    h_prev: Optional[float] = None
    mask_prev = None
    for n, i in enumerate(reversed(range(steps))):
        t, tp = int(seq[i]), int(prev[i])
        a_s, s_s = math.sqrt(alpha_bar[t]), math.sqrt(1 - alpha_bar[t])
        a_t, s_t = math.sqrt(alpha_bar[tp]), math.sqrt(1 - alpha_bar[tp])
        eps = net(x, torch.full((B,), t, dtype=torch.long), cond, cond_mask)
        x0 = (x - s_s * eps) / a_s
        if transform is not None:
            x0 = transform(x0)
        mask = None
        if comp is not None:
            mask = comp.mask_at(t)
            x0 = _impose_x0(x0, comp, mask, dct_L, idct_L)
        h = math.log(a_t / s_t) - math.log(a_s / s_s)
        last = n == steps - 1
        # first order (= DDIM) at the start, on the last step of short runs, and
        # where the mask changes (switch: the x0 history belongs to another problem)
        if x0_prev is None or (last and steps < 15) or (mask is not mask_prev):
            D = x0
        else:
            r = h_prev / h
            D = (1 + 1 / (2 * r)) * x0 - (1 / (2 * r)) * x0_prev
        x = (s_t / s_s) * x - a_t * math.expm1(-h) * D
        x0_prev, h_prev, mask_prev = x0, h, mask
        known = unknown = None
        if comp is not None:
            x, known, unknown = complete(x, comp, mask, float(alpha_bar[tp]), known_noise[n], dct_L, idct_L)
        if callback is not None:
            callback({"step": n, "t": t, "t_prev": tp, "x": x, "x0": x0, "eps": eps,
                      "known": known, "unknown": unknown})
    return x
