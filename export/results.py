"""Write docs/results.md from the metric rows the model manifests carry.

    python -m export.results [--out docs/results.md]

Every row of `public/models/<id>.json` "metrics" was written by
`python -m export.evaluate ... --write-manifest`, with the command that made it;
this script only lays them out, so the document cannot drift from the manifests
(tests/python/test_results.py checks that the committed file is this script's output).
The paper's and the zero-velocity baseline's numbers are the fixed references of
docs/REFERENCE (paper Table 1; zero-velocity on the shared test sets).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "public" / "models"
OUT = ROOT / "docs" / "results.md"

DATASETS = {"h36m": "Human3.6M", "humaneva": "HumanEva-I"}
# (method, windows, APD, ADE, FDE, MMADE, MMFDE)
REFERENCE = {
    "h36m": [("paper (TransLinear 28.4M, DDIM 100)", "5187", "6.301", "0.369", "0.480", "0.509", "0.545"),
             ("zero-velocity (last observed pose)", "4938", "0", "0.5905", "0.8752", "0.6759", "0.8991")],
    "humaneva": [("paper (TransLinear 14.5M, DDIM 100)", "–", "6.554", "0.209", "0.223", "0.342", "0.335"),
                 ("zero-velocity (last observed pose)", "188", "0", "0.5652", "0.7493", "0.6208", "0.7543")],
}
METRICS = ("APD", "ADE", "FDE", "MMADE", "MMFDE")


def manifests(models: Path = MODELS) -> list[dict]:
    out = [json.loads(p.read_text()) for p in sorted(models.glob("*.json")) if p.name != "index.json"]
    # each fp32 model, then its variants
    return sorted(out, key=lambda m: (m["dataset"], m.get("variant_of") or m["id"], m.get("variant_of") is not None, m["id"]))


def _is_default(m: dict, r: dict) -> bool:
    return (r["sampler"] == m["default_sampler"] and r.get("grid", "uniform") == m.get("default_grid", "uniform")
            and r["steps"] == m["default_steps"] and r.get("x0_clip") == m.get("x0_clip")
            and r.get("rigid", "off") == m.get("rigid", "off") and _cond(m, r) == _cond(m, {}))


def _cond(m: dict, r: dict) -> str:
    """How the row's samples were conditioned: mod_test per window or as the share of each window's samples
    (cond_per sample); rows without the keys (made before cond_per existed): the manifest's mod_test, per window."""
    if not r:                                   # the manifest's own setting
        return f"{m.get('mod_test', 1.0):g} per {m.get('cond_per', 'window')}"
    return f"{r.get('mod_test', m.get('mod_test', 1.0)):g} per {r.get('cond_per', 'window')}"


def _windows(r: dict) -> str:
    if r["every"] == 1:
        return f"{r['windows']} (all)"
    return f"{r['windows']} (every {r['every']}th" + (f" from {r['first']})" if r.get("first") else ")")


def _pipeline(r: dict) -> str:
    """ts: the product's TypeScript pipeline; python: the PyTorch reference sampler (rows without the key)."""
    return r.get("pipeline", "python")


def render(models: Path = MODELS) -> str:
    lines = [
        "# Results",
        "",
        "Written by `python -m export.results` from the metric rows in `public/models/*.json`; each row",
        "was measured by the command beside it (`python -m export.evaluate ... --write-manifest`), K = 50",
        "samples per window unless the row says otherwise. Edit the manifests (by re-running the command),",
        "never this file: `tests/python/test_results.py` checks that it is the script's output.",
        "",
        "H36M numbers are on the shared test set of `../shared/data`, which lacks 5 of the 210 sequences:",
        "4938 windows instead of the reference's 5187. Subsets take every Nth of those windows; every 100th",
        "is an easier subset than every 10th, so compare rows on the same windows. APD is diversity (higher",
        "is more diverse), the others are errors in metres (lower is better). \"default\" marks the",
        "manifest's own sampling settings, the ones the app and the CLI use. Pipeline `ts` is the",
        "product's own TypeScript sampler as the CLI and the app run it (`--pipeline ts`); `python` is the",
        "PyTorch port of the reference sampler on the same ONNX file (docs/evaluation.md). Rigid: where the",
        "bones were held at the observed lengths (docs/sampling.md); BL50 / BL99 the bone-length error of",
        "the predicted frames, median and 99th percentile (\"–\": not measured by that row's run).",
        "Conditioning: the probability that a window's sampling uses the network's conditioning (\"per",
        "window\", the reference's mod_test), or the share of each window's samples that use it (\"per",
        "sample\", docs/sampling.md).",
        "",
    ]
    by_ds: dict[str, list[dict]] = {}
    for m in manifests(models):
        by_ds.setdefault(m["dataset"], []).append(m)
    for ds, ms in by_ds.items():
        lines += [f"## {DATASETS.get(ds, ds)}", "", "| reference | windows | " + " | ".join(METRICS) + " |",
                  "|---|---:|" + "---:|" * len(METRICS)]
        for name, w, *vals in REFERENCE.get(ds, []):
            lines.append(f"| {name} | {w} | " + " | ".join(vals) + " |")
        lines.append("")
        for m in ms:
            rows = sorted(m.get("metrics", []), key=lambda r: (-r["windows"], r["sampler"], r.get("grid", "uniform"),
                                                               r["steps"], r.get("x0_clip") or 0,
                                                               r.get("rigid", "off"), _pipeline(r) != "ts"))
            what = f"{m['id']}" + (f" ({m.get('dtype')} file of {m['variant_of']})" if m.get("variant_of") else
                                   f" ({m['params'] / 1e6:.1f}M parameters)")
            lines += [f"### {what}", ""]
            if m.get("fp32"):
                lines += [f"fp32: the weights of {m['fp32']['from']} upcast (`{m['fp32']['command']}`; not committed)."]
                if m["fp32"].get("exported_sha256"):
                    lines += ["Rows marked \"earlier export\" were measured on the fp32 export before the fp16 rounding",
                              f"(sha256 {m['fp32']['exported_sha256'][:12]}...)."]
                lines += [""]
            if not rows:
                lines += ["No metric rows in its manifest.", ""]
                continue
            lines += ["| pipeline | sampler | grid | steps | x0 clip | rigid | conditioning | windows | K | " + " | ".join(METRICS)
                      + " | BL50 % | BL99 % | eval s | command |",
                      "|---|---|---|---:|---:|---|---|---|---:|" + "---:|" * len(METRICS) + "---:|---:|---:|---|"]
            for r in rows:
                sampler = r["sampler"].upper() + (" (default)" if _is_default(m, r) else "")
                clip = "off" if r.get("x0_clip") is None else f"{r['x0_clip']:g}"
                vals = " | ".join(f"{r[k]:.4f}" if k != "APD" else f"{r[k]:.3f}" for k in METRICS)
                earlier = " (earlier export)" if r.get("onnx_sha256", m["sha256"]) != m["sha256"] else ""
                bl = " | ".join(f"{r[k]:.3f}" if k in r else "–" for k in ("BL50", "BL99"))
                lines.append(f"| {_pipeline(r)}{earlier} | {sampler} | {r.get('grid', 'uniform')} | {r['steps']} | {clip} | "
                             f"{r.get('rigid', 'off')} | {_cond(m, r)} | {_windows(r)} | {r['samples']} | {vals} | {bl} | {r['seconds']:.0f} | `{r['command']}` |")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    args.out.write_text(render())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
