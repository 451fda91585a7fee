"""export.evaluate resolves its defaults into the row and leaves the parsed arguments as they are."""
import copy
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.data
def test_evaluate_leaves_its_arguments_alone(humaneva_protocol):
    from export.evaluate import evaluate
    args = types.SimpleNamespace(model=str(ROOT / "public" / "models" / "humaneva-web.fp16.onnx"), dataset="humaneva",
                                 samples=2, steps=5, sampler=None, grid=None, every=40, baseline=None, seed=1,
                                 threads=1, batch_windows=8, data=None, x0_clip=None)
    before = copy.deepcopy(vars(args))
    row = evaluate(args)
    assert vars(args) == before
    assert row["sampler"] in ("ddim", "dpmpp") and row["grid"] in ("uniform", "quadratic", "linear", "signal")
