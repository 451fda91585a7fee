"""export/rigid.py: the rigid projection (as src/rigid.ts), its use in the samplers, and the
bone-length statistics that export.evaluate reports."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from export import rigid
from export.evaluate import iter_ts_windows

ROOT = Path(__file__).resolve().parents[2]
PARENTS = [-1, 0, 1, 2, 0, 4]          # root, hip, knee, foot, spine, head
LEN = np.array([0, 0.1, 0.4, 0.4, 0.2, 0.3])


def _poses(rng, B, F, lengths, noise):
    """[B, F, C] poses with the given bone lengths in random directions, every joint jittered by `noise`."""
    J = len(PARENTS)
    p = np.zeros((B, F, J, 3))
    for j in range(1, J):
        d = rng.normal(size=(B, F, 3))
        p[:, :, j] = p[:, :, PARENTS[j]] + lengths[j] * d / np.linalg.norm(d, axis=-1, keepdims=True)
    return (p[:, :, 1:] + rng.uniform(-noise, noise, (B, F, J - 1, 3))).reshape(B, F, -1)


def test_lengths_directions_and_idempotence():
    rng = np.random.default_rng(0)
    m = _poses(rng, 2, 30, LEN * 1.3, 0.05)
    lengths = np.stack([LEN, 2 * LEN])
    q = rigid.project(m, lengths, PARENTS)
    dev = rigid.deviations(q, lengths, PARENTS)
    assert dev.shape == (2, 30, 5) and np.nanmax(dev) < 1e-12
    assert np.nanmax(rigid.deviations(m, lengths, PARENTS)) > 0.2
    J = len(PARENTS)
    pj = lambda x: np.concatenate([np.zeros((2, 30, 1, 3)), x.reshape(2, 30, J - 1, 3)], axis=2)   # noqa: E731
    for j in range(1, J):
        a, b = pj(m)[:, :, j] - pj(m)[:, :, PARENTS[j]], pj(q)[:, :, j] - pj(q)[:, :, PARENTS[j]]
        cos = (a * b).sum(-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
        assert cos.min() > 1 - 1e-12                       # every bone keeps its direction
    assert np.abs(rigid.project(q, lengths, PARENTS) - q).max() < 1e-12
    # torch and numpy agree; observed lengths are each bone's mean over the frames
    qt = rigid.project(torch.from_numpy(m), torch.from_numpy(lengths), PARENTS).numpy()
    assert np.abs(qt - q).max() < 1e-12
    obs = np.concatenate([_poses(rng, 1, 1, LEN, 0), _poses(rng, 1, 1, 1.1 * LEN, 0)], axis=1)
    assert np.allclose(rigid.observed_lengths(obs, PARENTS)[0], 1.05 * LEN, atol=1e-12)


def test_zero_length_bones_point_up_and_unknown_modes_are_refused():
    q = rigid.project(np.zeros((1, 1, 15)), LEN[None], PARENTS)
    assert np.allclose(q[0, 0, :3], [0, 0, 0.1]) and np.allclose(q[0, 0, 6:9], [0, 0, 0.9])
    with pytest.raises(ValueError, match="unknown rigid mode 'always'; valid: off, end, x0, both"):
        rigid.check_mode("always")


def test_histogram_quantiles_match_numpy():
    rng = np.random.default_rng(1)
    d = np.abs(rng.normal(0, 0.05, 100_000))
    h = rigid.DeviationHistogram()
    h.add(d[:40_000])
    h.add(np.concatenate([d[40_000:], [np.nan]]))           # NaN (a bone of length 0) is left out
    for q in (0.5, 0.99):
        assert abs(h.quantile(q) - np.quantile(d, q)) < 2e-5
    assert np.isnan(rigid.DeviationHistogram().quantile(0.5))


def _world(W, H=25, J=17, seed=0):
    rng = np.random.default_rng(seed)
    pose = rng.normal(0, 0.3, (W, 1, J, 3))
    t = np.arange(H)[None, :, None, None] / 50.0
    x = pose + 0.01 * np.sin(2 * np.pi * t + rng.uniform(0, 6, (W, 1, J, 3)))
    x[:, :, :1] = 0
    return (x + np.array([0, 0, 0.9])).astype(np.float32)


@pytest.mark.parametrize("mode", ["end", "both"])
def test_ts_and_python_pipelines_end_rigid(mode):
    """The TS pipeline's --rigid end/both samples have the observed bone lengths (float32 output)."""
    import json
    man = json.loads((ROOT / "tests" / "fixtures" / "tiny.json").read_text())
    obs = _world(2)
    out = list(iter_ts_windows(ROOT / "tests" / "fixtures" / "tiny.onnx", obs, n_frames=125, K=2, steps=4, seed=3,
                               sampler="ddim", grid="signal", x0_clip=False, batch_windows=2, threads=1, rigid=mode))
    samples = out[0][1]                                                # [W, K, N, C]
    model_obs = (obs[:, :, 1:] - obs[:, :, :1]).reshape(2, 25, -1)
    lengths = rigid.observed_lengths(model_obs, man["parents"])
    pred = samples[:, :, 25:]                                          # the predicted frames (the observed ones are kept)
    assert np.nanmax(rigid.deviations(pred, lengths[:, None], man["parents"])) < 1e-5
    off = list(iter_ts_windows(ROOT / "tests" / "fixtures" / "tiny.onnx", obs, n_frames=125, K=2, steps=4, seed=3,
                               sampler="ddim", grid="signal", x0_clip=False, batch_windows=2, threads=1, rigid="off"))
    assert np.nanmax(rigid.deviations(off[0][1][:, :, 25:], lengths[:, None], man["parents"])) > 0.05


def test_sibling_row_is_the_same_samples_with_the_end_projection_toggled(tmp_path):
    import json
    from export.evaluate import sibling_row, write_manifest_row
    row = {"sampler": "ddim", "grid": "signal", "steps": 8, "samples": 50, "windows": 494, "every": 10, "x0_clip": 1.15,
           "pipeline": "python", "rigid": "off", "APD": 5.6, "ADE": 0.41, "FDE": 0.53, "MMADE": 0.51, "MMFDE": 0.56,
           "BL50": 5.1, "BL99": 46.3, "seconds": 1.0, "seed": 0, "command": "python -m export.evaluate --rigid off",
           "sibling": {"rigid": "end", "APD": 5.7, "ADE": 0.40, "FDE": 0.52, "MMADE": 0.5, "MMFDE": 0.55, "BL50": 0.001, "BL99": 0.001}}
    sib = sibling_row(row)
    assert sib["rigid"] == "end" and sib["ADE"] == 0.40 and sib["command"] == "python -m export.evaluate --rigid end"
    assert "sibling" not in sib and sib["windows"] == 494
    m = tmp_path / "m.json"
    m.write_text(json.dumps({"metrics": []}))
    for r in (row, sib, sib):                       # the same settings twice: replaced, not added
        write_manifest_row(tmp_path / "m.onnx", r)
    rows = json.loads(m.read_text())["metrics"]
    assert [r.get("rigid", "off") for r in rows] == ["off", "end"] and rows[1]["BL99"] == 0.001
