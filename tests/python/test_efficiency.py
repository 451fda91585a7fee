"""export.efficiency: the table of short runs reads each run's own log and scores its EMA net."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from export.config import get_preset
from export.data import BONE_LENGTHS, SKELETONS, load_protocol
from export.diffusion import clip_radius
from export.efficiency import main, read_run
from export.metrics import summarize, window_metrics
from export.predict import predict_windows
from export.train import build
from test_train_dist import _load, _train, synthetic_h36m


def test_the_table_scores_each_runs_ema_at_its_presets_defaults(tmp_path, capsys):
    data = synthetic_h36m(tmp_path / "data")
    runs = []
    for seed in (0, 1):
        ck = tmp_path / f"run{seed}"
        r = _train(["--preset", "tiny-test", "--data", str(data), "--ckpt-dir", str(ck), "--seed", str(seed)])
        assert r.returncode == 0, r.stderr
        runs.append(ck)
    info = read_run(runs[0])
    assert info["preset"] == "tiny-test" and info["it"] == 20 and [c[0] for c in info["curve"]] == [10, 20]
    capsys.readouterr()
    assert main([str(c) for c in runs] + ["--every", "3", "--samples", "3", "--data", str(data), "--threads", "1"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith("| run | iterations |") and "curve ADE 10" in out[0] and out[0].endswith("MMFDE |")
    assert [l.split("|")[1].strip() for l in out[2:4]] == ["run0", "run1"]
    rows = [json.loads(l) for l in out[4:]]
    assert [r["run"] for r in rows] == ["run0", "run1"]

    # the score is the EMA's (not the raw weights') at the preset's sampling defaults
    preset = get_preset("tiny-test")
    sub = load_protocol(preset.dataset, str(data))[1].subset(3)
    H = preset.dataset.t_his
    _, parents = SKELETONS["h36m"]
    radius = None if preset.x0_clip is None else clip_radius(parents, BONE_LENGTHS["h36m"], preset.x0_clip)

    def score(state):
        net = build(preset)
        net.load_state_dict(state)
        net.eval()
        s = predict_windows(net, preset, sub.windows[:, :H], 3, preset.default_steps, seed=1,
                            grid=preset.default_grid, clip_radius=radius, rigid=preset.rigid, parents=parents)
        return summarize([window_metrics(s[w, :, H:], sub.windows[w, H:], sub.mm_gt[w]) for w in range(len(s))])

    st = _load(runs[1])
    ema = score(st["ema"])
    assert rows[1]["score"]["windows"] == len(sub.windows)
    for k in ("APD", "ADE", "FDE", "MMADE", "MMFDE"):
        assert rows[1]["score"][k] == pytest.approx(ema[k], abs=1e-4), k
    assert rows[0]["score"]["ADE"] != rows[1]["score"]["ADE"]          # two different runs, two scores
    assert any(not torch.equal(st["ema"][n], st["model"][n]) for n in st["model"])   # the EMA is not the weights


def test_a_folder_that_is_not_a_run_gets_one_line(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    assert main([str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a finished training run" in err[0]
