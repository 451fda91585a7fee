"""Smaller variants of a shipped model:

    python -m export.quantize --model public/models/h36m-web.onnx

- fp16: weights stored as float16 with a Cast to float32 after each (the graph
  computes in float32; onnxruntime folds the casts at load time). Half the size.
- int8: onnxruntime's dynamic quantization (per-channel int8 weights,
  activations quantized at run time; MatMulInteger), about a quarter the size.

Each variant is written beside the model as <id>.<dtype>.onnx with its own full
manifest <id>.<dtype>.json (so the app, the CLI and export.evaluate take it like
any model), and listed under "variants" in the base manifest.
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
    del g.initializer[:]
    g.initializer.extend(new_inits)
    nodes = list(g.node)
    del g.node[:]
    g.node.extend(casts + nodes)
    onnx.checker.check_model(m)
    onnx.save(m, str(dst))


def to_int8(src: Path, dst: Path) -> None:
    import tempfile

    import onnxruntime as ort
    from onnxruntime.quantization import QuantType, quantize_dynamic
    with tempfile.TemporaryDirectory() as tmp:
        # let onnxruntime fold the exporter's weight transposes first (basic level keeps
        # the graph portable), so MatMul weights are plain initializers to quantize
        opt = Path(tmp) / "opt.onnx"
        so = ort.SessionOptions()
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
        so.optimized_model_filepath = str(opt)
        ort.InferenceSession(str(src), so, providers=["CPUExecutionProvider"])
        m = onnx.load(str(opt))
        del m.graph.value_info[:]
        onnx.save(m, str(opt))
        quantize_dynamic(str(opt), str(dst), weight_type=QuantType.QInt8, per_channel=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--dtypes", default="fp16,int8")
    args = ap.parse_args(argv)
    src = Path(args.model)
    man_path = src.with_suffix(".json")
    man = json.loads(man_path.read_text())
    variants = [v for v in man.get("variants", []) if v["dtype"] not in args.dtypes.split(",")]
    for dt in args.dtypes.split(","):
        dst = src.with_name(f"{src.stem}.{dt}.onnx")
        {"fp16": to_fp16, "int8": to_int8}[dt](src, dst)
        b = dst.read_bytes()
        v = {"id": f"{man['id']}.{dt}", "dtype": dt, "onnx": dst.name,
             "sha256": hashlib.sha256(b).hexdigest(), "bytes": len(b)}
        variants.append(v)
        vm = {k: val for k, val in man.items() if k not in ("variants", "metrics")}
        vm.update(id=v["id"], onnx=v["onnx"], sha256=v["sha256"], bytes=v["bytes"], dtype=dt, variant_of=man["id"],
                  metrics=[])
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
