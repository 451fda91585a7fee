"""Evaluate an exported model (the ONNX file itself, run by onnxruntime) on the
paper's protocol, batched over many windows x samples per network call.

    python -m export.evaluate --model public/models/h36m-web.fp16.onnx --dataset h36m \
        [--samples 50] [--steps S] [--sampler ddim|dpmpp] [--every N] [--first F] [--baseline zero] \
        [--pipeline python|ts]

--pipeline ts scores the product's own pipeline: the TypeScript sampler as the CLI and the app
run it (src/cli/eval-stream.ts, onnxruntime-node), fed the raw world-position windows; python
(the default) runs the PyTorch port of the reference sampler on the same ONNX file.

Prints one JSON line: APD, ADE, FDE, MMADE, MMFDE, windows, seconds (and the
settings). --every N evaluates every Nth test window (N=1: the full test set).
--write-manifest adds the row to the model's manifest, with the command.
"""
from __future__ import annotations

import argparse
from typing import Iterator, Optional
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch

from .config import DATASETS, get_preset
from .data import DataError, load_protocol, world_test_windows
from .diffusion import GRIDS, clip_radius, time_grid
from .metrics import summarize, window_metrics
from .ort_net import OrtNet  # noqa: F401  (re-exported: export.examples and the tests import it from here)
from .predict import iter_predict_windows
from . import rigid as rigid_mod


ROOT = Path(__file__).resolve().parent.parent


def python_noise(seed: int, W: int, K: int, L: int, C: int, steps: int, batch_windows: int) -> Iterator[np.ndarray]:
    """The normals iter_predict_windows draws (torch, per batch: x_T then the steps' completion noise),
    batch by batch, flat float32: what `iter_ts_windows(noise_seed=...)` feeds the TS sampler."""
    g = torch.Generator().manual_seed(seed)
    for s in range(0, W, batch_windows):
        B = min(batch_windows, W - s) * K
        x_T = torch.randn((B, L, C), generator=g)
        z = torch.randn((steps, B, L, C), generator=g)
        yield np.concatenate([x_T.numpy().ravel(), z.numpy().ravel()])


def iter_ts_windows(model: Path, world_obs: np.ndarray, n_frames: int, K: int, steps: int, seed: int, sampler: str,
                    grid: str, x0_clip: bool, batch_windows: int = 64, threads: int = 0,
                    noise_seed: Optional[int] = None, n_pre: int = 0, rigid: str = "off"):
    """The TypeScript pipeline (src/cli/eval-stream.ts) on world observations [W, H, J, 3]: yields
    (first window, samples [Wb, K, N, C] in model space, root-relative as the protocol's windows),
    as iter_predict_windows does. `noise_seed`: the TS sampler takes the Python sampler's noise for that
    seed (python_noise; n_pre needed) instead of its own streams: both pipelines then get the same noise."""
    import subprocess
    import tempfile
    W, H, J, _ = world_obs.shape
    with tempfile.TemporaryDirectory() as tmp:
        obs_path = Path(tmp) / "obs.f32"
        np.ascontiguousarray(world_obs, dtype="<f4").tofile(obs_path)
        cmd = [str(ROOT / "node_modules" / ".bin" / "tsx"), str(ROOT / "src" / "cli" / "eval-stream.ts"),
               "--model", str(model.with_suffix(".json")), "--obs", str(obs_path), "--windows", str(W),
               "--samples", str(K), "--steps", str(steps), "--grid", grid, "--sampler", sampler, "--seed", str(seed),
               "--x0-clip", "on" if x0_clip else "off", "--batch-windows", str(batch_windows),
               "--threads", str(threads or 2), "--rigid", rigid]
        if noise_seed is not None:
            noise_path = Path(tmp) / "noise.f32"
            C = 3 * (J - 1)
            with open(noise_path, "wb") as f:
                for chunk in python_noise(noise_seed, W, K, n_pre, C, steps, batch_windows):
                    f.write(chunk.astype("<f4").tobytes())
            cmd += ["--noise", str(noise_path)]
        err_path = Path(tmp) / "stderr.txt"
        with open(err_path, "wb") as err_f:        # a file, not a pipe: a chatty child never blocks on it
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err_f, cwd=ROOT)

        def failure(what: str) -> RuntimeError:
            err = err_path.read_text(errors="replace").strip()
            return RuntimeError(f"the TS pipeline {what}: {err.splitlines()[-1] if err else 'no message'}")
        done = False
        try:
            while True:
                line = proc.stdout.readline()
                if not line:
                    break
                head = json.loads(line)
                n = head["windows"]
                try:
                    data = np.frombuffer(_read_exact(proc.stdout, 4 * n * K * n_frames * J * 3), dtype="<f4")
                except RuntimeError:
                    proc.wait()
                    raise failure(f"stopped in the middle of a batch (exit {proc.returncode})")
                world = data.reshape(n, K, n_frames, J, 3)
                yield head["start"], (world[..., 1:, :] - world[..., :1, :]).reshape(n, K, n_frames, -1)
            done = True
        finally:
            if not done and proc.poll() is None:    # the caller stopped early, or an error: end the child
                proc.kill()
            rc = proc.wait()
        if rc != 0:
            raise failure(f"failed (exit {rc})")


def _read_exact(f, n: int) -> bytes:
    chunks, got = [], 0
    while got < n:
        b = f.read(n - got)
        if not b:
            raise RuntimeError(f"the TS pipeline's output ended after {got} of {n} bytes")
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def _parents(dataset: str) -> list[int]:
    from .data import SKELETONS
    return list(SKELETONS[dataset][1])


def evaluate(args) -> dict:
    """The summary row (the five metrics, the settings, the timing) of `score`."""
    return score(args)[0]


def score(args) -> tuple[dict, list[dict]]:
    """(summary row, per-window metric rows) of one evaluation; `args` is read, never changed."""
    cfg = DATASETS[args.dataset]
    first, pipeline = getattr(args, "first", 0), getattr(args, "pipeline", "python")   # older callers lack them
    if first < 0:
        raise SystemExit(f"error: --first must be 0 or more, got {first}")
    _, proto = load_protocol(cfg, args.data)
    idx = proto.subset_index(max(1, args.every), first)
    if args.every > 1 or first:
        proto = proto.subset(max(1, args.every), first)
    H = cfg.t_his
    t0 = time.time()
    row: dict = {"dataset": args.dataset, "windows": len(proto.windows), "every": args.every,
                 **({"first": first} if first else {})}
    if args.baseline == "zero":
        preds = np.repeat(proto.windows[:, None, H - 1:H], cfg.t_pred, axis=2)      # [W, 1, F, C]
        row.update(model="zero-velocity", samples=1)
    else:
        model = Path(args.model)
        man_path = model.with_suffix(".json")     # variants (<id>.int8.onnx) have their own manifest
        if not model.is_file():
            raise SystemExit(f"error: model file not found: {model}")
        man = json.loads(man_path.read_text()) if man_path.exists() else {}
        if man and man.get("dataset") != args.dataset:
            raise SystemExit(f"error: {model} is a {man.get('dataset')} model, not {args.dataset}")
        preset = get_preset(man.get("training", {}).get("preset") or f"{args.dataset}-web")
        steps = args.steps or man.get("default_steps", preset.default_steps)
        sampler = args.sampler or man.get("default_sampler", "ddim")
        grid = args.grid or (man.get("default_grid", "uniform") if man else preset.default_grid)
        try:
            time_grid(steps, preset.noise_steps, grid)
        except ValueError as e:
            raise SystemExit(f"error: --steps {steps} on the {grid} grid: {e}")
        # x0 clipping as the manifest says (the app does the same); --x0-clip overrides, 0 = off
        clip = (man.get("x0_clip") if man else preset.x0_clip) if args.x0_clip is None else args.x0_clip
        clip = float(clip) if clip else None
        radius = None
        if clip is not None:
            from .data import BONE_LENGTHS, SKELETONS
            radius = clip_radius(man.get("parents") or SKELETONS[args.dataset][1],
                                 man.get("bone_lengths") or BONE_LENGTHS[args.dataset], clip)
        mode = rigid_mod.check_mode(getattr(args, "rigid", None) or man.get("rigid", "off"))
        parents = man.get("parents") or _parents(args.dataset)
        mod_test = man.get("mod_test", preset.mod_test) if getattr(args, "mod_test", None) is None else args.mod_test
        cond_per = getattr(args, "cond_per", None) or man.get("cond_per", preset.cond_per)
        if pipeline == "ts":
            if grid not in GRIDS:
                raise SystemExit(f"error: --pipeline ts samples on the named grids ({', '.join(GRIDS)}), not on {grid}")
            if clip is not None and clip != man.get("x0_clip"):
                raise SystemExit(f"error: --pipeline ts clips with the manifest's x0_clip ({man.get('x0_clip')}) "
                                 f"or not at all (--x0-clip 0), not with {clip}")
            if (mod_test, cond_per) != (man.get("mod_test"), man.get("cond_per", "window")):
                raise SystemExit("error: --pipeline ts samples with the manifest's mod_test and cond_per "
                                 f"({man.get('mod_test')}, {man.get('cond_per', 'window')}), not {mod_test}, {cond_per}")
            world = world_test_windows(cfg, args.data)[idx]
            batches = iter_ts_windows(model, world[:, :H], cfg.n_frames, args.samples, steps, args.seed, sampler,
                                      grid, clip is not None, args.batch_windows, args.threads,
                                      noise_seed=args.seed if getattr(args, "common_noise", False) else None,
                                      n_pre=cfg.n_pre, rigid=mode)
        else:
            net = OrtNet(model, args.threads)
            batches = iter_predict_windows(net, preset, proto.windows[:, :H], args.samples, steps, seed=args.seed,
                                           sampler=sampler, batch_windows=args.batch_windows,
                                           mod_test=mod_test, grid=grid,
                                           clip_radius=radius, parents=parents,
                                           rigid="x0" if rigid_mod.on_x0(mode) else "off", cond_per=cond_per)
        # the projection at the end is a function of the sample, so the same samples are scored with and
        # without it: the Python pipeline samples without it and projects here; the TS pipeline samples as
        # `mode` says (its sibling without the end projection is not scored)
        sibling = {"off": "end", "end": "off", "x0": "both", "both": "x0"}[mode]
        if pipeline == "ts" and rigid_mod.at_end(mode):
            sibling = None
        scored = {m: ([], rigid_mod.DeviationHistogram()) for m in (mode, sibling) if m}
        gt_hist = rigid_mod.DeviationHistogram()
        # scored batch by batch (the same noise streams as predict_windows), not held whole
        metric_s = 0.0
        for s, batch in batches:
            tm = time.time()
            Wb, K = batch.shape[:2]
            lengths = rigid_mod.observed_lengths(proto.windows[s:s + Wb, :H], parents)              # [Wb, J]
            gt_hist.add(rigid_mod.deviations(proto.windows[s:s + Wb, H:], lengths, parents))
            if pipeline == "ts" and rigid_mod.at_end(mode):
                raw, proj = None, batch
            else:
                raw = batch
                proj = rigid_mod.project(batch.reshape(Wb * K, *batch.shape[2:]).astype(np.float64),
                                         np.repeat(lengths, K, axis=0), parents).reshape(batch.shape)
            for m, (rows, hist) in scored.items():
                b = proj if rigid_mod.at_end(m) else raw
                rows += [window_metrics(b[i, :, H:], proto.windows[s + i, H:], proto.mm_gt[s + i]) for i in range(Wb)]
                hist.add(rigid_mod.deviations(b[:, :, H:], lengths[:, None], parents))
            metric_s += time.time() - tm
        rows = scored[mode][0]
        row.update(model=man.get("id", model.stem), samples=args.samples, steps=steps, sampler=sampler,
                   grid=grid, x0_clip=clip, rigid=mode, seed=args.seed, pipeline=pipeline, mod_test=mod_test,
                   cond_per=cond_per,
                   **({"common_noise": True} if pipeline == "ts" and getattr(args, "common_noise", False) else {}))
    gen_s = time.time() - t0 - (0.0 if args.baseline == "zero" else metric_s)
    if args.baseline == "zero":
        rows = [window_metrics(preds[w], proto.windows[w, H:], proto.mm_gt[w]) for w in range(len(preds))]
    res = summarize(rows)
    if args.baseline == "zero":
        res["APD"] = 0.0
    row.update(res)
    if args.baseline != "zero":
        row.update(_bone_stats(scored[mode][1]))
        row["ground_truth_BL99"] = _bone_stats(gt_hist)["BL99"]
        if sibling:
            row["sibling"] = {"rigid": sibling, **summarize(scored[sibling][0]), **_bone_stats(scored[sibling][1])}
    row["seconds"] = round(time.time() - t0, 1)
    row["sampling_seconds"] = round(gen_s, 1)
    return row, rows


def _bone_stats(hist) -> dict:
    """Bone-length error of the predicted frames against the observed skeleton, in percent:
    median (BL50) and 99th percentile (BL99) over every frame, bone and sample."""
    return {"BL50": round(100 * hist.quantile(0.5), 3), "BL99": round(100 * hist.quantile(0.99), 3)}


def sibling_row(row: dict) -> dict:
    """The row of `row`'s sibling (the same samples with the end projection toggled), with the command
    that gives it on its own (the Python pipeline samples both the same way)."""
    sib = {**{k: v for k, v in row.items() if k != "sibling"}, **row["sibling"]}
    cmd = row["command"]
    sib["command"] = (cmd.replace(f"--rigid {row['rigid']}", f"--rigid {sib['rigid']}") if f"--rigid {row['rigid']}" in cmd
                      else f"{cmd} --rigid {sib['rigid']}")
    return sib


def write_manifest_row(model: Path, row: dict) -> None:
    """Put an evaluation row into the model's manifest, replacing the row of the same settings."""
    mp = model.with_suffix(".json")
    man = json.loads(mp.read_text())
    keep = [m for m in man.get("metrics", [])
            if (m.get("sampler"), m.get("grid", "uniform"), m.get("steps"), m.get("samples"), m.get("every"),
                m.get("x0_clip"), m.get("pipeline", "python"), m.get("first", 0), m.get("rigid", "off"),
                m.get("mod_test", man.get("mod_test")), m.get("cond_per", "window")) !=
            (row["sampler"], row["grid"], row["steps"], row["samples"], row["every"], row["x0_clip"],
             row["pipeline"], row.get("first", 0), row["rigid"], row.get("mod_test", man.get("mod_test")),
             row.get("cond_per", "window"))]
    new = {k: row[k] for k in ("sampler", "grid", "steps", "samples", "windows", "every", "APD", "ADE",
                               "FDE", "MMADE", "MMFDE", "seconds", "seed", "command")}
    if row["x0_clip"] is not None:      # rows without the key were sampled without clipping
        new["x0_clip"] = row["x0_clip"]
    if row["pipeline"] != "python":     # rows without the key come from the Python sampler
        new["pipeline"] = row["pipeline"]
    if row.get("first"):
        new["first"] = row["first"]
    if row["rigid"] != "off":           # rows without the key were sampled without the projection
        new["rigid"] = row["rigid"]
    # rows without them (older rows): the manifest's mod_test, per window
    new.update({k: row[k] for k in ("mod_test", "cond_per") if k in row})
    new.update({k: row[k] for k in ("BL50", "BL99") if k in row})
    man["metrics"] = keep + [new]
    mp.write_text(json.dumps(man, indent=1) + "\n")


def _grid_arg(v: str) -> str:
    if v in GRIDS or "," in v:
        return v
    raise argparse.ArgumentTypeError(f"unknown time grid {v!r}; valid: {', '.join(GRIDS)}, or points like 0,658,991")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", help="public/models/<id>.onnx")
    ap.add_argument("--dataset", required=True, choices=sorted(DATASETS))
    ap.add_argument("--samples", type=int, default=50)
    ap.add_argument("--steps", type=int, default=0, help="sampling steps (default: the manifest's)")
    ap.add_argument("--sampler", choices=["ddim", "dpmpp"], default=None, help="default: the manifest's")
    ap.add_argument("--grid", type=_grid_arg, default=None,
                    help=f"time grid: {', '.join(GRIDS)}, or its points, e.g. 0,658,991 (default: the manifest's)")
    ap.add_argument("--x0-clip", type=float, default=None,
                    help="pose-space x0 clipping margin (0 = off; default: the manifest's x0_clip, else off)")
    ap.add_argument("--rigid", choices=list(rigid_mod.MODES), default=None,
                    help="bones at the observed lengths: on each x0 estimate, at the end, both, or off "
                         "(default: the manifest's rigid, else off)")
    ap.add_argument("--mod-test", type=float, default=None,
                    help="probability (or share, with --cond-per sample) of conditioned sampling (default: the manifest's)")
    ap.add_argument("--cond-per", choices=["window", "sample"], default=None,
                    help="conditioning drawn per window (the reference) or given to a share of each window's samples (default: the manifest's)")
    ap.add_argument("--every", type=int, default=1, help="every Nth test window (1 = all)")
    ap.add_argument("--first", type=int, default=0, help="with --every: start at this window (0 or more; default 0)")
    ap.add_argument("--common-noise", action="store_true",
                    help="with --pipeline ts: the TS sampler takes the Python sampler's noise for --seed (DDIM), so "
                         "the two pipelines can be compared sample for sample")
    ap.add_argument("--pipeline", choices=["python", "ts"], default="python",
                    help="python: the PyTorch reference sampler on the ONNX file; ts: the product's TypeScript "
                         "pipeline (CLI path, onnxruntime-node)")
    ap.add_argument("--baseline", choices=["zero"], help="evaluate the zero-velocity baseline instead")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--batch-windows", type=int, default=64)
    ap.add_argument("--data", help="folder with the data files (else $HUMANMAC_DATA or ../shared/data)")
    ap.add_argument("--write-manifest", action="store_true", help="add the result to the model's manifest")
    args = ap.parse_args(argv)
    if not args.baseline and not args.model:
        ap.error("give --model or --baseline zero")
    try:
        row = evaluate(args)
    except DataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    argv_used = sys.argv[1:] if argv is None else argv
    row["command"] = "python -m export.evaluate " + " ".join(shlex.quote(a) for a in argv_used if a != "--write-manifest")
    print(json.dumps(row), flush=True)
    if args.write_manifest and args.model:
        write_manifest_row(Path(args.model), row)
        if "sibling" in row:                # the same samples with the end projection toggled
            write_manifest_row(Path(args.model), sibling_row(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
