"""fp16 / int8 variants of an exported net: valid ONNX files, same contract, close outputs."""
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest

from export.config import get_preset
from export.model import TransLinear, randomize_
from export.onnx_export import example_inputs, export_onnx
from export.quantize import to_fp16, to_int8


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    p = get_preset("tiny-test")
    net = randomize_(TransLinear(p.model, p.dataset.n_pre, p.dataset.channels), seed=3, std=0.04).eval()
    d = tmp_path_factory.mktemp("variants")
    src = d / "m.onnx"
    export_onnx(net, p, src)
    to_fp16(src, d / "m.fp16.onnx", min_size=16)
    to_int8(src, d / "m.int8.onnx")
    return p, d


def run(path: Path, feeds):
    s = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in s.get_inputs()] == ["x_t", "t", "cond", "cond_mask"]
    return s.run(["eps"], feeds)[0]


def test_variants_are_smaller_and_close(exported):
    p, d = exported
    x, t, c, m = example_inputs(p, B=5, seed=9)
    feeds = {"x_t": x.numpy(), "t": t.numpy(), "cond": c.numpy(), "cond_mask": m.numpy()}
    ref = run(d / "m.onnx", feeds)
    size = (d / "m.onnx").stat().st_size
    f16 = run(d / "m.fp16.onnx", feeds)
    i8 = run(d / "m.int8.onnx", feeds)
    # the tiny graph is half structure; the shipped 3.8M-parameter model halves (15.8 -> 8.2 MB)
    assert (d / "m.fp16.onnx").stat().st_size < 0.85 * size
    assert (d / "m.int8.onnx").stat().st_size < size
    scale = np.abs(ref).max()
    assert np.abs(f16 - ref).max() < 1e-2 * scale           # fp16 weights: ~1e-3 relative
    assert np.abs(f16 - ref).max() > 0                       # and it really changed the weights
    assert np.corrcoef(i8.ravel(), ref.ravel())[0, 1] > 0.99  # int8: coarser, still the same function


def test_quantize_keeps_a_variants_rows_only_for_the_same_file(exported, tmp_path):
    """A variant manifest left by another model must not lend its numbers to the new file."""
    import json
    import shutil

    from export.onnx_export import manifest_for
    from export.quantize import main as quantize_main
    p, d = exported
    src = tmp_path / "m.onnx"
    shutil.copy(d / "m.onnx", src)
    src.with_suffix(".json").write_text(json.dumps(manifest_for(p, src, 1, {}, [])))
    stale = {"sha256": "0" * 64, "metrics": [{"sampler": "ddim", "steps": 10, "ADE": 0.1}]}
    (tmp_path / "m.fp16.json").write_text(json.dumps(stale))
    assert quantize_main(["--model", str(src), "--dtypes", "fp16"]) == 0
    assert json.loads((tmp_path / "m.fp16.json").read_text())["metrics"] == []
    fresh = json.loads((tmp_path / "m.fp16.json").read_text())
    (tmp_path / "m.fp16.json").write_text(json.dumps({**fresh, "metrics": stale["metrics"]}))
    assert quantize_main(["--model", str(src), "--dtypes", "fp16"]) == 0          # same file: rows stay
    assert json.loads((tmp_path / "m.fp16.json").read_text())["metrics"] == stale["metrics"]
