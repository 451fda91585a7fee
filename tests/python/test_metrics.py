"""APD / ADE / FDE / MMADE / MMFDE against hand-worked examples."""
from __future__ import annotations

import math

import numpy as np
import pytest

from export.metrics import NAMES, ade_fde, apd, mm_ade_fde, summarize, window_metrics

# K = 2 samples of F = 2 frames with C = 3 values; ground truth all zeros.
#   P0 frames: [3,4,0] (|.| = 5), [0,0,0] (0)   -> mean 2.5, last 0
#   P1 frames: [0,0,1] (1),       [0,3,0] (3)   -> mean 2.0, last 3
P = np.array([[[3, 4, 0], [0, 0, 0]],
              [[0, 0, 1], [0, 3, 0]]], dtype=np.float32)
GT = np.zeros((2, 3), np.float32)
# A second multimodal future: frames [0,0,0], [0,3,4].
#   P0 vs it: [3,4,0] -> 5, [0,-3,-4] -> 5   -> mean 5.0, last 5
#   P1 vs it: [0,0,1] -> 1, [0,0,-4]  -> 4   -> mean 2.5, last 4
GT2 = np.array([[0, 0, 0], [0, 3, 4]], dtype=np.float32)


def test_ade_fde_hand_example():
    ade, fde = ade_fde(P, GT)
    assert ade == pytest.approx(2.0)     # min(2.5, 2.0): sample P1
    assert fde == pytest.approx(0.0)     # min(0, 3): sample P0 (minimised separately)


def test_mm_ade_fde_hand_example():
    mm = np.stack([GT, GT2])
    mmade, mmfde = mm_ade_fde(P, mm)
    # against GT: min ADE 2.0, min FDE 0; against GT2: min ADE 2.5, min FDE 4
    assert mmade == pytest.approx((2.0 + 2.5) / 2)    # 2.25
    assert mmfde == pytest.approx((0.0 + 4.0) / 2)    # 2.0
    # a single multimodal future equal to the GT gives ADE / FDE back
    assert mm_ade_fde(P, GT[None]) == pytest.approx(ade_fde(P, GT))


def test_apd_hand_example():
    # K = 3: Q0 = P0, Q1 = P1, Q2 = zeros (flattened 6-vectors)
    #   |Q0 - Q1| = |[3,4,-1, 0,-3,0]| = sqrt(9+16+1+9) = sqrt(35)
    #   |Q0 - Q2| = |[3,4,0,0,0,0]|    = 5
    #   |Q1 - Q2| = |[0,0,1,0,3,0]|    = sqrt(10)
    # mean over the 3 pairs (= over the 6 ordered pairs i != j)
    Q = np.concatenate([P, np.zeros((1, 2, 3), np.float32)])
    assert apd(Q) == pytest.approx((math.sqrt(35) + 5 + math.sqrt(10)) / 3, rel=1e-9)
    assert apd(P) == pytest.approx(math.sqrt(35), rel=1e-9)
    assert apd(P[:1]) == 0.0


def test_window_metrics_order_and_values():
    row = window_metrics(P, GT, np.stack([GT, GT2]))
    assert NAMES == ("APD", "ADE", "FDE", "MMADE", "MMFDE")
    np.testing.assert_allclose(row, [math.sqrt(35), 2.0, 0.0, 2.25, 2.0], rtol=1e-9, atol=1e-12)


def test_summarize_averages_windows_and_rounds():
    out = summarize([np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([2.0, 3.0, 4.0, 5.0, 6.00002])])
    assert out == {"APD": 1.5, "ADE": 2.5, "FDE": 3.5, "MMADE": 4.5, "MMFDE": 5.5}


def test_distance_is_l2_over_whole_pose_not_per_joint_average():
    # C = 6 = two joints. Frame error [3,0,0 | 4,0,0]:
    #   L2 over the 6 values = sqrt(9 + 16) = 5
    #   mean of per-joint norms would be (3 + 4) / 2 = 3.5
    pred = np.array([[[3, 0, 0, 4, 0, 0]]], dtype=np.float32)   # K=1, F=1, C=6
    gt = np.zeros((1, 6), np.float32)
    assert ade_fde(pred, gt) == pytest.approx((5.0, 5.0))
    assert mm_ade_fde(pred, gt[None]) == pytest.approx((5.0, 5.0))
    # APD: L2 over the flattened [F*C] sample, not a per-frame or per-joint mean
    two = np.array([[[3, 0, 0, 0, 0, 0], [0, 0, 0, 4, 0, 0]],
                    [[0] * 6, [0] * 6]], dtype=np.float32)      # K=2, F=2, C=6
    assert apd(two) == pytest.approx(5.0)                       # not (3+4)/2


def test_metrics_match_direct_computation_on_random_inputs():
    rng = np.random.default_rng(0)
    pred = rng.normal(size=(5, 10, 48)).astype(np.float32)
    gt = rng.normal(size=(10, 48)).astype(np.float32)
    d = np.linalg.norm(pred.astype(np.float64) - gt, axis=2)
    a, f = ade_fde(pred, gt)
    assert a == pytest.approx(d.mean(1).min(), rel=1e-12)
    assert f == pytest.approx(d[:, -1].min(), rel=1e-12)
    flat = pred.reshape(5, -1).astype(np.float64)
    pair = [np.linalg.norm(flat[i] - flat[j]) for i in range(5) for j in range(5) if i != j]
    assert apd(pred) == pytest.approx(np.mean(pair), rel=1e-7)   # Gram-matrix form: ~1e-9 rounding


def test_mm_ade_fde_equals_the_direct_definition():
    """The batched |g|^2 + |p|^2 - 2 g.p form gives the per-frame L2 distances of the definition."""
    from export.metrics import mm_ade_fde
    rng = np.random.default_rng(4)
    pred = rng.normal(size=(7, 12, 9)).astype(np.float32)
    for M in (1, 5):
        mm = (pred[2][None] + 0.1 * rng.normal(size=(M, 12, 9))).astype(np.float32)
        d = np.linalg.norm(pred[None].astype(np.float64) - mm[:, None].astype(np.float64), axis=3)   # [M, K, F]
        want = (d.mean(2).min(1).mean(), d[:, :, -1].min(1).mean())
        assert np.allclose(mm_ade_fde(pred, mm), want, atol=1e-12)
    # a future that is one of the samples is at distance 0 from it, not at rounding noise
    ade, fde = mm_ade_fde(pred, pred[3][None])
    assert ade < 1e-6 and fde < 1e-6
