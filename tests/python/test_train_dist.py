"""Training without the data files: resuming from the shipped model alone (a fresh clone on a new
machine), checkpointed random streams, and DistributedDataParallel on 2 gloo processes."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from export.config import H36M, get_preset
from export.data import FILES, H36M_TEST, H36M_TRAIN

ROOT = Path(__file__).resolve().parents[2]


def synthetic_h36m(folder: Path, frames: int = 400) -> Path:
    """A stand-in for the H36M file: smooth random motions with the right keys and shapes."""
    rng = np.random.default_rng(0)
    seqs = {}
    for subj in H36M_TRAIN + H36M_TEST:
        for act in ("Walking 1", "Eating 1"):
            t = np.arange(frames)[:, None, None] / 50.0
            base = rng.normal(0, 0.3, (1, 17, 3))
            seqs[f"{subj}/{act}"] = (base + 0.1 * np.sin(2 * np.pi * rng.uniform(0.2, 2, (1, 17, 3)) * t)
                                     ).astype(np.float32)
    folder.mkdir(parents=True, exist_ok=True)
    np.savez(folder / FILES["h36m"], **seqs)
    return folder


def _train(args: list[str], env: dict | None = None, nproc: int = 1) -> subprocess.CompletedProcess:
    cmd = ([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", str(nproc), "--master_port",
            str(29500 + os.getpid() % 1000), "-m", "export.train"] if nproc > 1
           else [sys.executable, "-m", "export.train"])
    e = {**os.environ, "OMP_NUM_THREADS": "1", **(env or {})}
    return subprocess.run(cmd + args + ["--threads", "1"], cwd=ROOT, env=e, capture_output=True, text=True,
                          timeout=600)


def _load(ck: Path) -> dict:
    return torch.load(ck / "last.pt", weights_only=False)


def test_a_resumed_run_continues_bit_for_bit(tmp_path):
    """Stopped at 10 and resumed to 20 gives the weights of one run to 20: every random stream
    (batches, conditioning dropout, noise, timesteps, net dropout) is in the checkpoint."""
    data = synthetic_h36m(tmp_path / "data")
    whole, split = tmp_path / "whole", tmp_path / "split"
    base = ["--preset", "tiny-test", "--data", str(data)]
    assert _train(base + ["--ckpt-dir", str(whole)]).returncode == 0
    r = _train(base + ["--ckpt-dir", str(split), "--iterations", "10"])
    assert r.returncode == 0, r.stderr
    assert _load(split)["it"] == 10
    r = _train(base + ["--ckpt-dir", str(split)])
    assert r.returncode == 0 and "resumed from" in r.stdout, r.stderr
    a, b = _load(whole), _load(split)
    assert a["it"] == b["it"] == 20
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    # and the dropout stream is seeded: a second whole run is the same run
    again = tmp_path / "again"
    assert _train(base + ["--ckpt-dir", str(again)]).returncode == 0
    assert all(torch.equal(a["ema"][k], _load(again)["ema"][k]) for k in a["ema"])


def test_continue_from_the_shipped_manifest_alone(tmp_path):
    """A continued preset starts from public/models/<id>.json and its ONNX file (what a fresh clone
    holds): the ONNX weights become weights and EMA, the manifest's curves start the log."""
    from export.onnx_export import torch_from_onnx
    from export.train import init_from_shipped
    man = json.loads((ROOT / "public/models/h36m-web.json").read_text())
    preset = get_preset("h36m-web-5")
    assert preset.train.init_from == man["training"]["preset"] and preset.train.restart == man["training"]["iterations"]
    ck = tmp_path / "run"
    init_from_shipped(ck, ROOT / "public/models/h36m-web.json", preset, params=man["params"], seed=0)
    st = _load(ck)
    net = torch_from_onnx(ROOT / "public/models/h36m-web.fp16.onnx", preset)   # the fp32 file is not committed: the same weights
    assert st["it"] == 90_000 and st["opt"]["state"] == {}
    assert all(torch.equal(st["model"][k], v) and torch.equal(st["ema"][k], v) for k, v in net.state_dict().items())
    rows = [json.loads(l) for l in (ck / "log.jsonl").read_text().splitlines()]
    curve = [r for r in rows if r.get("kind") == "curve"]
    assert curve[-1]["it"] == 90_000 and curve[-1]["ADE"] == man["training"]["learning_curve"][-1]["ADE"]
    assert max(r["wall_h"] for r in rows if "loss" in r) == pytest.approx(man["training"]["wall_clock_hours"], abs=1e-3)
    cfg = json.loads((ck / "config.json").read_text())
    assert cfg["init_from"]["sha256"] == man["sha256"]
    # a manifest of another preset or iteration is refused
    with pytest.raises(ValueError, match="needs h36m-web-3 at iteration 90000"):
        init_from_shipped(tmp_path / "other", ROOT / "public/models/humaneva-web.json", preset, params=1, seed=0)


def test_torchrun_two_gloo_processes_stay_equal_and_resume(tmp_path):
    data = synthetic_h36m(tmp_path / "data")
    ck = tmp_path / "ddp"
    base = ["--preset", "tiny-test", "--data", str(data), "--ckpt-dir", str(ck), "--device", "cpu"]
    r = _train(base + ["--iterations", "10"], nproc=2)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "2 process(es) on cpu: effective batch 16 (8 per process)" in r.stdout
    st = _load(ck)
    assert st["world_size"] == 2 and len(st["ranks"]) == 2 and st["it"] == 10
    # each rank drew its own batches: their stream states differ
    assert st["ranks"][0]["np_rng"] != st["ranks"][1]["np_rng"]
    assert "ranks equal: 2 processes" in r.stdout          # each rank compared its weights with rank 0's
    r = _train(base, nproc=2)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "resumed from" in r.stdout and "ranks equal: 2 processes" in r.stdout
    assert _load(ck)["it"] == 20
