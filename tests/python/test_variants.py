"""fp16 / int8 variants of an exported net: valid ONNX files, same contract, close outputs; the fp32
file regenerated from the fp16 one (export/fp32.py)."""
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest

from export.config import get_preset
from export.model import TransLinear, randomize_
from export.onnx_export import example_inputs, export_onnx
from export.quantize import to_fp16, to_int8_blocks, to_int8_dynamic, to_int8_static, to_int8_weights


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    p = get_preset("tiny-test")
    net = randomize_(TransLinear(p.model, p.dataset.n_pre, p.dataset.channels), seed=3, std=0.04).eval()
    d = tmp_path_factory.mktemp("variants")
    src = d / "m.onnx"
    export_onnx(net, p, src)
    to_fp16(src, d / "m.fp16.onnx", min_size=16)
    to_int8_dynamic(src, d / "m.int8.onnx")
    # static QDQ, calibrated on feeds like the sampler's (here: random, at a spread of timesteps)
    g = np.random.default_rng(0)
    L, C = p.dataset.n_pre, p.dataset.channels
    feeds = [{"x_t": g.standard_normal((4, L, C)).astype(np.float32), "t": np.full(4, t, np.int64),
              "cond": g.standard_normal((4, L, C)).astype(np.float32), "cond_mask": np.ones(4, np.float32)}
             for t in (999, 700, 400, 100, 10)]
    to_int8_static(src, d / "m.int8s.onnx", {}, feeds=feeds)
    to_int8_weights(src, d / "m.int8w.onnx")
    to_int8_blocks(src, d / "m.int8b.onnx", block=8)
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
    i8s = run(d / "m.int8s.onnx", feeds)
    i8w = run(d / "m.int8w.onnx", feeds)
    # the tiny graph is half structure; the shipped 3.8M-parameter model halves (15.8 -> 8.2 MB)
    assert (d / "m.fp16.onnx").stat().st_size < 0.85 * size
    assert (d / "m.int8.onnx").stat().st_size < size
    scale = np.abs(ref).max()
    assert np.abs(f16 - ref).max() < 1e-2 * scale           # fp16 weights: ~1e-3 relative
    assert np.abs(f16 - ref).max() > 0                       # and it really changed the weights
    assert np.corrcoef(i8.ravel(), ref.ravel())[0, 1] > 0.99  # int8: coarser, still the same function
    assert np.corrcoef(i8s.ravel(), ref.ravel())[0, 1] > 0.99
    # weight-only: per-channel int8 weights, float activations: closer than either
    assert 0 < np.abs(i8w - ref).max() < min(np.abs(i8 - ref).max(), np.abs(i8s - ref).max())
    assert np.abs(i8s - ref).max() > 0


def test_blockwise_int8_is_closer_than_per_channel_and_folds_to_float(exported):
    """Block-wise weight-only int8: int8 weights with a scale per 8 input rows, rebuilt by Cast / Mul /
    Reshape (no DequantizeLinear), which onnxruntime folds at load; closer to fp32 than one scale per
    output column."""
    import onnx
    p, d = exported
    x, t, c, m = example_inputs(p, B=5, seed=9)
    feeds = {"x_t": x.numpy(), "t": t.numpy(), "cond": c.numpy(), "cond_mask": m.numpy()}
    ref = run(d / "m.onnx", feeds)
    i8w = run(d / "m.int8w.onnx", feeds)
    i8b = run(d / "m.int8b.onnx", feeds)
    assert 0 < np.abs(i8b - ref).max() < np.abs(i8w - ref).max()
    g = onnx.load(str(d / "m.int8b.onnx")).graph
    assert not any(n.op_type == "DequantizeLinear" for n in g.node)
    int8 = [i for i in g.initializer if i.data_type == onnx.TensorProto.INT8]
    assert len(int8) >= 4 and all(len(i.dims) == 3 for i in int8)
    # every weight product's B is rebuilt from int8: no float matrix is left beside them
    floats = [i for i in g.initializer if i.data_type == onnx.TensorProto.FLOAT and len(i.dims) == 2 and min(i.dims) > 1]
    assert floats == []
    so = ort.SessionOptions()
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
    so.optimized_model_filepath = str(d / "folded.onnx")
    ort.InferenceSession(str(d / "m.int8b.onnx"), so, providers=["CPUExecutionProvider"])
    folded = onnx.load(str(d / "folded.onnx")).graph
    assert not any(n.op_type in ("Cast", "Mul", "Reshape") and n.name.endswith(("__castq", "__mul", "__reshape")) for n in folded.node)


def test_static_int8_is_qdq_with_float_attention(exported):
    """Static int8: QuantizeLinear/DequantizeLinear around the weight products, per-channel weights,
    and attention's activation x activation products left in float."""
    import onnx
    _, d = exported
    m = onnx.load(str(d / "m.int8s.onnx"))
    ops = [n.op_type for n in m.graph.node]
    assert "QuantizeLinear" in ops and "DequantizeLinear" in ops
    inits = {i.name: i for i in m.graph.initializer}
    per_channel = [n for n in m.graph.node if n.op_type == "DequantizeLinear" and n.input[0] in inits
                   and inits[n.input[0]].data_type == onnx.TensorProto.INT8 and len(inits[n.input[1]].dims) == 1
                   and inits[n.input[1]].dims[0] > 1]
    assert per_channel, "no per-channel int8 weight"
    prod = {o: n for n in m.graph.node for o in n.output}
    att = [n for n in m.graph.node if n.op_type == "MatMul"
           and not any(i in prod and prod[i].op_type == "DequantizeLinear" and prod[i].input[0] in inits for i in n.input)]
    assert att, "the attention products should stay float"


def test_fp32_regenerated_from_fp16(exported, tmp_path):
    """export/fp32.py: the fp16 file's weights upcast under the exporter's names, the Casts gone;
    byte-for-byte the same file on every run, the same eps as the fp16 file, and torch_from_onnx
    reads the fp16 file as the same net."""
    import onnx

    from export.fp32 import regenerate
    from export.onnx_export import torch_from_onnx
    p, d = exported
    a = regenerate(d / "m.fp16.onnx", tmp_path / "a.onnx")
    b = regenerate(d / "m.fp16.onnx", tmp_path / "b.onnx")
    assert a["sha256"] == b["sha256"] and a["bytes"] == b["bytes"]
    names = lambda f: sorted(i.name for i in onnx.load(str(f)).graph.initializer)    # noqa: E731
    assert names(tmp_path / "a.onnx") == names(d / "m.onnx")
    ops = lambda f: sorted(n.op_type for n in onnx.load(str(f)).graph.node)          # noqa: E731
    assert ops(tmp_path / "a.onnx") == ops(d / "m.onnx")                 # the fp16 Casts are gone, nothing else
    x, t, c, m = example_inputs(p, B=3, seed=4)
    feeds = {"x_t": x.numpy(), "t": t.numpy(), "cond": c.numpy(), "cond_mask": m.numpy()}
    assert np.abs(run(tmp_path / "a.onnx", feeds) - run(d / "m.fp16.onnx", feeds)).max() <= 1e-5
    n16, n32 = torch_from_onnx(d / "m.fp16.onnx", p), torch_from_onnx(tmp_path / "a.onnx", p)
    for k, v in n32.state_dict().items():
        assert np.array_equal(v.numpy(), n16.state_dict()[k].numpy()), k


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
