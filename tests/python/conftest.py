"""Shared fixtures for the export/ test suite.

Two tiers: the default tier needs nothing but the repository; tests marked
``data`` read ../shared/data/*.npz (or the folder named by $HUMANMAC_DATA) and
are skipped, with the path they looked for, when those files are missing.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# A long training job shares the CPU: tiny nets do not gain from threads.
torch.set_num_threads(1)

from export.config import get_preset  # noqa: E402
from export.data import FILES, data_dir  # noqa: E402
from export.model import TransLinear, randomize_  # noqa: E402

FIXTURES = ROOT / "tests" / "fixtures"


@pytest.fixture(scope="session")
def tiny_preset():
    return get_preset("tiny-test")


def build_net(preset, seed: int | None = 0, std: float = 0.05) -> TransLinear:
    """A TransLinear of the preset in eval mode; `seed=None` keeps the zero-init."""
    net = TransLinear(preset.model, preset.dataset.n_pre, preset.dataset.channels)
    if seed is not None:
        randomize_(net, seed=seed, std=std)
    return net.eval()


@pytest.fixture(scope="session")
def tiny_net(tiny_preset):
    """A randomize_d tiny-test net (eval mode); shared, never modify it."""
    return build_net(tiny_preset, seed=1)


def smooth_motion(N: int, C: int, seed: int, amp: float = 0.08) -> np.ndarray:
    """A smooth synthetic motion [N, C] (sines below 2 Hz at 50 fps around a random
    pose), well inside the band of the first 20 DCT rows for N = 125."""
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 0.3, C)
    f = rng.uniform(0.2, 2.0, C)
    ph = rng.uniform(0, 2 * np.pi, C)
    t = np.arange(N)[:, None] / 50.0
    return (base + amp * np.sin(2 * np.pi * f * t + ph)).astype(np.float32)


# ------------------------------------------------------------------ data tier --

_PROTOCOLS: dict = {}


def require_data(name: str) -> None:
    """Skip the test, naming the path looked for, when the data file of dataset `name` is missing."""
    path = data_dir() / FILES[name]
    if not path.is_file():
        pytest.skip(f"data file {path} not found: put {FILES[name]} in ../shared/data "
                    f"or set HUMANMAC_DATA to the folder that holds it")


def _protocol(name: str):
    from export.config import DATASETS
    from export.data import load_protocol
    require_data(name)
    if name not in _PROTOCOLS:
        _PROTOCOLS[name] = load_protocol(DATASETS[name])
    return _PROTOCOLS[name]


@pytest.fixture(scope="session")
def h36m_protocol():
    """(train sequences by subject, Protocol) of the H36M file; loaded once (~20 s)."""
    return _protocol("h36m")


@pytest.fixture(scope="session")
def humaneva_protocol():
    return _protocol("humaneva")
