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


def test_an_unknown_grid_is_refused_with_the_valid_ones(capsys):
    from export.evaluate import main
    with pytest.raises(SystemExit) as e:
        main(["--dataset", "h36m", "--grid", "cubic"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "unknown time grid 'cubic'" in err and "signal" in err and "0,658,991" in err


@pytest.mark.data
def test_a_grid_of_points_samples_on_those_points(humaneva_protocol):
    """A grid given as points samples on exactly those timesteps: the points of the 2-step linear grid give
    its row, other points another row, and a grid with the wrong count of points is one clear line."""
    from export.evaluate import evaluate
    base = dict(model=str(ROOT / "public" / "models" / "humaneva-web.fp16.onnx"), dataset="humaneva", samples=2,
                sampler="ddim", every=40, baseline=None, seed=1, threads=1, batch_windows=8, data=None, x0_clip=None)
    pts = evaluate(types.SimpleNamespace(**base, steps=2, grid="0,495,991"))
    lin = evaluate(types.SimpleNamespace(**base, steps=2, grid="linear"))          # linear 2 steps: 0, 496, 991
    assert pts["grid"] == "0,495,991" and pts["steps"] == 2
    assert pts["ADE"] != lin["ADE"]
    same = evaluate(types.SimpleNamespace(**base, steps=2, grid="0,496,991"))
    assert same["ADE"] == lin["ADE"] and same["APD"] == lin["APD"]
    with pytest.raises(SystemExit, match="strictly increasing points"):
        evaluate(types.SimpleNamespace(**base, steps=3, grid="0,495,991"))
