"""Training throughput of the levers on this CPU: bf16 autocast (AMX), torch.compile,
batch size. One JSON line per setting (iterations/s and samples/s of the full
training step: forward, loss, backward, Adam), on random data of the preset's shape:

    python -m export.levers --preset h36m-web [--iters 60] [--threads 2]

Not a test: the numbers depend on the machine and its load.
"""
from __future__ import annotations

import argparse
import json
import time

import torch
import torch.nn.functional as F

from .config import get_preset
from .model import TransLinear


def step_rate(preset, batch: int, bf16: bool, compiled: bool, iters: int, warm: int = 10) -> dict:
    cfg = preset.dataset
    torch.manual_seed(0)
    model = TransLinear(preset.model, cfg.n_pre, cfg.channels)
    model.train()
    fwd = torch.compile(model) if compiled else model
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    x = torch.randn(batch, cfg.n_pre, cfg.channels)
    cond = torch.randn_like(x)
    eps = torch.randn_like(x)

    def one():
        t = torch.randint(1, preset.noise_steps, (batch,))
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = fwd(x, t, cond, torch.ones(batch))
        loss = F.mse_loss(out.float(), eps)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    t0 = time.perf_counter()
    for _ in range(warm):
        one()
    warm_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(iters):
        one()
    dt = time.perf_counter() - t0
    return {"batch": batch, "bf16": bf16, "compile": compiled, "it_s": round(iters / dt, 2),
            "samples_s": round(iters * batch / dt, 1), "warmup_s": round(warm_s, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="h36m-web")
    ap.add_argument("--iters", type=int, default=60)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batches", default="64,128")
    ap.add_argument("--no-compile", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    preset = get_preset(args.preset)
    for batch in (int(b) for b in args.batches.split(",")):
        for compiled in ([False] if args.no_compile else [False, True]):
            for bf16 in (False, True):
                try:
                    row = step_rate(preset, batch, bf16, compiled, args.iters)
                except Exception as e:   # a compile failure is a result too
                    row = {"batch": batch, "bf16": bf16, "compile": compiled, "error": f"{type(e).__name__}: {e}"[:300]}
                print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
