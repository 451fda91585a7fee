"""DDIM with DCT-completion (export.diffusion) and DPM-Solver++(2M)
(export.samplers): the step, the completion, the modes, the solvers' accuracy."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from conftest import smooth_motion
from export.data import GROUPS
from export.diffusion import (Completion, TorchDCT, completion_inputs, cosine_alpha_bar, ddim_step,
                              ddim_timesteps, pad_observation, sample_ddim)
from export.samplers import sample_dpmpp_2m

SAMPLERS = {"ddim": sample_ddim, "dpmpp": sample_dpmpp_2m}
AB = cosine_alpha_bar(1000)
N, L, C, H = 125, 20, 48, 25                   # tiny-test runs on the H36M layout
DCT = TorchDCT(N, L)
GROUPS_H36M = GROUPS["h36m"]


def _channels(parts):
    return sorted(3 * j + c for p in parts for j in GROUPS_H36M[p] for c in range(3))


def _setup(mode, B=3, seed=0, truth_seed=3):
    """Inputs of one sampling call: (truth, known, mask, late, Completion, cond, reference/target)."""
    truth = smooth_motion(N, C, truth_seed)
    obs = truth[:H]
    # a smooth departure from the truth after frame H (0 before, up to 0.3 at the end)
    t = np.arange(N)[:, None]
    bump = np.where(t >= H, 0.15 * (1 - np.cos(np.pi * (t - H) / (N - H))), 0.0)
    other = (truth + bump).astype(np.float32)
    kw = {}
    if mode == "switch":
        kw = {"target": other[N - 50:]}
    elif mode == "control":
        kw = {"reference": other, "parts": ("left_arm", "right_leg"), "groups": GROUPS_H36M}
    known, mask, late = completion_inputs(obs, N, mode, **kw)
    rep = lambda a: torch.tensor(a, dtype=torch.float32)[None].repeat(B, 1, 1)   # noqa: E731
    comp = Completion(DCT.forward(rep(known)), rep(mask), None if late is None else rep(late))
    cond = DCT.forward(rep(pad_observation(obs, N)))
    return truth, known, mask, late, comp, cond, other


def _noise(B, steps, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(B, L, C, generator=g), torch.randn(steps, B, L, C, generator=g)


def _run(sampler, net, comp, cond, steps, B=3, seed=0, cond_mask=None):
    x_T, z = _noise(B, steps, seed)
    rec = []
    cm = torch.ones(B) if cond_mask is None else cond_mask
    with torch.no_grad():
        y = SAMPLERS[sampler](net, cond, cm, comp, AB, steps, x_T, z, DCT.dct_L, DCT.idct_L,
                              callback=lambda d: rec.append(d))
    return y, rec, x_T, z


class PlausibleNet:
    """A noise net that behaves like a trained one: the exact eps for the clean
    spectrum of `truth` (an "oracle") plus the output of a random-weight tiny net.

    A random-weight net alone is not a usable test subject for "the observation is
    reproduced": its eps is not the noise of x, so x0 = (x - sqrt(1-ab) eps)/sqrt(ab)
    blows up at large t (|x| ~ 1e2 by the end) and no sampler can keep the masked
    frames within noise level of the observation."""

    def __init__(self, truth, rnet, scale=1.0):
        self.y0 = DCT.forward(torch.tensor(truth, dtype=torch.float32))
        self.ab = torch.tensor(AB, dtype=torch.float32)
        self.rnet, self.scale = rnet, scale

    def __call__(self, x, t, cond, cond_mask):
        a = self.ab[t][:, None, None]
        eps = (x - a.sqrt() * self.y0) / (1 - a).sqrt()
        return eps + self.scale * self.rnet(x, t, cond, cond_mask)


# --------------------------------------------------------------------- step --


def test_ddim_step_closed_form():
    g = torch.Generator().manual_seed(0)
    x0 = torch.randn(2, L, C, generator=g, dtype=torch.float64)
    eps = torch.randn(2, L, C, generator=g, dtype=torch.float64)
    ab_t, ab_prev = 0.3, 0.8
    x = math.sqrt(ab_t) * x0 + math.sqrt(1 - ab_t) * eps
    x_prev, x0_hat = ddim_step(x, eps, ab_t, ab_prev)
    torch.testing.assert_close(x0_hat, x0, rtol=0, atol=1e-12)
    torch.testing.assert_close(x_prev, math.sqrt(ab_prev) * x0 + math.sqrt(1 - ab_prev) * eps, rtol=0, atol=1e-12)
    # for any (x, eps): x_prev = sqrt(ab_prev/ab_t) x + (sqrt(1-ab_prev) - sqrt(ab_prev (1-ab_t)/ab_t)) eps
    xr = torch.randn(2, L, C, generator=g, dtype=torch.float64)
    x_prev, _ = ddim_step(xr, eps, ab_t, ab_prev)
    c_x = math.sqrt(ab_prev / ab_t)
    c_e = math.sqrt(1 - ab_prev) - math.sqrt(ab_prev * (1 - ab_t) / ab_t)
    torch.testing.assert_close(x_prev, c_x * xr + c_e * eps, rtol=0, atol=1e-12)
    # no move when t_prev = t
    torch.testing.assert_close(ddim_step(xr, eps, ab_t, ab_t)[0], xr, rtol=0, atol=1e-12)


# ---------------------------------------------------------- step-count errors --


@pytest.mark.parametrize("sampler", list(SAMPLERS))
@pytest.mark.parametrize("steps", [3, 7, 0, 999])
def test_samplers_reject_steps_not_dividing_1000(sampler, steps, tiny_net):
    x_T = torch.zeros(1, L, C)
    with pytest.raises(ValueError, match="divide"):
        SAMPLERS[sampler](tiny_net, torch.zeros(1, L, C), torch.ones(1), None, AB, steps, x_T,
                          torch.zeros(max(steps, 1), 1, L, C), DCT.dct_L, DCT.idct_L)


@pytest.mark.parametrize("sampler", list(SAMPLERS))
def test_samplers_with_1000_steps_work_or_refuse_cleanly(sampler):
    x0 = torch.zeros(1, 2, 1, dtype=torch.float64)
    I2 = torch.eye(2, dtype=torch.float64)
    try:
        out = SAMPLERS[sampler](_oracle(x0), None, None, None, AB, 1000,
                                torch.ones(1, 2, 1, dtype=torch.float64), None, I2, I2)
    except ValueError:          # refused up front, with the message of ddim_timesteps
        return
    assert torch.isfinite(out).all()


# ------------------------------------------------------------------- oracle --


def _oracle(x0):
    ab = torch.tensor(AB, dtype=torch.float64)

    def net(x, t, cond, cond_mask):
        a = ab[t][:, None, None]
        return (x - a.sqrt() * x0) / (1 - a).sqrt()
    return net


@pytest.mark.parametrize("sampler", list(SAMPLERS))
@pytest.mark.parametrize("steps", [1, 2, 5, 10, 20, 50, 100, 250])
def test_oracle_net_recovers_x0_at_every_step_count(sampler, steps):
    g = torch.Generator().manual_seed(steps)
    x0 = torch.randn(2, L, C, generator=g, dtype=torch.float64)
    x_T = torch.randn(2, L, C, generator=g, dtype=torch.float64)
    rec = []
    I = torch.eye(L, dtype=torch.float64)
    y = SAMPLERS[sampler](_oracle(x0), None, None, None, AB, steps, x_T, None, I, I, callback=rec.append)
    seq, prev = ddim_timesteps(steps)
    assert [r["t"] for r in rec] == seq[::-1].tolist()
    assert [r["t_prev"] for r in rec] == prev[::-1].tolist()
    for r in rec:
        torch.testing.assert_close(r["x0"], x0, rtol=0, atol=1e-9)
    # eps never changes along the trajectory: the end is x at t = 0, i.e.
    # sqrt(ab[0]) x0 + sqrt(1 - ab[0]) eps_T (x0 up to 0.0064 eps_T)
    t0 = int(seq[-1])
    eps_T = (x_T - math.sqrt(AB[t0]) * x0) / math.sqrt(1 - AB[t0])
    torch.testing.assert_close(y, math.sqrt(AB[0]) * x0 + math.sqrt(1 - AB[0]) * eps_T, rtol=0, atol=1e-9)
    if t0 >= 500:     # x_T ~ N(0, I) is a plausible x_t only for large t0
        assert (y - x0).abs().max() < 0.05


def _gaussian_net(sd):
    """The exact eps-prediction for data x0 ~ N(0, sd^2): eps = s x / (a^2 sd^2 + s^2)."""
    ab = torch.tensor(AB, dtype=torch.float64)

    def net(x, t, cond, cond_mask):
        a = ab[t][:, None, None]
        return (1 - a).sqrt() * x / (a * sd ** 2 + 1 - a)
    return net


def _ode_error(sampler, steps, sd=0.5):
    x_T = torch.randn(2, 4, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    I = torch.eye(4, dtype=torch.float64)
    y = SAMPLERS[sampler](_gaussian_net(sd), None, None, None, AB, steps, x_T, None, I, I)
    t0 = int(ddim_timesteps(steps)[0][-1])
    # probability-flow ODE solution: x scales with sqrt(ab sd^2 + 1 - ab)
    exact = x_T * math.sqrt(AB[0] * sd ** 2 + 1 - AB[0]) / math.sqrt(AB[t0] * sd ** 2 + 1 - AB[t0])
    return (y - exact).abs().max().item()


def test_solver_orders_on_exactly_solvable_ode():
    # DDIM is first order (error halves with twice the steps); DPM-Solver++(2M) second
    # order (error / 4) once the steps are small enough
    d = [_ode_error("ddim", s) for s in (50, 100, 200)]
    p = [_ode_error("dpmpp", s) for s in (50, 100, 200)]
    assert 1.8 < d[0] / d[1] < 2.2 and 1.8 < d[1] / d[2] < 2.2, d
    assert p[0] / p[1] > 3.5 and p[1] / p[2] > 3.5, p
    assert p[2] < d[2] / 5


@pytest.mark.parametrize("steps", [1, 10, 20])
def test_dpmpp_first_step_is_ddim_without_completion(steps, tiny_net, tiny_preset):
    _, _, _, _, _, cond, _ = _setup("predict")
    _, rd, *_ = _run("ddim", tiny_net, None, cond, steps)
    yp, rp, *_ = _run("dpmpp", tiny_net, None, cond, steps)
    # step 0 of DPM-Solver++ is first order: the same update as DDIM's
    torch.testing.assert_close(rp[0]["x"], rd[0]["x"], rtol=0, atol=1e-5)
    torch.testing.assert_close(rp[0]["x0"], rd[0]["x0"], rtol=0, atol=1e-5)
    if steps == 1:
        torch.testing.assert_close(yp, rd[-1]["x"], rtol=0, atol=1e-5)
    else:       # later steps use the 2M multistep update: they must differ from DDIM's
        assert (rp[1]["x"] - rd[1]["x"]).abs().max() > 1e-4


def test_dpmpp_2m_update_follows_algorithm_2(tiny_net):
    """Lu et al. 2022 (DPM-Solver++), Algorithm 2, step i >= 1, with lambda = log(alpha/sigma):
    h_i = lambda_i - lambda_{i-1}, r_i = h_{i-1} / h_i,
    D_i = (1 + 1/(2 r_i)) x0_{i-1} - 1/(2 r_i) x0_{i-2},
    x_i = (sigma_i / sigma_{i-1}) x_{i-1} - alpha_i (e^{-h_i} - 1) D_i."""
    _, _, _, _, _, cond, _ = _setup("predict")
    steps = 20
    _, rec, *_ = _run("dpmpp", tiny_net, None, cond, steps)
    lam = lambda t: math.log(math.sqrt(AB[t]) / math.sqrt(1 - AB[t]))     # noqa: E731
    for i in (1, 2, 10, steps - 1):
        r0, r1 = rec[i - 1], rec[i]
        t_a, t_b, t_c = r0["t"], r1["t"], r1["t_prev"]     # t_{i-2} > t_{i-1} > t_i
        h_prev, h = lam(t_b) - lam(t_a), lam(t_c) - lam(t_b)
        r = h_prev / h
        D = (1 + 1 / (2 * r)) * r1["x0"] - 1 / (2 * r) * r0["x0"]
        x = (math.sqrt(1 - AB[t_c]) / math.sqrt(1 - AB[t_b])) * r0["x"] \
            - math.sqrt(AB[t_c]) * (math.exp(-h) - 1) * D
        torch.testing.assert_close(r1["x"], x, rtol=1e-4, atol=1e-4)


# --------------------------------------------------------------- completion --


@pytest.mark.parametrize("sampler", list(SAMPLERS))
@pytest.mark.parametrize("mode", ["predict", "control", "switch"])
def test_completion_algebra_with_random_net(sampler, mode, tiny_net):
    """Every step: known = idct_L (sqrt(ab_prev) y_known + sqrt(1-ab_prev) z_n) with the
    step's own noise, and x = dct_L (M known + (1-M) unknown); for DDIM unknown is the
    back-projected DDIM update of the previous x."""
    steps = 10
    _, known_np, mask, late, comp, cond, _ = _setup(mode)
    y, rec, x_T, z = _run(sampler, tiny_net, comp, cond, steps)
    assert len(rec) == steps
    x_prev = x_T
    for n, r in enumerate(rec):
        abp = AB[r["t_prev"]]
        exp_known = DCT.idct_L @ (math.sqrt(abp) * comp.y_known + math.sqrt(1 - abp) * z[n])
        torch.testing.assert_close(r["known"], exp_known, rtol=0, atol=1e-5)
        m = comp.mask_at(r["t"])
        torch.testing.assert_close(r["x"], DCT.dct_L @ (m * r["known"] + (1 - m) * r["unknown"]), rtol=0, atol=1e-5)
        if sampler == "ddim":
            step, _ = ddim_step(x_prev, r["eps"], AB[r["t"]], abp)
            torch.testing.assert_close(r["unknown"], DCT.idct_L @ step, rtol=0, atol=1e-4)
        else:
            # DPM-Solver++ also imposes the clean known motion on its x0 estimate
            raw = (x_prev - math.sqrt(1 - AB[r["t"]]) * r["eps"]) / math.sqrt(AB[r["t"]])
            imposed = DCT.dct_L @ (m * (DCT.idct_L @ comp.y_known) + (1 - m) * (DCT.idct_L @ raw))
            torch.testing.assert_close(r["x0"], imposed, rtol=0, atol=1e-3 * max(1.0, raw.abs().max().item()))
        x_prev = r["x"]
    torch.testing.assert_close(y, rec[-1]["x"], rtol=0, atol=0)
    # after the last step (t_prev = 0) the imposed motion is the known one at noise level
    # sqrt(1 - ab[0]) = 0.0064, back-projected from its truncated spectrum
    Pk = (DCT.idct_L @ comp.y_known).numpy()
    assert np.abs(rec[-1]["known"].numpy() - Pk).max() < 0.05


@pytest.mark.parametrize("sampler", list(SAMPLERS))
@pytest.mark.parametrize("steps", [10, 100])
def test_prediction_reproduces_observation(sampler, steps, tiny_net):
    truth, known, mask, _, comp, cond, _ = _setup("predict", truth_seed=4)
    # the net believes in other poses: up to 0.2 off on the observed frames (0 at frame
    # H-1, so that observation and belief join smoothly) and another future after H.
    # Only the completion brings frames < H back to the observation.
    t = np.arange(N)[:, None]
    off = np.where(t < H, 0.2 * np.cos(np.pi / 2 * t / (H - 1)), 0.15 * (1 - np.cos(np.pi * (t - H) / (N - H))))
    belief = truth + off * np.sign(np.sin(np.arange(C) + 0.5))[None]
    net = PlausibleNet(belief, tiny_net)
    y, *_ = _run(sampler, net, comp, cond, steps)
    x = (DCT.idct_L @ y).numpy()
    Pk = (DCT.idct_L @ comp.y_known).numpy()               # known motion, truncated spectrum
    assert np.abs(x[:, :H] - Pk[:, :H]).max() < 0.05
    assert np.abs(belief[:H] - Pk[0, :H]).max() > 0.15       # the net alone would miss by 0.2
    # the free frames follow the net's belief, not the padded observation
    assert np.abs(x[:, H:] - belief[H:]).mean() < 0.05
    assert np.abs(x[:, H:] - known[H:]).mean() > 0.1


@pytest.mark.parametrize("sampler", list(SAMPLERS))
def test_control_mode_follows_reference_on_controlled_joints(sampler, tiny_net):
    truth, known, mask, _, comp, cond, reference = _setup("control")
    parts = ("left_arm", "right_leg")
    ch = _channels(parts)
    free = [c for c in range(C) if c not in ch]
    # the mask: every frame of the controlled channels, frames < H of the others
    assert mask[:, ch].all() and mask[:H].all() and not mask[H:, free].any()
    np.testing.assert_array_equal(known[H:, ch], reference[H:, ch])
    np.testing.assert_array_equal(known[:H], truth[:H])
    net = PlausibleNet(truth, tiny_net)                     # the net follows the truth
    y, *_ = _run(sampler, net, comp, cond, 20)
    x = (DCT.idct_L @ y).numpy()
    Pk = (DCT.idct_L @ comp.y_known).numpy()
    assert np.abs(x[:, :, ch] - Pk[:, :, ch]).max() < 0.05          # all frames, controlled joints
    assert np.abs(x[:, :H] - Pk[:, :H]).max() < 0.05                 # observation
    # the uncontrolled joints do not follow the reference (it departs by up to 0.3)
    assert np.abs(x[:, H:, free] - reference[H:, free]).mean() > 0.1
    assert np.abs(x[:, H:, free] - truth[H:, free]).mean() < 0.05


@pytest.mark.parametrize("sampler", list(SAMPLERS))
def test_switch_mode_masks_by_late_t(sampler, tiny_net):
    truth, known, mask, late, comp, cond, other = _setup("switch")
    assert comp.late_t == 200
    np.testing.assert_array_equal(known[N - 50:], other[N - 50:])
    assert mask[N - 50:].all() and mask[:H].all() and not mask[H:N - 50].any()
    np.testing.assert_array_equal(late, np.r_[np.ones((H, C)), np.zeros((N - H, C))])
    steps = 10
    net = PlausibleNet(truth, tiny_net)
    _, rec, *_ = _run(sampler, net, comp, cond, steps)
    used = []
    for r in rec:
        with_target = DCT.dct_L @ (comp.mask * r["known"] + (1 - comp.mask) * r["unknown"])
        with_late = DCT.dct_L @ (comp.late_mask * r["known"] + (1 - comp.late_mask) * r["unknown"])
        e_target = (r["x"] - with_target).abs().max().item()
        e_late = (r["x"] - with_late).abs().max().item()
        assert min(e_target, e_late) < 1e-5
        assert max(e_target, e_late) > 1e-3            # the two masks give different merges
        used.append((r["t"], "target" if e_target < e_late else "late"))
    # 10 steps: t = 901 .. 201 use the target mask, t = 101 and 1 (<= late_t) the late one
    assert used == [(t, "target" if t > 200 else "late") for t in range(901, 0, -100)]


def test_completion_mask_at():
    m, lm = torch.ones(1), torch.zeros(1)
    c = Completion(torch.zeros(1), m, lm)
    assert c.mask_at(991) is m and c.mask_at(201) is m
    assert c.mask_at(200) is lm and c.mask_at(191) is lm and c.mask_at(1) is lm
    assert Completion(torch.zeros(1), m).mask_at(1) is m
    # with 100 steps the late mask covers exactly the last 20 steps
    seq, _ = ddim_timesteps(100)
    assert sum(c.mask_at(int(t)) is lm for t in seq) == 20


def test_completion_inputs_errors():
    obs = np.zeros((H, C), np.float32)
    with pytest.raises(ValueError, match="mode"):
        completion_inputs(obs, N, "teleport")
    with pytest.raises(ValueError, match="target"):
        completion_inputs(obs, N, "switch")
    with pytest.raises(ValueError, match="target"):
        completion_inputs(obs, N, "switch", target=np.zeros((N - H + 1, C)))
    with pytest.raises(ValueError, match="reference"):
        completion_inputs(obs, N, "control", parts=("torso",), groups=GROUPS_H36M)
    with pytest.raises(ValueError, match="body part"):
        completion_inputs(obs, N, "control", reference=np.zeros((N, C)), parts=())
    with pytest.raises(ValueError, match="tail"):
        completion_inputs(obs, N, "control", reference=np.zeros((N, C)), parts=("tail",), groups=GROUPS_H36M)


def test_completion_inputs_predict_and_switch_bridge():
    obs = smooth_motion(H, C, 1)
    known, mask, late = completion_inputs(obs, N, "predict")
    assert late is None
    np.testing.assert_array_equal(known, pad_observation(obs, N))
    assert mask[:H].all() and not mask[H:].any()
    target = np.full((50, C), 2.0, np.float32)
    known, mask, late = completion_inputs(obs, N, "switch", target=target)
    # frames between the last observed pose and the target are a linear bridge (masked out)
    gap = N - 50 - H
    w = np.arange(1, gap + 1)[:, None] / (gap + 1)
    np.testing.assert_allclose(known[H:N - 50], obs[-1] * (1 - w) + 2.0 * w, atol=1e-6)


# ----------------------------------------------------------------- predict --


def test_predict_windows_keeps_windows_and_samples_apart(tiny_preset, tiny_net):
    """Two windows x K = 2 samples in one batch: a net that recognises each window by
    its conditioning spectrum and denoises towards that window's truth; the samples
    must come back in [W, K] order with their own observation and future."""
    from export.predict import predict_windows
    truths = np.stack([smooth_motion(N, C, 10), smooth_motion(N, C, 11)])
    y0 = DCT.forward(torch.tensor(truths))
    conds = DCT.forward(torch.tensor(pad_observation(truths[:, :H], N), dtype=torch.float32))
    ab = torch.tensor(AB, dtype=torch.float32)

    def net(x, t, cond, cond_mask):
        w = torch.cdist(cond.reshape(len(cond), -1), conds.reshape(2, -1)).argmin(1)
        a = ab[t][:, None, None]
        return (x - a.sqrt() * y0[w]) / (1 - a).sqrt() + 0.5 * tiny_net(x, t, cond, cond_mask)

    out = predict_windows(net, tiny_preset, truths[:, :H], K=2, steps=10, seed=0)
    assert out.shape == (2, 2, N, C) and out.dtype == np.float32
    for w in range(2):
        assert np.abs(out[w, :, :H] - truths[w, :H]).max() < 0.05
        assert np.abs(out[w, :, H:] - truths[w, H:]).max() < 0.05
    again = predict_windows(net, tiny_preset, truths[:, :H], K=2, steps=10, seed=0)
    np.testing.assert_array_equal(out, again)
    with pytest.raises(ValueError, match="sampler"):
        predict_windows(net, tiny_preset, truths[:, :H], K=1, steps=10, sampler="euler")


def test_cond_per_sample_conditions_a_share_of_each_window(tiny_preset, tiny_net):
    """cond_per "sample": the same round(p K) samples of every window get cond_mask 1 (the TS
    condSamples pattern); "window" gives all of a window's samples one draw."""
    from export.predict import cond_samples, predict_windows
    assert cond_samples(10, 0.5).tolist() == [1, 0, 1, 0, 1, 0, 1, 0, 1, 0]
    assert cond_samples(10, 0.8).tolist() == [1, 1, 0, 1, 1, 1, 1, 0, 1, 1]      # tests/unit/core.test.ts
    for K in (1, 7, 10, 50):
        for p in (0.1, 0.25, 0.5, 0.7, 0.9):
            assert cond_samples(K, p).sum() == math.floor(p * K + 0.5)
    seen = []

    def net(x, t, cond, cond_mask):
        seen.append(cond_mask.numpy().copy())
        return tiny_net(x, t, cond, cond_mask)

    obs = np.stack([smooth_motion(N, C, 10), smooth_motion(N, C, 11), smooth_motion(N, C, 12)])[:, :H]
    predict_windows(net, tiny_preset, obs, K=4, steps=10, seed=0, mod_test=0.5, cond_per="sample")
    assert all(m.tolist() == [1, 0, 1, 0] * 3 for m in seen)
    seen.clear()
    predict_windows(net, tiny_preset, obs, K=4, steps=10, seed=3, mod_test=0.5, cond_per="window")
    assert all((m.reshape(3, 4) == m.reshape(3, 4)[:, :1]).all() for m in seen)
    with pytest.raises(ValueError, match="cond_per"):
        predict_windows(net, tiny_preset, obs, K=4, steps=10, cond_per="batch")
