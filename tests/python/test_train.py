"""The training schedule and the continued-run (init_from) path of export.train."""
import json

import pytest
import torch

from export.config import get_preset
from export.train import lr_at, main as train_main


def test_reference_like_schedule_warmup_and_halvings():
    p = get_preset("h36m-web")
    assert lr_at(0, p) == pytest.approx(1e-3 / 500)
    assert lr_at(499, p) == pytest.approx(1e-3)
    assert lr_at(15_999, p) == pytest.approx(1e-3)
    assert lr_at(16_000, p) == pytest.approx(5e-4)
    assert lr_at(22_500, p) == pytest.approx(1e-3 / 16)


def test_continued_schedule_counts_from_its_restart():
    p = get_preset("h36m-web-2")
    assert p.train.restart == 23_000 and p.train.init_from == "h36m-web"
    assert lr_at(23_000, p) == pytest.approx(4e-4 / 300)        # warm-up again, from the parent's end
    assert lr_at(23_300, p) == pytest.approx(4e-4)
    assert lr_at(36_999, p) == pytest.approx(4e-4)
    assert lr_at(37_000, p) == pytest.approx(2e-4)
    assert lr_at(51_999, p) == pytest.approx(4e-4 / 16)


def test_continued_run_needs_its_parent(tmp_path, capsys):
    assert train_main(["--preset", "h36m-web-2", "--ckpt-dir", str(tmp_path / "run"), "--data", str(tmp_path)]) == 2
    assert "--init-from" in capsys.readouterr().err
