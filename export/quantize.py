"""Smaller variants of a shipped model:

    python -m export.quantize --model public/models/h36m-web.onnx

- fp16: weights stored as float16 with a Cast to float32 after each (the graph
  computes in float32; onnxruntime folds the casts at load time). Half the size.
- int8 (`--int8 blocks`, the default and the shipped file): block-wise weight-only
  int8 (a fp16 scale per 32 input rows of each output column), rebuilt as float32
  weights by onnxruntime at load: half the fp16 size, fp32's accuracy and speed.
- int8 `--int8 dynamic`: onnxruntime's dynamic quantization (per-channel int8
  weights, activations quantized at run time; MatMulInteger), about a quarter the
  size, faster, +6.3% ADE on H36M.
- int8 `--int8 static`: onnxruntime's static QDQ quantization, calibrated on TRAINING windows:
  per-channel symmetric int8 weights and per-tensor uint8 activations for the
  weight matrix products (MatMul / Gemm with a constant weight; attention's
  activation x activation products stay float), with the activation ranges
  taken from the network's inputs along the default sampler's own trajectories
  (DDIM at the manifest's steps, grid and x0 clip) on windows drawn from the
  training split. onnxruntime fuses each DequantizeLinear -> MatMul ->
  QuantizeLinear group into an integer kernel at load.
- int8 `--int8 weights`: weight-only QDQ (per-output-channel int8 weights, float
  activations).
docs/performance.md has what each costs in accuracy and speed.

Each variant is written beside the model as <id>.<dtype>.onnx with its own full
manifest <id>.<dtype>.json (so the app, the CLI and export.evaluate take it like
any model), and listed under "variants" in the base manifest. After the fp16
file, the fp32 file is replaced by the fp16 weights upcast (export/fp32.py), so
that what the base manifest describes can be regenerated from the fp16 file the
repository ships (the fp32 file itself is not committed); int8 is made from it.
"""
from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np
import onnx
from onnx import helper, numpy_helper


def to_fp16(src: Path, dst: Path, min_size: int = 1024) -> None:
    m = onnx.load(str(src))
    g = m.graph
    new_inits, casts = [], []
    for init in g.initializer:
        a = numpy_helper.to_array(init)
        if a.dtype == np.float32 and a.size >= min_size:
            h = numpy_helper.from_array(a.astype(np.float16), init.name + "__fp16")
            new_inits.append(h)
            casts.append(helper.make_node("Cast", [h.name], [init.name], to=onnx.TensorProto.FLOAT,
                                          name=init.name + "__cast"))
        else:
            new_inits.append(init)
    _save_with(m, dst, new_inits, casts)


def _basic_optimized(src: Path, tmp: Path) -> Path:
    """The model after onnxruntime's basic (portable) optimizations: the exporter's weight
    transposes folded, so MatMul weights are plain initializers to quantize."""
    import onnxruntime as ort
    opt = tmp / "opt.onnx"
    so = ort.SessionOptions()
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
    so.optimized_model_filepath = str(opt)
    ort.InferenceSession(str(src), so, providers=["CPUExecutionProvider"])
    m = onnx.load(str(opt))
    del m.graph.value_info[:]
    onnx.save(m, str(opt))
    return opt


def to_int8_dynamic(src: Path, dst: Path) -> None:
    import tempfile

    from onnxruntime.quantization import QuantType, quantize_dynamic
    with tempfile.TemporaryDirectory() as tmp:
        opt = _basic_optimized(src, Path(tmp))
        quantize_dynamic(str(opt), str(dst), weight_type=QuantType.QInt8, per_channel=True)


def _weight_products(m) -> dict[str, bool]:
    """The constant B of every MatMul / Gemm in `m`, by initializer name: True when it is stored
    transposed (Gemm transB = 1, [out, in]), else False ([in, out])."""
    inits = {i.name for i in m.graph.initializer}
    out = {}
    for n in m.graph.node:
        if n.op_type in ("MatMul", "Gemm") and len(n.input) > 1 and n.input[1] in inits:
            out[n.input[1]] = n.op_type == "Gemm" and any(a.name == "transB" and a.i == 1 for a in n.attribute)
    return out


def _save_with(m, dst: Path, initializers: list, first_nodes: list) -> None:
    """`m` with its initializers replaced and `first_nodes` put before its own nodes, checked and saved."""
    g = m.graph
    del g.initializer[:]
    g.initializer.extend(initializers)
    nodes = list(g.node)
    del g.node[:]
    g.node.extend(first_nodes + nodes)
    onnx.checker.check_model(m)
    onnx.save(m, str(dst))


def to_int8_weights(src: Path, dst: Path) -> None:
    """Weight-only int8: every MatMul / Gemm weight stored as per-output-channel symmetric int8 with a
    DequantizeLinear back to float32 (activations stay float). onnxruntime keeps the DequantizeLinear
    nodes unless the session sets session.disable_quant_qdq = 1, which folds them into float weights at
    load (then it runs at fp32 speed)."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        m = onnx.load(str(_basic_optimized(src, Path(tmp))))
    weights = {k: 0 if t else 1 for k, t in _weight_products(m).items()}      # the output-channel axis of B
    new_inits, dqs = [], []
    for i in m.graph.initializer:
        a = numpy_helper.to_array(i)
        if i.name not in weights or a.ndim != 2 or a.dtype != np.float32:
            new_inits.append(i)
            continue
        axis = weights[i.name]
        amax = np.abs(a).max(axis=1 - axis)
        scale = np.where(amax > 0, amax / 127.0, 1.0).astype(np.float32)
        q = np.clip(np.round(a / np.expand_dims(scale, 1 - axis)), -127, 127).astype(np.int8)
        new_inits += [numpy_helper.from_array(q, i.name + "__int8"), numpy_helper.from_array(scale, i.name + "__scale")]
        dqs.append(helper.make_node("DequantizeLinear", [i.name + "__int8", i.name + "__scale"], [i.name], axis=axis,
                                    name=i.name + "__dq"))
    _save_with(m, dst, new_inits, dqs)


def to_int8_blocks(src: Path, dst: Path, block: int = 32) -> None:
    """Block-wise weight-only int8: each MatMul / Gemm weight stored as int8 with one fp16 scale per
    `block` consecutive input rows of each output column (symmetric, 127 levels), and rebuilt in the
    graph as Reshape(Cast(q) * Cast(scale)). Every input of that subgraph is a constant, so
    onnxruntime folds it into a float32 weight at load: the file is about half the fp16 one, the session
    computes as the fp32 file does (fp32 speed), and the rounding error is one block's range, not one
    column's. A weight whose input size `block` does not divide keeps per-column scales."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        m = onnx.load(str(_basic_optimized(src, Path(tmp))))
    weights = _weight_products(m)
    new_inits, nodes = [], []
    for i in m.graph.initializer:
        a = numpy_helper.to_array(i)
        if i.name not in weights or a.ndim != 2 or a.dtype != np.float32:
            new_inits.append(i)
            continue
        w = a.T if weights[i.name] else a                      # [in, out]
        n_in, n_out = w.shape
        bs = block if n_in % block == 0 else n_in
        blocks = w.reshape(n_in // bs, bs, n_out)
        amax = np.abs(blocks).max(axis=1, keepdims=True)
        scale = np.where(amax > 0, amax / 127.0, 1.0).astype(np.float16)
        q = np.clip(np.round(blocks / scale.astype(np.float32)), -127, 127).astype(np.int8)
        if weights[i.name]:                                    # Gemm transB: stored [out, in], blocks along in
            q, scale, shape = q.transpose(2, 0, 1), scale.transpose(2, 0, 1), (n_out, n_in)
        else:
            shape = (n_in, n_out)
        k = i.name
        new_inits += [numpy_helper.from_array(q, k + "__int8"), numpy_helper.from_array(scale, k + "__scale16"),
                      numpy_helper.from_array(np.array(shape, np.int64), k + "__shape")]
        nodes += [helper.make_node("Cast", [k + "__int8"], [k + "__qf"], to=onnx.TensorProto.FLOAT, name=k + "__castq"),
                  helper.make_node("Cast", [k + "__scale16"], [k + "__scale"], to=onnx.TensorProto.FLOAT, name=k + "__casts"),
                  helper.make_node("Mul", [k + "__qf", k + "__scale"], [k + "__blocks"], name=k + "__mul"),
                  helper.make_node("Reshape", [k + "__blocks", k + "__shape"], [k], name=k + "__reshape")]
    _save_with(m, dst, new_inits, nodes)


def calibration_feeds(src: Path, man: dict, data=None, windows: int = 64, samples: int = 5, seed: int = 1234,
                      batch_windows: int = 64) -> list[dict]:
    """The network's inputs along the default sampler's trajectories on `windows` windows drawn
    (seeded) from the TRAINING split, `samples` samples each: one feed dict per network call.
    The test split is never read (load_protocol splits by subject; only `train` is used)."""
    import torch

    from .config import DATASETS, get_preset
    from .data import TrainSampler, load_protocol
    from .diffusion import clip_radius
    from .ort_net import OrtNet
    from .predict import iter_predict_windows
    cfg = DATASETS[man["dataset"]]
    preset = get_preset(man.get("training", {}).get("preset") or f"{man['dataset']}-web")
    train, _ = load_protocol(cfg, data)
    obs = TrainSampler(train, cfg.n_frames, seed).batch(windows, augment=False)[:, :cfg.t_his]
    net = OrtNet(src, 2)
    feeds: list[dict] = []

    def recording(x, t, cond, cond_mask):
        f32 = lambda a: np.ascontiguousarray(a.numpy(), dtype=np.float32)    # noqa: E731
        feeds.append({"x_t": f32(x), "t": t.numpy().astype(np.int64), "cond": f32(cond), "cond_mask": f32(cond_mask)})
        return net(x, t, cond, cond_mask)

    clip = man.get("x0_clip")
    radius = clip_radius(man["parents"], man["bone_lengths"], float(clip)) if clip else None
    with torch.no_grad():
        for _ in iter_predict_windows(recording, preset, obs, samples, man["default_steps"], seed=seed,
                                      sampler=man.get("default_sampler", "ddim"), batch_windows=batch_windows,
                                      mod_test=man.get("mod_test", preset.mod_test),
                                      grid=man.get("default_grid", "uniform"), clip_radius=radius,
                                      cond_per=man.get("cond_per", "window")):
            pass
    return feeds


def to_int8_static(src: Path, dst: Path, man: dict, data=None, method: str = "minmax", windows: int = 64,
                   exclude: tuple[str, ...] = (), feeds: list[dict] | None = None) -> None:
    """Static QDQ int8 (see the module doc). `exclude`: node names kept in float; `feeds`: the
    calibration inputs (default: `calibration_feeds` on `windows` training windows)."""
    import tempfile

    from onnxruntime.quantization import (CalibrationDataReader, CalibrationMethod, QuantFormat, QuantType,
                                          quantize_static)
    if feeds is None:
        feeds = calibration_feeds(src, man, data, windows)

    class Reader(CalibrationDataReader):
        def __init__(self):
            self.it = iter(feeds)

        def get_next(self):
            return next(self.it, None)

    methods = {"minmax": CalibrationMethod.MinMax, "percentile": CalibrationMethod.Percentile,
               "entropy": CalibrationMethod.Entropy}
    with tempfile.TemporaryDirectory() as tmp:
        opt = _basic_optimized(src, Path(tmp))
        quantize_static(str(opt), str(dst), Reader(), quant_format=QuantFormat.QDQ,
                        op_types_to_quantize=["MatMul", "Gemm"], per_channel=True,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        calibrate_method=methods[method], nodes_to_exclude=list(exclude),
                        extra_options={"MatMulConstBOnly": True, "WeightSymmetric": True,
                                       "CalibPercentile": 99.999})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True, help="public/models/<id>.onnx (fp32; regenerated from <id>.fp16.onnx when absent)")
    ap.add_argument("--dtypes", default="fp16,int8")
    ap.add_argument("--int8", default="blocks", choices=["dynamic", "static", "weights", "blocks"],
                    help="int8 method: blocks (the shipped file), dynamic, static (QDQ, calibrated on training windows), "
                         "weights (weight-only QDQ), blocks (weight-only, a scale per --block input rows, folded to "
                         "float at load); docs/performance.md compares them")
    ap.add_argument("--block", type=int, default=32, help="rows per scale for --int8 blocks (default 32)")
    ap.add_argument("--data", help="data folder for the calibration windows (default: $HUMANMAC_DATA or ../shared/data)")
    ap.add_argument("--calib-windows", type=int, default=64, help="training windows for the calibration (default 64)")
    ap.add_argument("--calib-method", default="percentile", choices=["minmax", "percentile", "entropy"])
    ap.add_argument("--float-nodes", default="", help="comma-separated node names kept in float (static int8)")
    args = ap.parse_args(argv)
    from .fp32 import ensure_fp32, regenerate
    src = Path(args.model)
    man_path = src.with_suffix(".json")
    man = json.loads(man_path.read_text())
    dtypes = args.dtypes.split(",")
    if not src.exists():
        ensure_fp32(src)
    variants = [v for v in man.get("variants", []) if v["dtype"] not in dtypes]
    for dt in sorted(dtypes, key=lambda d: d != "fp16"):       # fp16 first: the fp32 file is then its upcast
        dst = src.with_name(f"{src.stem}.{dt}.onnx")
        if dt == "fp16":
            to_fp16(src, dst)
            # the fp32 file becomes the fp16 weights upcast, which anyone can regenerate from the shipped
            # fp16 file (python -m export.fp32); the base manifest describes that file
            got = regenerate(dst, src)
            if got["sha256"] != man.get("sha256"):
                man.update(sha256=got["sha256"], bytes=got["bytes"])
                man["metrics"] = [r for r in man.get("metrics", []) if r.get("onnx_sha256") == got["sha256"]]
            man["fp32"] = {"from": dst.name, "command": f"python -m export.fp32 --model {dst.as_posix()}",
                           "note": "not committed: the fp16 file's weights upcast to float32"}
        elif dt == "int8" and args.int8 == "dynamic":
            to_int8_dynamic(src, dst)
        elif dt == "int8" and args.int8 == "weights":
            to_int8_weights(src, dst)
        elif dt == "int8" and args.int8 == "blocks":
            to_int8_blocks(src, dst, args.block)
        elif dt == "int8":
            exclude = tuple(n for n in args.float_nodes.split(",") if n)
            to_int8_static(src, dst, man, args.data, method=args.calib_method, windows=args.calib_windows,
                           exclude=exclude)
        else:
            raise SystemExit(f"error: unknown dtype {dt!r}; valid: fp16, int8")
        b = dst.read_bytes()
        v = {"id": f"{man['id']}.{dt}", "dtype": dt, "onnx": dst.name,
             "sha256": hashlib.sha256(b).hexdigest(), "bytes": len(b)}
        variants.append(v)
        vm = {k: val for k, val in man.items() if k not in ("variants", "metrics", "fp32")}
        vm.update(id=v["id"], onnx=v["onnx"], sha256=v["sha256"], bytes=v["bytes"], dtype=dt, variant_of=man["id"],
                  metrics=[])
        if dt == "int8":
            vm["quantization"] = ({"method": "dynamic", "weights": "int8 per channel", "activations": "uint8, at run time"}
                                  if args.int8 == "dynamic" else
                                  {"method": "weight-only QDQ", "weights": "int8 per output channel, symmetric",
                                   "activations": "float32"}
                                  if args.int8 == "weights" else
                                  {"method": "weight-only, block-wise", "weights": f"int8, a fp16 scale per {args.block} input rows of each output column, symmetric",
                                   "activations": "float32 (the weights are rebuilt in float32 at load)"}
                                  if args.int8 == "blocks" else
                                  {"method": "static QDQ", "weights": "int8 per channel, symmetric",
                                   "activations": f"uint8 per tensor, calibrated ({args.calib_method})",
                                   "calibration": f"{args.calib_windows} training windows x 5 samples along the default sampler",
                                   "float_nodes": list(exclude)})
        vpath = dst.with_suffix(".json")
        prev = json.loads(vpath.read_text()) if vpath.exists() else {}
        if prev.get("sha256") == v["sha256"]:    # rows measured on this very file (else: another model's)
            vm["metrics"] = prev.get("metrics", [])
        vpath.write_text(json.dumps(vm, indent=1) + "\n")
        print(json.dumps(v))
    man["variants"] = sorted(variants, key=lambda v: v["dtype"])
    man_path.write_text(json.dumps(man, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
