"""export.bench_ref (npm run bench's PyTorch reference) observes the app's first example clip."""
import json
from pathlib import Path

import numpy as np

from export.bench_ref import example_observation

ROOT = Path(__file__).resolve().parents[2]


def test_the_reference_observes_the_apps_first_example_root_relative():
    models = ROOT / "public" / "models"
    for mid in ("h36m-web.fp16", "humaneva-web.fp16"):
        man = json.loads((models / f"{mid}.json").read_text())
        H = man["t_his"]
        obs = example_observation(man, models, H)
        assert obs.shape == (H, man["channels"]) and np.isfinite(obs).all()
        first = json.loads((ROOT / "public/examples" / man["variant_of"] / "index.json").read_text())["examples"][0]["file"]
        frames = np.asarray(json.loads((ROOT / "public/examples" / man["variant_of"] / first).read_text())["frames"])
        np.testing.assert_allclose(obs[-1].reshape(-1, 3), frames[H - 1, 1:] - frames[H - 1, 0])
