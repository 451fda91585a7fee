"""Summarise a training run (its log.jsonl and config.json) as the training record
that goes into the manifest, and as a Markdown file with the learning curve:

    python -m export.record --ckpt-dir runs/h36m-web --out docs/training-h36m-web.md --json /tmp/rec.json
"""
from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path


def load(ckpt_dir: Path) -> tuple[dict, list[dict], list[dict]]:
    cfg = json.loads((ckpt_dir / "config.json").read_text())
    rows = [json.loads(l) for l in (ckpt_dir / "log.jsonl").read_text().splitlines() if l.strip()]
    # a resumed run re-logs the iterations after its last checkpoint: keep the last entry per iteration
    loss = {r["it"]: r for r in rows if "loss" in r}
    curve = {r["it"]: r for r in rows if r.get("kind") == "curve"}
    return cfg, [loss[k] for k in sorted(loss)], [curve[k] for k in sorted(curve)]


def _train_config(preset_name: str, cfg: dict) -> dict:
    """The preset's training config as it stands, with the run's command-line overrides (--bf16,
    --batch, --iterations; runs older than the `overrides` key: the bf16 they ran with)."""
    import dataclasses

    from .config import get_preset
    try:
        tc = dataclasses.asdict(get_preset(preset_name).train)
    except ValueError:
        return cfg["preset"]["train"]
    over = cfg.get("overrides")
    if over is None:
        first = cfg.get("preset")
        first = first.get("train", {}) if isinstance(first, dict) else {}
        over = {"bf16": first["bf16"]} if "bf16" in first else {}
    return {**tc, **over}


def _hardware(cfg: dict) -> str:
    host = cfg.get("host") or platform.machine()
    if cfg.get("device") == "cuda":
        return f"{cfg.get('world_size', 1)} x {cfg.get('gpu') or 'GPU'} (host {host})"
    return f"{host}, {cfg.get('threads') or 2} CPU threads, no GPU"


def record(ckpt_dir: Path, preset_name: str, notes: str = "") -> dict:
    cfg, loss, curve = load(ckpt_dir)
    last = loss[-1]
    every = max(1, len(loss) // 40)
    return {
        "preset": preset_name,
        "iterations": last["it"],
        "wall_clock_hours": round(last["wall_h"], 3),
        "hardware": _hardware(cfg),
        "threads": cfg.get("threads"),
        # the preset as it stands (a run resumed with a changed schedule records the final one;
        # config.json keeps the first start's)
        "config": _train_config(preset_name, cfg),
        "model": cfg["preset"]["model"],
        "params": cfg.get("params"),
        "final_loss": round(sum(r["loss"] for r in loss[-10:]) / min(10, len(loss)), 5),
        "loss_curve": [[r["it"], round(r["loss"], 5)] for r in loss[::every]] + [[last["it"], round(last["loss"], 5)]],
        "learning_curve": [{k: c[k] for k in ("it", "ADE", "FDE", "windows", "K", "steps")} for c in curve],
        "notes": notes,
        **_continued(cfg),
        "lineage": lineage(preset_name, loss),
    }


def lineage(preset_name: str, loss: list[dict]) -> list[dict]:
    """The run's whole chain of schedules, oldest first: each preset in the train.init_from chain
    with the iterations it covered and the cumulative wall-clock hours at its end (a continued run's
    log starts with its parent's rows, so the chain's hours are read from the one log)."""
    from .config import get_preset
    chain, name = [], preset_name
    while name:
        tc = get_preset(name).train
        chain.append((name, tc))
        name = tc.init_from
    chain.reverse()                                           # oldest first
    hours = {r["it"]: r["wall_h"] for r in loss}
    # each link ends where the next one restarts; the last, at the last logged iteration. A log
    # that came through a manifest is thinned: a link's hours are then its last row's at or before its end
    ends = [tc.restart for _, tc in chain[1:]] + [max(hours)]
    out, start = [], 0
    for (name, tc), end in zip(chain, ends):
        last = max((it for it in hours if start < it <= end), default=None)
        out.append({"preset": name, "from": start, "to": end,
                    "wall_clock_hours": round(hours[last], 3) if last is not None else None,
                    "lr": tc.lr, "warmup": tc.warmup,
                    "milestones": [m * tc.iters_per_epoch + tc.restart for m in tc.milestones]})
        start = end
    return out


def _continued(cfg: dict) -> dict:
    """A continued run (train.init_from): the parent's preset, its iterations and hours, and the
    schedule it followed (milestones and warm-up of this run's config count from `restart`)."""
    init = cfg.get("init_from")
    if not init:
        return {}
    name = init.get("preset") if isinstance(init.get("preset"), str) else init.get("preset", {}).get("name")
    return {"continued_from": {"preset": name, "iterations": init["it"], "wall_clock_hours": init["wall_h"],
                               "config": _train_config(name, {"preset": init.get("preset") or {}})}}


def markdown(rec: dict) -> str:
    lines = [f"# Training record: {rec['preset']}", "",
             f"- iterations: {rec['iterations']}, wall clock: {rec['wall_clock_hours']} h on {rec['hardware']}",
             f"- parameters: {rec['params']}; model: {json.dumps(rec['model'])}",
             *([f"- iterations 0-{rec['continued_from']['iterations']}: the run of preset "
                f"{rec['continued_from']['preset']} ({rec['continued_from']['wall_clock_hours']} h), schedule "
                f"{json.dumps(rec['continued_from']['config'])}; then this preset's schedule, whose warm-up and "
                f"milestones count from iteration {rec['config'].get('restart')}"]
               if rec.get("continued_from") and len(rec.get("lineage", [])) <= 2 else []),
             f"- optimiser and schedule: {json.dumps(rec['config'])}",
             *(["- the chain of schedules (lr halved at the listed iterations; hours are cumulative):", "",
                "| preset | iterations | lr | warm-up | halved at | wall clock at its end |",
                "|---|---|---:|---:|---|---:|",
                *[f"| {l['preset']} | {l['from']}-{l['to']} | {l['lr']:g} | {l['warmup']} | "
                  f"{', '.join(str(m) for m in l['milestones'])} | "
                  f"{'–' if l['wall_clock_hours'] is None else str(l['wall_clock_hours']) + ' h'} |"
                  for l in rec["lineage"]], ""] if len(rec.get("lineage", [])) > 1 else []),
             f"- final training loss (mean of the last 10 log points): {rec['final_loss']}", ""]
    if rec["notes"]:
        lines += [rec["notes"], ""]
    if rec["learning_curve"]:
        c0 = rec["learning_curve"][0]
        lines += ["## Learning curve (EMA weights)", "",
                  f"ADE/FDE on every Nth test window ({c0['windows']} windows), K={c0['K']} samples, "
                  f"{c0['steps']} DDIM steps (cheaper than the paper's K=50 / 100 steps, so higher numbers):", "",
                  "| iteration | ADE | FDE |", "|---:|---:|---:|"]
        lines += [f"| {c['it']} | {c['ADE']:.4f} | {c['FDE']:.4f} |" for c in rec["learning_curve"]]
        lines.append("")
    lines += ["## Training loss", "", "| iteration | loss |", "|---:|---:|"]
    lines += [f"| {it} | {l:.4f} |" for it, l in rec["loss_curve"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ckpt-dir", required=True)
    ap.add_argument("--preset", required=True)
    ap.add_argument("--out", required=True, help="Markdown file")
    ap.add_argument("--json", required=True, help="record JSON (for onnx_export --record)")
    ap.add_argument("--notes", default="")
    args = ap.parse_args(argv)
    rec = record(Path(args.ckpt_dir), args.preset, args.notes)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(markdown(rec))
    Path(args.json).write_text(json.dumps(rec))
    print(f"iterations {rec['iterations']}, {rec['wall_clock_hours']} h, final loss {rec['final_loss']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
