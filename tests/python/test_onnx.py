"""The ONNX contract, PyTorch/onnxruntime parity, the committed fixtures
(tiny.onnx, tiny.json, traces) and every shipped model's manifest."""
from __future__ import annotations

import hashlib
import json
import subprocess
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import FIXTURES, ROOT, build_net
from export.data import BONE_LENGTHS, GROUPS, SKELETONS
from export.diffusion import Completion, TorchDCT, clip_radius, cosine_alpha_bar, sample_ddim
from export.model import count_parameters
from export.samplers import sample_dpmpp_2m
from export import rigid

ort = pytest.importorskip("onnxruntime")

EXPECTED_INPUTS = [("x_t", "tensor(float)"), ("t", "tensor(int64)"), ("cond", "tensor(float)"),
                   ("cond_mask", "tensor(float)")]


def _session(path):
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def _feeds(B, L, C, seed):
    rng = np.random.default_rng(seed)
    return {"x_t": rng.normal(size=(B, L, C)).astype(np.float32),
            "t": rng.integers(0, 1000, B).astype(np.int64),
            "cond": rng.normal(size=(B, L, C)).astype(np.float32),
            "cond_mask": (np.arange(B) % 2 == 0).astype(np.float32)}


def _torch(net, f):
    with torch.no_grad():
        return net(*(torch.from_numpy(f[k]) for k in ("x_t", "t", "cond", "cond_mask"))).numpy()


def _check_contract(sess, L, C):
    ins = sess.get_inputs()
    assert [(i.name, i.type) for i in ins] == EXPECTED_INPUTS
    outs = sess.get_outputs()
    assert [(o.name, o.type) for o in outs] == [("eps", "tensor(float)")]
    for i in ins:
        assert not isinstance(i.shape[0], int), f"{i.name}: batch dimension is fixed ({i.shape})"
    assert ins[0].shape[1:] == [L, C] and ins[2].shape[1:] == [L, C]
    assert len(ins[1].shape) == 1 and len(ins[3].shape) == 1
    assert outs[0].shape[1:] == [L, C] and not isinstance(outs[0].shape[0], int)


# ------------------------------------------------------------ fresh export --


@pytest.fixture(scope="module")
def exported(tmp_path_factory, tiny_preset):
    """A randomize_d tiny-test net exported once per session (~5-15 s)."""
    from export.onnx_export import export_onnx
    net = build_net(tiny_preset, seed=11, std=0.1)
    path = tmp_path_factory.mktemp("onnx") / "tiny-test.onnx"
    export_onnx(net, tiny_preset, path)
    return net, path, _session(path)


def test_export_contract(exported, tiny_preset):
    _, path, sess = exported
    assert path.is_file() and path.stat().st_size > 10_000
    assert not list(path.parent.glob("*.data"))           # weights inside the file
    _check_contract(sess, tiny_preset.dataset.n_pre, tiny_preset.dataset.channels)


@pytest.mark.parametrize("B", [1, 5])
def test_export_parity_dynamic_batch(exported, tiny_preset, B):
    net, _, sess = exported
    L, C = tiny_preset.dataset.n_pre, tiny_preset.dataset.channels
    f = _feeds(B, L, C, seed=B)
    got = sess.run(None, f)[0]
    assert got.shape == (B, L, C) and got.dtype == np.float32
    ref = _torch(net, f)
    assert np.abs(got - ref).max() <= 1e-4
    assert np.abs(ref).max() > 1e-2               # a non-trivial output (random weights)


def test_export_honours_cond_mask_and_t(exported, tiny_preset):
    _, _, sess = exported
    L, C = tiny_preset.dataset.n_pre, tiny_preset.dataset.channels
    f = _feeds(2, L, C, seed=0)
    f["cond_mask"] = np.zeros(2, np.float32)
    a = sess.run(None, f)[0]
    b = sess.run(None, {**f, "cond": f["cond"] + 1.0})[0]
    np.testing.assert_array_equal(a, b)                        # mask 0: cond ignored
    f1 = {**f, "cond_mask": np.ones(2, np.float32)}
    assert np.abs(sess.run(None, f1)[0] - a).max() > 1e-4      # mask 1: cond used
    assert np.abs(sess.run(None, {**f, "t": f["t"] + 100})[0] - a).max() > 1e-4


def test_torch_from_onnx_round_trip(exported, tiny_preset):
    from export.onnx_export import torch_from_onnx
    net, path, _ = exported
    back = torch_from_onnx(path, tiny_preset)
    sd, sd2 = net.state_dict(), back.state_dict()
    assert sd.keys() == sd2.keys()
    for k in sd:
        assert torch.equal(sd[k], sd2[k]), k


def test_onnx_parity_helper(exported, tiny_preset):
    from export.onnx_export import parity
    net, path, _ = exported
    assert parity(net, path, tiny_preset) <= 1e-4


# ---------------------------------------------------------------- fixtures --


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_tiny_fixture_manifest_matches_file(tiny_preset):
    onnx_path, man_path = FIXTURES / "tiny.onnx", FIXTURES / "tiny.json"
    assert onnx_path.is_file() and man_path.is_file()
    man = json.loads(man_path.read_text())
    assert man["onnx"] == "tiny.onnx" and man["id"] == "tiny"
    assert man["sha256"] == _sha256(onnx_path)
    assert man["bytes"] == onnx_path.stat().st_size
    cfg = tiny_preset.dataset
    assert (man["dataset"], man["t_his"], man["t_pred"], man["n_pre"], man["channels"]) == \
        ("h36m", cfg.t_his, cfg.t_pred, cfg.n_pre, cfg.channels)
    assert man["joints"] == SKELETONS["h36m"][0] and man["parents"] == SKELETONS["h36m"][1]
    assert man["groups"] == GROUPS["h36m"] and man["bone_lengths"] == BONE_LENGTHS["h36m"]
    assert man["params"] == count_parameters(build_net(tiny_preset, seed=None))
    assert man["noise_steps"] == 1000 and man["late_t"] == 200 and man["switch_frames"] == 50
    assert man["schedule"] == {"kind": "cosine", "s": 0.008}


def test_tiny_fixture_contract_and_torch_parity(tiny_preset):
    """onnxruntime on tiny.onnx against PyTorch with the file's own weights."""
    from export.onnx_export import torch_from_onnx
    sess = _session(FIXTURES / "tiny.onnx")
    L, C = tiny_preset.dataset.n_pre, tiny_preset.dataset.channels
    _check_contract(sess, L, C)
    net = torch_from_onnx(FIXTURES / "tiny.onnx", tiny_preset)
    assert any(p.abs().max() > 0 for p in net.out.parameters())     # random weights, not the zero-init
    for B in (1, 4):
        f = _feeds(B, L, C, seed=10 + B)
        ref = _torch(net, f)
        assert np.abs(sess.run(None, f)[0] - ref).max() <= 1e-4
        assert np.abs(ref).max() > 1e-3


TRACES = sorted((FIXTURES / "traces").glob("*.json"))
TRACE_FILES = [p for p in TRACES if p.stem not in ("index", "e2e-cli")]   # step traces (e2e-cli: tests/unit/parity.test.ts)


def _load_trace(path):
    meta = json.loads(path.read_text())
    blob = np.fromfile(path.with_suffix(".bin"), dtype="<f4")
    arrays = {k: blob[v["offset"]:v["offset"] + math.prod(v["shape"])].reshape(v["shape"])
              for k, v in meta["arrays"].items()}
    return meta, blob, arrays


def test_traces_exist():
    """The step traces are the ones export/fixtures.py's TRACES lists, and traces/index.json names them;
    beside them only the end-to-end trace of the CLI's path (e2e-cli, tests/unit/parity.test.ts)."""
    from export.fixtures import TRACES as SPECS
    index = json.loads((FIXTURES / "traces" / "index.json").read_text())
    assert index == [t.name for t in SPECS]
    assert {p.stem for p in TRACES} == set(index) | {"index", "e2e-cli"}
    assert len(set(index)) == len(index) >= 16


def test_fixtures_regenerate_to_the_committed_ones(tmp_path):
    """`python -m export.fixtures` reproduces tests/fixtures byte for byte (nobody edits them by hand)."""
    from export.fixtures import write_fixtures
    write_fixtures(tmp_path)
    files = lambda root: sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())   # noqa: E731
    assert files(tmp_path) == files(FIXTURES)
    differ = [f for f in files(FIXTURES) if not _same_fixture(tmp_path / f, FIXTURES / f)]
    assert not differ, f"regenerated fixtures differ from the committed ones: {differ}"


def _close_json(a, b) -> bool:
    """The same JSON up to float rounding (1e-9 relative): float64 sums come out a few ulps apart on
    other CPUs (measured: 1.5e-15 in the DCT matrices between an Intel and an AMD machine)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_close_json(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_close_json(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(b, (int, float)) and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def _same_fixture(new: Path, old: Path) -> bool:
    """Byte for byte, except for float rounding across CPUs: JSON numbers within 1e-9 relative, and the
    traces' float32 arrays within 1e-4 (absolute and relative; float32 sums on another CPU's SIMD paths
    moved them by at most 3e-5). A hand edit, a changed sampler or a changed layout is still caught."""
    a, b = new.read_bytes(), old.read_bytes()
    if a == b:
        return True
    if new.suffix == ".json":
        return _close_json(json.loads(a), json.loads(b))
    if new.suffix == ".bin":
        x, y = np.frombuffer(a, "<f4"), np.frombuffer(b, "<f4")
        return x.shape == y.shape and bool(np.allclose(x, y, rtol=1e-4, atol=1e-4))
    return False


@pytest.mark.parametrize("path", TRACE_FILES, ids=[p.stem for p in TRACE_FILES])
def test_trace_index_matches_blob(path):
    meta, blob, A = _load_trace(path)
    index = meta["arrays"]
    # contiguous, non-overlapping float32 arrays that fill the .bin exactly
    off = 0
    for k, v in index.items():
        assert v["offset"] == off, k
        off += math.prod(v["shape"])
    assert blob.size == off and path.with_suffix(".bin").stat().st_size == 4 * off
    K, S = meta["samples"], meta["steps"]
    L, C, N, H = 20, 48, 125, 25
    shapes = {"observation": [H, C], "x_T": [K, L, C], "noise": [S, K, L, C], "cond": [L, C],
              "cond_mask": [K], "known_motion": [N, C], "mask": [N, C], "eps": [S, K, L, C],
              "x0": [S, K, L, C], "x": [S, K, L, C], "known": [S, K, N, C], "unknown": [S, K, N, C],
              "final_motion": [K, N, C]}
    if meta["mode"] == "switch":
        shapes.update(late_mask=[N, C], target=[50, C])
    if meta["mode"] == "control":
        shapes.update(reference=[N, C])
    assert {k: v["shape"] for k, v in index.items()} == shapes
    assert all(np.isfinite(a).all() for a in A.values())
    from export.diffusion import time_grid
    grid = meta.get("grid", "uniform")
    assert meta["timesteps"] == [int(t) for t in time_grid(S, 1000, grid)[0][::-1]] and meta["model"] == "tiny.json"
    if grid == "uniform":
        assert meta["timesteps"] == list(range(901, 0, -100))


@pytest.mark.parametrize("path", TRACE_FILES, ids=[p.stem for p in TRACE_FILES])
def test_trace_replays_with_tiny_onnx(path):
    """Re-running the sampler with the trace's inputs and tiny.onnx gives the trace."""
    from export.ort_net import OrtNet
    meta, _, A = _load_trace(path)
    K = meta["samples"]
    dct = TorchDCT(125, 20, dtype=torch.float64)       # the fixtures' sampler runs in float64
    rep = lambda a: torch.from_numpy(a.astype(np.float64))[None].repeat(K, 1, 1)   # noqa: E731
    comp = Completion(dct.forward(rep(A["known_motion"])), rep(A["mask"]),
                      rep(A["late_mask"]) if "late_mask" in A else None, meta["late_t"])
    fn = {"ddim": sample_ddim, "dpmpp": sample_dpmpp_2m}[meta["sampler"]]
    radius = None
    if "x0_clip" in meta:
        tiny = json.loads((FIXTURES / "tiny.json").read_text())
        radius = torch.tensor(clip_radius(tiny["parents"], tiny["bone_lengths"], meta["x0_clip"]), dtype=torch.float64)
    rec = []
    mode = meta.get("rigid", "off")
    parents = json.loads((FIXTURES / "tiny.json").read_text())["parents"]
    lengths = torch.from_numpy(rigid.observed_lengths(A["observation"].astype(np.float64), parents))[None].repeat(K, 1)
    rig = rigid.Rigid(lengths, tuple(parents)) if rigid.on_x0(mode) else None
    with torch.no_grad():
        y = fn(OrtNet(FIXTURES / "tiny.onnx", threads=1), rep(A["cond"]), torch.from_numpy(A["cond_mask"].copy()), comp,
               cosine_alpha_bar(1000), meta["steps"], torch.from_numpy(A["x_T"].astype(np.float64)),
               torch.from_numpy(A["noise"].astype(np.float64)), dct.dct_L, dct.idct_L, callback=rec.append,
               grid=meta.get("grid", "uniform"), clip_radius=radius, rigid=rig)
    assert [r["t"] for r in rec] == meta["timesteps"]
    for k in ("eps", "x0", "x", "known", "unknown"):
        got = np.stack([r[k].numpy() for r in rec])
        assert np.abs(got - A[k]).max() <= 1e-4, k
    final = dct.inverse(y)
    if rigid.at_end(mode):
        keep = torch.from_numpy(A["mask"].astype(np.float64))[None].repeat(K, 1, 1)
        final = rigid.project(final, lengths, parents, keep=keep)
        free = A["mask"][:, ::3].max(axis=1) == 0                         # frames with no joint held
        dev = rigid.deviations(final.numpy()[:, free], lengths.numpy(), parents)
        assert free.sum() > 10 and np.nanmax(dev) < 1e-9      # every bone at its observed length there
    assert np.abs(final.numpy() - A["final_motion"]).max() <= 1e-4


# ---------------------------------------------------------- shipped models --

MODELS = ROOT / "public" / "models"
MANIFESTS = sorted(p for p in MODELS.glob("*.json") if p.name != "index.json")


@pytest.mark.parametrize(
    "manifest",
    MANIFESTS or [pytest.param(None, marks=pytest.mark.skip(
        reason="no shipped model yet: public/models/*.json (other than index.json) does not exist"))],
    ids=[p.stem for p in MANIFESTS] or ["none"])
def test_shipped_model_matches_manifest(manifest, tmp_path):
    """Every shipped model: the file is the one its manifest names (sha256, bytes), it
    keeps the ONNX contract, and onnxruntime agrees with PyTorch on its weights. A base
    manifest's fp32 file is not committed: it is regenerated from the fp16 file
    (export/fp32.py) and must come out as the very file the manifest names."""
    import types

    from export.config import DATASETS, ModelConfig
    from export.fp32 import regenerate
    from export.onnx_export import torch_from_onnx
    man = json.loads(manifest.read_text())
    onnx_path = manifest.parent / man["onnx"]
    if man.get("fp32"):
        onnx_path = tmp_path / man["onnx"]
        regenerate(manifest.parent / man["fp32"]["from"], onnx_path)
    assert onnx_path.is_file(), f"{manifest.name} names {man['onnx']}, which is missing"
    assert man["sha256"] == _sha256(onnx_path)
    assert man["bytes"] == onnx_path.stat().st_size
    assert man["id"] == manifest.stem
    names, parents = SKELETONS[man["dataset"]]
    assert man["joints"] == names and man["parents"] == parents and man["channels"] == 3 * (len(names) - 1)
    cfg = DATASETS[man["dataset"]]
    assert (man["t_his"], man["t_pred"], man["n_pre"], man["fps"]) == (cfg.t_his, cfg.t_pred, cfg.n_pre, cfg.fps)
    sess = _session(onnx_path)
    L, C = man["n_pre"], man["channels"]
    _check_contract(sess, L, C)
    # a variant (fp16 / int8, export/quantize.py) is compared with the fp32 net it was made from
    base = manifest.parent / (man["variant_of"] + ".onnx") if man.get("variant_of") else onnx_path
    if not base.is_file():
        base = manifest.parent / (man["variant_of"] + ".fp16.onnx")   # the same weights (torch_from_onnx upcasts)
    net = torch_from_onnx(base, types.SimpleNamespace(model=ModelConfig(**man["model"]), dataset=cfg))
    assert count_parameters(net) == man["params"]
    f = _feeds(3, L, C, seed=0)
    got = sess.run(None, f)[0]
    assert got.shape == (3, L, C) and np.isfinite(got).all()
    ref = _torch(net, f)
    if man.get("dtype") == "fp16":
        assert np.abs(got - ref).max() <= 1e-2 * np.abs(ref).max()
    elif man.get("dtype") == "int8":
        assert np.corrcoef(got.ravel(), ref.ravel())[0, 1] > 0.99
    else:
        assert np.abs(got - ref).max() <= 1e-4


def test_shipped_model_index():
    index = MODELS / "index.json"
    if not index.is_file():
        pytest.skip("no shipped model index yet: public/models/index.json does not exist")
    entries = json.loads(index.read_text())["models"]
    assert entries and len({e["id"] for e in entries}) == len(entries)
    assert sum(bool(e.get("default")) for e in entries) <= 1
    for e in entries:
        man = MODELS / e["manifest"]
        assert man.is_file(), f"index.json lists {e['manifest']}, which is missing"
        assert json.loads(man.read_text())["id"] == e["id"]
        # the app loads what it lists: a committed file (fp32 files are not committed, so never listed)
        onnx_name = json.loads(man.read_text())["onnx"]
        tracked = subprocess.run(["git", "ls-files", "--error-unmatch", f"public/models/{onnx_name}"], cwd=ROOT,
                                 capture_output=True)
        assert tracked.returncode == 0, f"index.json lists {e['id']}, whose {onnx_name} is not in the repository"


def test_reexport_keeps_metrics_only_for_the_same_file(tmp_path):
    """A manifest's measured rows belong to one ONNX file: a re-export of the same weights keeps
    them, a manifest written for another file (another sha256) loses them."""
    from export.onnx_export import main as export_main
    out = tmp_path / "m.onnx"
    mpath = out.with_suffix(".json")
    assert export_main(["--preset", "tiny-test", "--random", "--out", str(out)]) == 0
    man = json.loads(mpath.read_text())
    man["metrics"] = [{"sampler": "ddim", "steps": 10, "ADE": 0.1}]
    mpath.write_text(json.dumps(man))
    assert export_main(["--preset", "tiny-test", "--random", "--out", str(out)]) == 0   # same weights, same bytes
    assert json.loads(mpath.read_text())["metrics"] == man["metrics"]
    mpath.write_text(json.dumps({**man, "sha256": "0" * 64}))                          # rows of another file
    assert export_main(["--preset", "tiny-test", "--random", "--out", str(out)]) == 0
    assert json.loads(mpath.read_text())["metrics"] == []


# ------------------------------------------------ a student with an x0 head --


def _x0_student(tiny_preset, x0_from=900):
    from export.diffusion import cosine_alpha_bar
    from export.model import TopX0TransLinear, randomize_
    cfg = tiny_preset.dataset
    return randomize_(TopX0TransLinear(tiny_preset.model, cfg.n_pre, cfg.channels, cosine_alpha_bar(1000), x0_from),
                      seed=5, std=0.1).eval()


def test_the_x0_head_gives_x0_at_the_top_and_the_eps_head_below(tiny_preset):
    from export.diffusion import cosine_alpha_bar
    from export.model import TransLinear
    net = _x0_student(tiny_preset)
    cfg = tiny_preset.dataset
    plain = TransLinear(tiny_preset.model, cfg.n_pre, cfg.channels)
    missing, unexpected = plain.load_state_dict(net.state_dict(), strict=False)
    assert not missing and sorted(unexpected) == ["eps_eps", "eps_x", "eps_x0", "x0_out.bias", "x0_out.weight"]
    f = _feeds(6, cfg.n_pre, cfg.channels, seed=2)
    f["t"] = np.array([0, 452, 899, 900, 991, 999], dtype=np.int64)
    eps = torch.from_numpy(_torch(net, f))
    below = f["t"] < 900
    assert torch.allclose(eps[below], torch.from_numpy(_torch(plain, f))[below], atol=1e-6)
    ab = torch.tensor(cosine_alpha_bar(1000)[f["t"]], dtype=torch.float32)[:, None, None]
    x = torch.from_numpy(f["x_t"])
    with torch.no_grad():
        x0 = net.x0_out(net.features(*(torch.from_numpy(f[k]) for k in ("x_t", "t", "cond", "cond_mask"))))
    got = (x - (1 - ab).sqrt() * eps) / ab.sqrt()                  # the sampler's x0 from the eps it gets
    assert torch.allclose(got[~below], x0[~below], atol=2e-3 * float(x0.abs().max()))
    assert not torch.allclose(got[below], x0[below], atol=1e-2)


def test_a_student_with_an_x0_head_exports_and_loads_back(tmp_path, tiny_preset):
    from export.model import TopX0TransLinear
    from export.onnx_export import export_onnx, torch_from_onnx
    net = _x0_student(tiny_preset, x0_from=800)
    path = tmp_path / "student.onnx"
    export_onnx(net, tiny_preset, path)
    cfg = tiny_preset.dataset
    f = _feeds(5, cfg.n_pre, cfg.channels, seed=4)
    f["t"] = np.array([10, 799, 800, 950, 991], dtype=np.int64)
    got = _session(path).run(None, f)[0]
    np.testing.assert_allclose(got, _torch(net, f), atol=1e-4)
    back = torch_from_onnx(path, tiny_preset)
    assert isinstance(back, TopX0TransLinear)
    sd, sd2 = net.state_dict(), back.state_dict()
    assert sd.keys() == sd2.keys() and all(torch.equal(sd[k], sd2[k]) for k in sd)
