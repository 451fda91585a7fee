"""Pose-space x0 clipping (export/diffusion.py clip_radius, clip_x0): ours, off in the reference."""
import numpy as np
import pytest
import torch

from export.data import BONE_LENGTHS, SKELETONS
from export.diffusion import TorchDCT, clip_radius, clip_x0, ddim_step


def test_radius_is_margin_times_bone_chain():
    r = clip_radius([-1, 0, 1, 2, 0, 4], [0, 0.1, 0.4, 0.4, 0.2, 0.3], 1.5)
    assert np.allclose(r, [0.15, 0.75, 1.35, 0.3, 0.75])
    with pytest.raises(ValueError, match="joint 1 has parent 2"):
        clip_radius([-1, 2, 0], [0, 1, 1], 1.0)
    # H36M: a wrist is at most shoulder chain + arm away
    h = clip_radius(SKELETONS["h36m"][1], BONE_LENGTHS["h36m"], 1.0)
    assert h.shape == (16,) and 1.1 < h.max() < 1.2


def test_clip_pulls_far_joints_back_along_their_direction():
    N, L, C = 30, 30, 6                       # all coefficients: the DCT round trip is exact
    dct = TorchDCT(N, L, dtype=torch.float64)
    pose = torch.zeros(1, N, C, dtype=torch.float64)
    pose[0, :, 0:3] = torch.tensor([0.3, 0.4, 0.0], dtype=torch.float64)      # 0.5 m: inside 1 m
    pose[0, :, 3:6] = torch.tensor([0.1, 0.0, 0.2], dtype=torch.float64)
    pose[0, 7, 3:6] = torch.tensor([3.0, 0.0, 4.0], dtype=torch.float64)       # 5 m in frame 7
    y = clip_x0(dct.forward(pose), torch.tensor([1.0, 2.0], dtype=torch.float64), dct.dct_L, dct.idct_L)
    back = dct.inverse(y)[0]
    assert torch.allclose(back[7, 3:6], torch.tensor([1.2, 0.0, 1.6], dtype=torch.float64))
    mask = torch.ones(N, C, dtype=torch.bool)
    mask[7, 3:6] = False
    assert torch.allclose(back[mask], pose[0][mask])


def test_ddim_step_with_clip_follows_the_clipped_estimate():
    torch.manual_seed(0)
    N, L, C = 125, 20, 48
    dct = TorchDCT(N, L, dtype=torch.float64)
    x = torch.randn(3, L, C, dtype=torch.float64)
    eps = torch.randn(3, L, C, dtype=torch.float64) * 0.5
    radius = torch.tensor(clip_radius(SKELETONS["h36m"][1], BONE_LENGTHS["h36m"], 1.15), dtype=torch.float64)
    ab_t, ab_prev = 0.0125 ** 2, 0.3
    clip = lambda x0: clip_x0(x0, radius, dct.dct_L, dct.idct_L)
    x_free, x0_free = ddim_step(x, eps, ab_t, ab_prev)
    x_clip, x0_clip = ddim_step(x, eps, ab_t, ab_prev, clip)
    dist = lambda y: (dct.idct_L @ y).reshape(3, N, 16, 3).norm(dim=-1)
    # at t = 991 the raw estimate is ~1000x out of reach; clipped in pose space and projected back
    # to the L = 20 coefficients (which smooths, so some overshoot stays), it is within 1.5x
    assert (dist(x0_free) / radius).max() > 100
    assert (dist(x0_clip) / radius).max() < 1.5
    # the step is DDIM's for the clipped estimate: x_prev = sqrt(ab_prev) x0 + sqrt(1 - ab_prev) eps'
    eps2 = (x - ab_t ** 0.5 * x0_clip) / (1 - ab_t) ** 0.5
    assert torch.allclose(x_clip, ab_prev ** 0.5 * x0_clip + (1 - ab_prev) ** 0.5 * eps2)
    assert not torch.allclose(x_clip, x_free)
