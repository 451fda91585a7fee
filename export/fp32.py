"""The fp32 ONNX file of a shipped model, regenerated from its fp16 file (the fp32 files are not
committed: the app loads fp16 by default and int8 as the small variant):

    python -m export.fp32 --model public/models/h36m-web.fp16.onnx      # writes public/models/h36m-web.onnx

Every float16 initializer `<name>__fp16` (export.quantize's fp16 layout: a Cast to float32 after
each) becomes the float32 initializer `<name>` and its Cast goes, so the file has the exporter's
graph and state_dict names with the fp16-rounded weights. The fp16 file computes in float32 too
(the casts fold at load), so the two give the same eps up to the kernels' summation order. The
output is byte-for-byte deterministic: the base manifest (<id>.json) records its sha256 and bytes,
and `--check` only verifies that a regenerated file matches it.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

SUFFIX = "__fp16"


def upcast_model(src: Path):
    """The ModelProto of `src` with its fp16 initializers upcast and their Casts removed."""
    import onnx
    from onnx import numpy_helper
    m = onnx.load(str(src))
    g = m.graph
    casts = {n.input[0]: n for n in g.node if n.op_type == "Cast" and n.input and n.input[0].endswith(SUFFIX)}
    inits = []
    for init in g.initializer:
        if init.name.endswith(SUFFIX):
            cast = casts.get(init.name)
            if cast is None or cast.output[0] != init.name[:-len(SUFFIX)]:
                raise ValueError(f"{src}: fp16 initializer {init.name} without its Cast to {init.name[:-len(SUFFIX)]}")
            inits.append(numpy_helper.from_array(numpy_helper.to_array(init).astype(np.float32), cast.output[0]))
        else:
            inits.append(init)
    del g.initializer[:]
    g.initializer.extend(inits)
    keep = [n for n in g.node if n not in casts.values()]
    del g.node[:]
    g.node.extend(keep)
    onnx.checker.check_model(m)
    return m


def regenerate(src: Path, dst: Path) -> dict:
    """Write the fp32 file `dst` from the fp16 file `src`; returns its sha256 and bytes."""
    import onnx
    onnx.save(upcast_model(src), str(dst))
    b = dst.read_bytes()
    return {"onnx": str(dst), "sha256": hashlib.sha256(b).hexdigest(), "bytes": len(b)}


def fp16_path(model: Path) -> Path:
    """public/models/<id>.onnx or <id>.json or <id>.fp16.onnx -> the fp16 file public/models/<id>.fp16.onnx."""
    stem = model.name.split(".")[0]
    return model.with_name(f"{stem}.fp16.onnx")


def ensure_fp32(model: Path) -> Path:
    """The fp32 file `public/models/<id>.onnx`, regenerated from `<id>.fp16.onnx` when absent or stale
    (its sha256 differs from the base manifest's). For tests and scripts that need the fp32 file."""
    stem = model.name.split(".")[0]
    dst = model.with_name(f"{stem}.onnx")
    man_path = dst.with_suffix(".json")
    want = json.loads(man_path.read_text()).get("sha256") if man_path.exists() else None
    if dst.exists() and (want is None or hashlib.sha256(dst.read_bytes()).hexdigest() == want):
        return dst
    src = fp16_path(dst)
    if not src.exists():
        raise FileNotFoundError(f"neither {dst} nor its fp16 file {src} exists")
    got = regenerate(src, dst)
    if want is not None and got["sha256"] != want:
        raise ValueError(f"{dst} regenerated from {src.name} has sha256 {got['sha256'][:12]}..., "
                         f"the manifest {man_path.name} says {want[:12]}... (another onnx version?)")
    return dst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True, help="public/models/<id>.fp16.onnx (or <id>.onnx / <id>.json: its fp16 file)")
    ap.add_argument("--out", help="default: public/models/<id>.onnx beside it")
    ap.add_argument("--check", action="store_true", help="fail unless the result matches the base manifest's sha256")
    args = ap.parse_args(argv)
    src = fp16_path(Path(args.model))
    if not src.exists():
        print(f"error: no fp16 file {src}", file=sys.stderr)
        return 2
    stem = src.name.split(".")[0]
    dst = Path(args.out) if args.out else src.with_name(f"{stem}.onnx")
    got = regenerate(src, dst)
    man_path = src.with_name(f"{stem}.json")
    if args.check:
        want = json.loads(man_path.read_text()).get("sha256") if man_path.exists() else None
        if got["sha256"] != want:
            print(f"error: {dst} has sha256 {got['sha256']}, {man_path} says {want}", file=sys.stderr)
            return 1
    print(json.dumps(got))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
