"""Batched prediction with the reference sampler: many windows x K samples per
network call (the paper's "parallelized" evaluation)."""
from __future__ import annotations

from typing import Callable, Iterator, Optional

import numpy as np
import torch

from .config import Preset
from .diffusion import (Completion, TorchDCT, completion_inputs, cosine_alpha_bar,
                        pad_observation, sample_ddim)
from .rigid import Rigid, at_end, check_mode, observed_lengths, on_x0, project
from .samplers import sample_dpmpp_2m

COND_PER = ("window", "sample")


def cond_samples(K: int, mod_test: float) -> np.ndarray:
    """[K] 1 for the samples that use the conditioning under cond_per "sample": sample k is
    conditioned when floor((k + 1) p + 1/2) > floor(k p + 1/2), so round(p K) of them, spread
    evenly, the first one included when p >= 1/2 (src/predict.ts condSamples is the same)."""
    k = np.arange(K + 1, dtype=np.float64)
    count = np.floor(k * mod_test + 0.5)
    return (count[1:] > count[:-1]).astype(np.float32)


NetFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


def predict_windows(net: NetFn, preset: Preset, obs: np.ndarray, K: int, steps: int,
                    seed: int = 0, sampler: str = "ddim", batch_windows: int = 64,
                    mod_test: Optional[float] = None, grid: str = "uniform",
                    clip_radius: Optional[np.ndarray] = None, rigid: str = "off",
                    parents: Optional[list[int]] = None, cond_per: str = "window") -> np.ndarray:
    """obs [W, H, C] -> samples [W, K, N, C] (the full window, observed frames included);
    the batches of `iter_predict_windows`, put together."""
    out = np.empty((obs.shape[0], K, preset.dataset.n_frames, obs.shape[2]), np.float32)
    for s, batch in iter_predict_windows(net, preset, obs, K, steps, seed, sampler, batch_windows, mod_test, grid,
                                         clip_radius, rigid, parents, cond_per):
        out[s:s + batch.shape[0]] = batch
    return out


def iter_predict_windows(net: NetFn, preset: Preset, obs: np.ndarray, K: int, steps: int,
                         seed: int = 0, sampler: str = "ddim", batch_windows: int = 64,
                         mod_test: Optional[float] = None, grid: str = "uniform",
                         clip_radius: Optional[np.ndarray] = None, rigid: str = "off",
                         parents: Optional[list[int]] = None,
                         cond_per: str = "window") -> Iterator[tuple[int, np.ndarray]]:
    """Yields (first window, samples [Wb, K, N, C]) per batch of windows, so a caller can
    score a large test set without holding every sample (the full H36M set is 5.9 GB).

    cond_per "window": conditioning is used per window ("per sampling call") with probability
    mod_test, as the reference does; "sample": on round(mod_test K) of each window's K samples,
    spread evenly (`cond_samples`), so every window has conditioned and free samples.
    clip_radius [J]: pose-space x0 clipping (the manifest's `x0_clip_radius`), None = off.
    rigid (rigid.MODES): bones kept at the observed lengths on each x0 estimate ("x0"), on the
    samples ("end"), both, or "off"; `parents` is the skeleton's (needed unless "off")."""
    check_mode(rigid)
    if cond_per not in COND_PER:
        raise ValueError(f"unknown cond_per {cond_per!r}; valid: {', '.join(COND_PER)}")
    if rigid != "off" and parents is None:
        raise ValueError(f"rigid {rigid!r} needs the skeleton's parents")
    cfg = preset.dataset
    N, L = cfg.n_frames, cfg.n_pre
    dct = TorchDCT(N, L)
    ab = cosine_alpha_bar(preset.noise_steps)
    mod_test = preset.mod_test if mod_test is None else mod_test
    g = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    clip = None if clip_radius is None else torch.tensor(np.asarray(clip_radius), dtype=torch.float32)
    for s in range(0, obs.shape[0], batch_windows):
        o = obs[s:s + batch_windows]
        Wb = o.shape[0]
        known = np.empty((Wb, N, o.shape[2]))
        masks = np.empty_like(known)
        for w in range(Wb):
            known[w], masks[w], _ = completion_inputs(o[w], N)
        known_t = torch.tensor(known, dtype=torch.float32).repeat_interleave(K, 0)
        mask_t = torch.tensor(masks, dtype=torch.float32).repeat_interleave(K, 0)
        y_known = dct.forward(known_t)
        cond = y_known  # the padded observation's spectrum
        use = (rng.uniform(size=Wb) < mod_test).astype(np.float32)
        if cond_per == "sample":
            cond_mask = torch.tensor(np.tile(cond_samples(K, mod_test), Wb))
        else:
            cond_mask = torch.tensor(use).repeat_interleave(K, 0)
        B = Wb * K
        x_T = torch.randn((B, L, o.shape[2]), generator=g)
        comp = Completion(y_known, mask_t)
        lengths = (torch.tensor(observed_lengths(o, parents), dtype=torch.float32).repeat_interleave(K, 0)
                   if rigid != "off" else None)
        rig = Rigid(lengths, tuple(parents)) if on_x0(rigid) else None
        with torch.no_grad():
            if sampler == "ddim":
                z = torch.randn((steps, B, L, o.shape[2]), generator=g)
                y = sample_ddim(net, cond, cond_mask, comp, ab, steps, x_T, z, dct.dct_L, dct.idct_L, grid=grid,
                                clip_radius=clip, rigid=rig)
            elif sampler == "dpmpp":
                z = torch.randn((steps, B, L, o.shape[2]), generator=g)
                y = sample_dpmpp_2m(net, cond, cond_mask, comp, ab, steps, x_T, z, dct.dct_L, dct.idct_L, grid=grid,
                                    clip_radius=clip, rigid=rig)
            else:
                raise ValueError(f"unknown sampler {sampler!r}; valid: ddim, dpmpp")
            motion = dct.inverse(y)
            if at_end(rigid):
                motion = project(motion, lengths, parents, keep=mask_t)
        yield s, motion.reshape(Wb, K, N, -1).numpy()
