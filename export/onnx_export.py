"""Export TransLinear (the EMA weights) to ONNX and write its manifest.

    python -m export.onnx_export --preset h36m-web --ckpt runs/h36m-web/last.pt \
        --out public/models/h36m-web.onnx

The fp32 file is a step on the way, not shipped (git ignores public/models/<id>.onnx):
`python -m export.quantize` makes the fp16 file the app loads and the int8 variant from it, and
replaces it by the fp16 weights upcast (export/fp32.py), which the base manifest then describes.

ONNX contract (the app relies on it exactly): inputs x_t float32 [B, L, C],
t int64 [B] (raw step 0..999), cond float32 [B, L, C], cond_mask float32 [B]
(1 = conditioned); output eps float32 [B, L, C]; B dynamic.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import torch

from .config import Preset, get_preset, preset_names, to_dict
from .data import BONE_LENGTHS, GROUPS, SKELETONS
from .diffusion import cosine_alpha_bar
from .model import TopX0TransLinear, TransLinear, count_parameters

INPUTS = ["x_t", "t", "cond", "cond_mask"]
OUTPUTS = ["eps"]
MANIFEST_FORMAT = 1


def example_inputs(preset: Preset, B: int = 2, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    L, C = preset.dataset.n_pre, preset.dataset.channels
    return (torch.randn(B, L, C, generator=g), torch.randint(0, 1000, (B,), generator=g),
            torch.randn(B, L, C, generator=g), torch.tensor([1.0, 0.0] * (B // 2) + [1.0] * (B % 2)))


def export_onnx(net: TransLinear, preset: Preset, out: Path) -> None:
    net = net.eval()
    out.parent.mkdir(parents=True, exist_ok=True)
    args = example_inputs(preset)
    batch = torch.export.Dim("B", min=1, max=65536)
    shapes = {"x_t": {0: batch}, "t": {0: batch}, "cond": {0: batch}, "cond_mask": {0: batch}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # optimize=False keeps every initializer under its state_dict name, so the
        # file alone rebuilds the PyTorch net (`torch_from_onnx`); onnxruntime folds
        # the weight transposes when it loads the graph.
        prog = torch.onnx.export(net, args, dynamo=True, opset_version=18, input_names=INPUTS,
                                 output_names=OUTPUTS, dynamic_shapes=shapes, external_data=False,
                                 verbose=False, optimize=False)
        prog.save(str(out), external_data=False)
    _drop_stack_traces(out)


def _drop_stack_traces(path: Path) -> None:
    """The exporter records each node's Python stack trace, absolute paths included; without them
    the file depends only on the net and its weights, so a re-export in another checkout is byte-identical."""
    import onnx
    m = onnx.load(str(path))
    for node in m.graph.node:
        keep = [p for p in node.metadata_props if p.key != "pkg.torch.onnx.stack_trace"]
        del node.metadata_props[:]
        node.metadata_props.extend(keep)
    onnx.save(m, str(path))


def torch_from_onnx(path: Path, preset: Preset) -> TransLinear:
    """The PyTorch net whose weights are the ONNX file's initializers: an fp32 export, or its fp16
    variant (export.quantize: `<name>__fp16` initializers, upcast here to float32)."""
    import onnx
    from onnx import numpy_helper
    m = onnx.load(str(path))
    inits = {}
    for i in m.graph.initializer:
        a = numpy_helper.to_array(i)
        if i.name.endswith("__fp16"):
            inits[i.name[:-len("__fp16")]] = a.astype(np.float32)
        else:
            inits[i.name] = a
    net = net_for(preset, inits)
    sd = net.state_dict()
    missing = [k for k in sd if k not in inits]
    if missing:
        raise ValueError(f"{path}: initializers missing for {missing[:3]}... (exported with another layout?)")
    net.load_state_dict({k: torch.from_numpy(np.array(inits[k])) for k in sd})
    return net.eval()


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def manifest_for(preset: Preset, onnx_path: Path, params: int, training: dict, metrics: list,
                 extra: dict | None = None) -> dict:
    cfg = preset.dataset
    joints, parents = SKELETONS[cfg.name]
    m = {
        "format": MANIFEST_FORMAT,
        "id": onnx_path.stem,
        "onnx": onnx_path.name,
        "sha256": sha256(onnx_path),
        "bytes": onnx_path.stat().st_size,
        "dataset": cfg.name,
        "fps": cfg.fps,
        "t_his": cfg.t_his,
        "t_pred": cfg.t_pred,
        "n_pre": cfg.n_pre,
        "channels": cfg.channels,
        "noise_steps": preset.noise_steps,
        "schedule": {"kind": "cosine", "s": 0.008},
        "mod_test": preset.mod_test,
        "joints": joints,
        "parents": parents,
        "groups": GROUPS[cfg.name],
        "bone_lengths": BONE_LENGTHS[cfg.name],
        "switch_frames": cfg.t_pred // 2,
        "late_t": preset.late_t,   # switch: target mask dropped once t <= late_t (reference: 200)
        "default_steps": preset.default_steps,
        "default_sampler": "ddim",
        "default_grid": preset.default_grid,
        "params": params,
        "model": to_dict(preset.model),
        "training": training,
        "metrics": metrics,
    }
    if preset.x0_clip is not None:
        m["x0_clip"] = preset.x0_clip
    if preset.rigid != "off":
        m["rigid"] = preset.rigid
    if preset.cond_per != "window":
        m["cond_per"] = preset.cond_per
    if extra:
        m.update(extra)
    return m


def net_for(preset: Preset, weights) -> TransLinear:
    """An empty net of the layout `weights` (a state_dict or the file's initializers) has: a distilled
    student's (model.TopX0TransLinear, its x0 head from the step its eps_eps table turns 0) or TransLinear."""
    cfg = preset.dataset
    if "x0_out.weight" not in weights:
        return TransLinear(preset.model, cfg.n_pre, cfg.channels)
    top = np.asarray(weights["eps_eps"]) == 0
    return TopX0TransLinear(preset.model, cfg.n_pre, cfg.channels, cosine_alpha_bar(len(top)),
                            int(np.argmax(top)) if top.any() else len(top))


def load_ema(preset: Preset, ckpt: Path) -> TransLinear:
    st = torch.load(ckpt, weights_only=False, map_location="cpu")
    net = net_for(preset, st["ema"])
    net.load_state_dict(st["ema"])
    return net.eval()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", required=True, help=f"one of: {', '.join(preset_names())}")
    ap.add_argument("--ckpt", help="training checkpoint (last.pt); its EMA weights are exported")
    ap.add_argument("--random", action="store_true", help="export random weights (fixtures)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--record", help="training record JSON to put in the manifest")
    args = ap.parse_args(argv)
    try:
        preset = get_preset(args.preset)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.random:
        from .model import randomize_
        net = randomize_(TransLinear(preset.model, preset.dataset.n_pre, preset.dataset.channels)).eval()
    elif args.ckpt:
        net = load_ema(preset, Path(args.ckpt))
    else:
        print("error: give --ckpt or --random", file=sys.stderr)
        return 2
    export_onnx(net, preset, out)
    err = parity(net, out, preset)
    training = json.loads(Path(args.record).read_text()) if args.record else {}
    old = out.with_suffix(".json")
    man = manifest_for(preset, out, count_parameters(net), training, [])
    # the measured rows stay only if the file is the very one they were measured on
    prev = json.loads(old.read_text()) if old.exists() else {}
    if prev.get("sha256") == man["sha256"]:
        man["metrics"] = prev.get("metrics", [])
    old.write_text(json.dumps(man, indent=1) + "\n")
    print(json.dumps({"onnx": str(out), "bytes": man["bytes"], "sha256": man["sha256"], "parity_max_abs": err}))
    return 0


def parity(net: TransLinear, onnx_path: Path, preset: Preset, B: int = 7) -> float:
    import onnxruntime as ort
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    x, t, c, m = example_inputs(preset, B, seed=3)
    with torch.no_grad():
        ref = net(x, t, c, m).numpy()
    got = sess.run(None, {"x_t": x.numpy(), "t": t.numpy(), "cond": c.numpy(), "cond_mask": m.numpy()})[0]
    return float(np.abs(ref - got).max())


if __name__ == "__main__":
    sys.exit(main())
