"""DCT matrices, observation padding, the cosine schedule and the DDIM grid."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import FIXTURES
from export.diffusion import (cosine_alpha_bar, dct_matrix, ddim_timesteps, idct_matrix,
                              pad_observation)

# ------------------------------------------------------------------------ DCT --


@pytest.mark.parametrize("N", [4, 75, 125])
def test_dct_is_orthonormal(N):
    D = dct_matrix(N)
    assert D.shape == (N, N)
    assert np.abs(D @ D.T - np.eye(N)).max() < 1e-12
    assert np.abs(D.T @ D - np.eye(N)).max() < 1e-12


def test_dct_hand_picked_entries_n4():
    # N = 4: w_0 = sqrt(1/4) = 0.5, w_k = sqrt(2/4) = 0.70710678...
    D = dct_matrix(4)
    assert D[0] == pytest.approx([0.5, 0.5, 0.5, 0.5], abs=1e-15)
    # D[1,0] = sqrt(1/2) cos(pi * 0.5 * 1 / 4) = 0.70710678 * cos(pi/8) = 0.70710678 * 0.92387953
    assert D[1, 0] == pytest.approx(0.6532814824, abs=1e-10)
    # D[2,1] = sqrt(1/2) cos(pi * 1.5 * 2 / 4) = sqrt(1/2) cos(3 pi / 4) = -0.5
    assert D[2, 1] == pytest.approx(-0.5, abs=1e-15)
    # D[2,0] = sqrt(1/2) cos(pi/4) = 0.5
    assert D[2, 0] == pytest.approx(0.5, abs=1e-15)
    # D[3,2] = sqrt(1/2) cos(pi * 2.5 * 3 / 4) = sqrt(1/2) cos(15 pi / 8) = 0.6532814824
    assert D[3, 2] == pytest.approx(0.6532814824, abs=1e-10)
    # D[3,1] = sqrt(1/2) cos(pi * 1.5 * 3 / 4) = sqrt(1/2) cos(9 pi / 8) = -0.6532814824
    assert D[3, 1] == pytest.approx(-0.6532814824, abs=1e-10)


@pytest.mark.parametrize("N,k,i", [(125, 0, 0), (125, 0, 124), (125, 1, 0), (125, 3, 7),
                                   (125, 19, 60), (75, 9, 74), (75, 5, 33)])
def test_dct_matches_formula(N, k, i):
    w = math.sqrt(1.0 / N) if k == 0 else math.sqrt(2.0 / N)
    assert dct_matrix(N)[k, i] == pytest.approx(w * math.cos(math.pi * (i + 0.5) * k / N), abs=1e-14)


@pytest.mark.parametrize("N", [75, 125])
def test_idct_is_inverse_and_transpose(N):
    D, Di = dct_matrix(N), idct_matrix(N)
    assert np.abs(Di @ D - np.eye(N)).max() < 1e-12
    assert np.abs(Di - D.T).max() < 1e-12
    # back-projection of the first L rows is a projection (idempotent), exact on its band
    L = 20
    P = Di[:, :L] @ D[:L]
    assert np.abs(P @ P - P).max() < 1e-12
    x = Di[:, :L] @ np.random.default_rng(0).normal(size=(L, 3))
    assert np.abs(P @ x - x).max() < 1e-12


def test_pad_observation_repeats_last_frame():
    obs = np.arange(5 * 3, dtype=np.float64).reshape(5, 3)
    out = pad_observation(obs, 9)
    assert out.shape == (9, 3)
    np.testing.assert_array_equal(out[:5], obs)
    np.testing.assert_array_equal(out[5:], np.repeat(obs[4:5], 4, axis=0))
    # batched: [B, H, C] -> [B, N, C], each row padded by its own last frame
    b = np.stack([obs, -obs])
    outb = pad_observation(b, 7)
    assert outb.shape == (2, 7, 3)
    np.testing.assert_array_equal(outb[1, 5:], np.repeat(-obs[4:5], 2, axis=0))


def test_dct_fixture_matches_python():
    fx = json.loads((FIXTURES / "dct.json").read_text())
    for name, (N, L) in {"h36m": (125, 20), "humaneva": (75, 10)}.items():
        e = fx[name]
        assert (e["N"], e["L"]) == (N, L)
        assert np.abs(np.array(e["dct_L"]) - dct_matrix(N)[:L]).max() < 1e-12
        assert np.abs(np.array(e["idct_L"]) - idct_matrix(N)[:, :L]).max() < 1e-12


# ------------------------------------------------------------------- schedule --


def _alpha_bar_by_hand(T=1000, s=0.008):
    def ab(x):
        return math.cos(((x / T) + s) / (1 + s) * math.pi / 2) ** 2
    a = [ab(x) / ab(0) for x in range(T + 1)]
    out, prod = [], 1.0
    for x in range(T):
        beta = min(max(1 - a[x + 1] / a[x], 0.0), 0.999)
        prod *= 1 - beta
        out.append(prod)
    return np.array(out)


def test_cosine_alpha_bar_matches_formula():
    ab = cosine_alpha_bar(1000)
    assert ab.shape == (1000,) and ab.dtype == np.float64
    ref = _alpha_bar_by_hand()
    np.testing.assert_allclose(ab, ref, rtol=1e-10, atol=0)


def test_cosine_alpha_bar_properties():
    ab = cosine_alpha_bar(1000)
    assert np.all(np.diff(ab) < 0)                       # strictly decreasing
    assert 0.9999 < ab[0] < 1.0                          # 1 - 4.1e-5
    assert ab[0] == pytest.approx(0.99995872, abs=1e-8)
    assert 0 < ab[999] < 1e-8                            # 2.4e-9
    # the last beta is 1 before clipping: clipped to 0.999
    assert ab[999] / ab[998] == pytest.approx(0.001, rel=1e-9)
    assert ab[500] == pytest.approx(_alpha_bar_by_hand()[500], rel=1e-12)


def test_schedule_fixture_matches_python():
    fx = json.loads((FIXTURES / "schedule.json").read_text())
    np.testing.assert_allclose(fx["alpha_bar"], cosine_alpha_bar(1000), rtol=1e-12)
    for s, g in fx["grids"].items():
        seq, prev = ddim_timesteps(int(s))
        assert g["timesteps"] == seq.tolist() and g["prev"] == prev.tolist()


def test_ddim_timesteps_100():
    seq, prev = ddim_timesteps(100)
    assert seq.tolist() == list(range(1, 1000, 10))
    assert seq[0] == 1 and seq[1] == 11 and seq[-1] == 991 and len(seq) == 100
    assert prev.tolist() == [0] + list(range(1, 990, 10))
    assert prev[-1] == 981
    assert seq.dtype == np.int64 and prev.dtype == np.int64


def test_ddim_timesteps_10():
    seq, prev = ddim_timesteps(10)
    assert seq.tolist() == [1, 101, 201, 301, 401, 501, 601, 701, 801, 901]
    assert prev.tolist() == [0, 1, 101, 201, 301, 401, 501, 601, 701, 801]


@pytest.mark.parametrize("steps", [0, -10, 3, 7, 30, 999, 1001])
def test_ddim_timesteps_rejects_non_divisors(steps):
    with pytest.raises(ValueError, match="divide"):
        ddim_timesteps(steps)


@pytest.mark.parametrize("steps", [1, 2, 4, 5, 8, 10, 20, 25, 40, 50, 100, 125, 200, 250, 500])
def test_ddim_timesteps_stay_inside_schedule(steps):
    seq, prev = ddim_timesteps(steps)
    assert len(seq) == steps and seq.min() >= 1 and seq.max() <= 999
    assert np.all(prev < seq) and prev[0] == 0


def test_ddim_timesteps_1000_is_rejected_or_in_range():
    try:
        seq, _ = ddim_timesteps(1000)
    except ValueError:
        return
    assert seq.max() <= 999


def test_linear_grid_is_trailing_and_even():
    from export.diffusion import time_grid
    t, prev = time_grid(10, 1000, "linear")
    assert t.tolist() == [99, 198, 297, 396, 496, 595, 694, 793, 892, 991]
    assert prev.tolist() == [0] + t[:-1].tolist()
    t12, _ = time_grid(12, 1000, "linear")          # any step count, not only divisors of T
    assert len(t12) == 12 and t12[-1] == 991 and np.all(np.diff(t12) > 0)
    with pytest.raises(ValueError):
        time_grid(12, 1000, "uniform")


def test_signal_grid_is_even_in_sqrt_alpha_bar():
    from export.diffusion import cosine_alpha_bar, time_grid
    sab = np.sqrt(cosine_alpha_bar(1000))
    for s in (4, 6, 8, 10, 20):
        t, prev = time_grid(s, 1000, "signal")
        assert len(t) == s and t[-1] == 991 and prev[0] == 0 and np.all(np.diff(t) > 0)
        pts = np.concatenate([[0], t])
        step = (1 - sab[991]) / s
        levels = 1 - np.arange(s + 1) * step
        assert np.all(np.abs(sab[pts[1:-1]] - levels[1:-1]) < 1e-3)   # sqrt(alpha_bar) moves < 2e-3 per timestep
        w = np.diff(pts)
        assert w[0] == w.max() and w[-1] < w[0]          # denser at high noise
    assert time_grid(8, 1000, "signal")[0].tolist() == [313, 452, 562, 658, 747, 831, 912, 991]
    # a schedule passed in is used instead of the cosine one
    flat = np.linspace(1, 1e-4, 1000)
    assert time_grid(4, 1000, "signal", flat)[0].tolist() != time_grid(4, 1000, "signal")[0].tolist()


def test_unknown_grid_lists_valid_ones():
    from export.diffusion import time_grid
    with pytest.raises(ValueError, match="linear"):
        time_grid(10, 1000, "cubic")


def test_a_grid_given_as_points_is_taken_as_it_is_and_checked():
    from export.diffusion import time_grid
    t, prev = time_grid(3, 1000, "0,452,658,991")
    assert t.tolist() == [452, 658, 991] and prev.tolist() == [0, 452, 658]
    assert time_grid(2, 1000, "0,658,991")[0].tolist() == time_grid(2, 1000, "signal")[0].tolist()
    for bad, steps in (("0,658,991", 3), ("1,658,991", 2), ("0,991,658", 2), ("0,658,1000", 2), ("0,658,658,991", 3)):
        with pytest.raises(ValueError, match="strictly increasing points"):
            time_grid(steps, 1000, bad)
    with pytest.raises(ValueError, match="comma-separated integers"):
        time_grid(2, 1000, "0,a,991")


def test_grid_sweep_power_family_contains_linear_and_quadratic():
    from export.diffusion import time_grid
    from export.grid_sweep import power_grid
    for s in (5, 8, 12):
        assert power_grid(s, 1.0)[0].tolist() == time_grid(s, 1000, "linear")[0].tolist()
        assert power_grid(s, 2.0)[0].tolist() == time_grid(s, 1000, "quadratic")[0].tolist()
    t = power_grid(8, 0.6)[0]
    assert t[-1] == 991 and np.all(np.diff(t) > 0) and t[0] > time_grid(8, 1000, "linear")[0][0]
