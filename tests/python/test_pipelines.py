"""Data tier: the product's TypeScript pipeline (the CLI's path, scored by export.evaluate
--pipeline ts) and the Python sampler on the same ONNX file sample the same distribution.

Both run every 10th H36M test window (494) at the shipped default (8 DDIM steps on the signal
grid, x0 clip), K=50, seed 0: about 10 minutes on two cores. Fewer windows would not do: one
window's APD over 50 samples moves by about 0.45 between seeds, so 50 windows leave a 4-sigma
tolerance of 6 % of APD, and 494 windows 2 %. Measured (seed 0, fp32 file): APD 5.6147 vs 5.6253 (-0.19 %, 0.4 standard
errors), ADE 0.4137 vs 0.4179 (-1.0 %, 1.6), FDE 0.5346 vs 0.5330 (+0.3 %, 0.4), MMADE -0.3 % (1.5),
MMFDE -0.3 % (0.8). Each window gives a pair of metric values, one per pipeline; the
two pipelines draw independent noise, so the pairs' differences spread as two seeds of one
sampler do. Their mean must lie within 4 standard errors of zero, the error estimated from those
differences themselves: the seed-to-seed spread sets the tolerance."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from export.evaluate import score

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.data


def _args(pipeline: str, **kw) -> argparse.Namespace:
    a = dict(model=str(ROOT / "public/models/h36m-web.fp16.onnx"), dataset="h36m", samples=50, steps=0, sampler=None,
             grid=None, x0_clip=None, every=10, first=0, baseline=None, seed=0, threads=2, batch_windows=64,
             data=None, pipeline=pipeline, common_noise=False)
    a.update(kw)
    return argparse.Namespace(**a)


@pytest.fixture(scope="module")
def both(h36m_protocol):
    py_row, py = score(_args("python"))
    ts_row, ts = score(_args("ts"))
    return py_row, np.stack(py), ts_row, np.stack(ts)


def test_same_windows_same_settings(both):
    py_row, py, ts_row, ts = both
    assert py.shape == ts.shape == (494, 5)
    for k in ("windows", "steps", "grid", "sampler", "x0_clip", "samples"):
        assert py_row[k] == ts_row[k], k
    assert py_row["pipeline"] == "python" and ts_row["pipeline"] == "ts"


def test_with_the_same_noise_the_pipelines_give_the_same_samples(h36m_protocol):
    """The TS sampler fed the Python sampler's own noise (--common-noise) on every 100th window: the
    two are one function of the window and the noise, so every window's metrics agree to float
    rounding (measured: within 8e-6 relative on 20 windows). What is left to tell them apart is the
    noise generator, which the test below and the e2e parity trace cover."""
    py_row, py = score(_args("python", every=100))
    ts_row, ts = score(_args("ts", every=100, common_noise=True))
    py, ts = np.stack(py), np.stack(ts)
    assert ts_row["common_noise"] and py.shape == ts.shape == (50, 5)
    rel = np.abs(ts - py) / np.abs(py)
    assert rel.max() < 1e-4, f"largest per-window difference {rel.max():.2e} (metric {rel.max(0).argmax()})"


@pytest.mark.parametrize("metric", ["APD", "ADE", "FDE", "MMADE", "MMFDE"])
def test_pipelines_agree_within_seed_noise(both, metric):
    _, py, _, ts = both
    j = ("APD", "ADE", "FDE", "MMADE", "MMFDE").index(metric)
    d = ts[:, j] - py[:, j]
    se = d.std(ddof=1) / np.sqrt(len(d))
    print(f"{metric}: TS {ts[:, j].mean():.4f}, Python {py[:, j].mean():.4f}, difference {d.mean():+.4f} "
          f"({d.mean() / py[:, j].mean():+.2%}), standard error {se:.4f}")
    assert se > 0                                  # two pipelines, two noise streams: never identical
    assert abs(d.mean()) <= 4 * se, (f"{metric}: TS {ts[:, j].mean():.4f} vs Python {py[:, j].mean():.4f}, "
                                      f"mean difference {d.mean():+.4f}, 4 standard errors {4 * se:.4f}")
    # and the tolerance is tight enough to matter: APD, the diversity at issue, within 2.5 %; the
    # errors within 4 % (FDE, one frame per window, spreads the most: 4 standard errors are 3.5 %)
    assert 4 * se < (0.025 if metric == "APD" else 0.04) * py[:, j].mean()
