"""The data protocol. Default tier: synthetic arrays only. Tier `data`: the real
files (skipped, with the path looked for, when they are missing)."""
from __future__ import annotations

import io
import struct
import tokenize
import zipfile
import zlib

import numpy as np
import pytest

from conftest import ROOT, require_data
from export.data import (BONE_LENGTHS, FILES, H36M_PARENTS, H36M_TEST, H36M_TRAIN, HUMANEVA_PARENTS,
                         SKELETONS, DataError, TrainSampler, augment_batch, data_dir, load_npz,
                         multimodal_gt, to_model_space)
from export.data import test_windows as make_test_windows   # not a test: keep it out of collection
from export.metrics import summarize, window_metrics

# ------------------------------------------------------------- model space --


def test_to_model_space_drops_root_and_is_root_relative():
    rng = np.random.default_rng(0)
    seq = rng.normal(size=(6, 17, 3)).astype(np.float32)
    out = to_model_space(seq)
    assert out.shape == (6, 48) and out.dtype == np.float32
    for j in range(1, 17):
        np.testing.assert_allclose(out[:, 3 * (j - 1):3 * j], seq[:, j] - seq[:, 0], rtol=0, atol=1e-6)
    # invariant to a per-frame translation of the whole body
    moved = seq + rng.normal(size=(6, 1, 3)).astype(np.float32) * 10
    np.testing.assert_allclose(to_model_space(moved), out, atol=1e-5)
    # layout 3*joint + xyz: joint 1 (RHip) y is channel 1*... of the root-less joint 0
    assert out[2, 4] == pytest.approx(seq[2, 2, 1] - seq[2, 0, 1], abs=1e-6)


# ---------------------------------------------------------------- windows --

N, STEP = 125, 25


def _seq(T, tag, C=3):
    """frame t of sequence `tag` holds tag*1000 + t in every channel."""
    return (tag * 1000 + np.arange(T, dtype=np.float32))[:, None].repeat(C, 1)


@pytest.mark.parametrize("extra,count", [(1, 1), (25, 1), (26, 2), (50, 1 + 1), (51, 3)])
def test_test_windows_starts(extra, count):
    w = make_test_windows({"a": _seq(N + extra, 1)}, N, STEP)
    assert w.shape == (count, N, 3)
    # starts range(0, T - N, step): T - N itself is never a start
    assert w[:, 0, 0].tolist() == [1000 + s for s in range(0, extra, STEP)]
    np.testing.assert_array_equal(w[-1, :, 0], 1000 + (count - 1) * STEP + np.arange(N))


def test_test_windows_count_over_sequences():
    test = {"a": _seq(N, 1), "b": _seq(N + 1, 2), "c": _seq(N + 25, 3), "d": _seq(N + 26, 4)}
    w = make_test_windows(test, N, STEP)
    # T = N: 0, N+1: 1, N+25: 1, N+26: 2 windows; sequences in sorted key order
    assert w.shape == (4, N, 3)
    assert w[:, 0, 0].tolist() == [2000, 3000, 4000, 4025]


def test_test_windows_empty_when_all_too_short():
    w = make_test_windows({"a": _seq(N, 1), "b": _seq(N - 10, 2)}, N, STEP)
    assert w.shape == (0, N, 3)


def test_multimodal_gt_uses_frame_h_minus_1_and_includes_itself():
    H, F, C = 3, 2, 3
    W = 4
    win = np.zeros((W, H + F, C), np.float32)
    # poses at frame H-1: w0 (0,0,0); w1 0.2 from w0; w2 0.6 from w0 and 0.4 from w1; w3 far
    win[0, H - 1] = [0.0, 0.0, 0.0]
    win[1, H - 1] = [0.2, 0.0, 0.0]
    win[2, H - 1] = [0.6, 0.0, 0.0]
    win[3, H - 1] = [0.0, 0.0, 5.0]
    # other frames disagree wildly: they must not matter
    win[:, :H - 1] = np.array([0.0, 10.0, -10.0, 3.0])[:, None, None]
    win[:, H:] = (np.arange(W, dtype=np.float32) * 100)[:, None, None] + np.arange(F)[None, :, None]
    mm = multimodal_gt(win, H, 0.5)
    assert len(mm) == W
    fut_ids = [sorted(set((m[:, 0, 0] // 100).astype(int).tolist())) for m in mm]
    assert fut_ids == [[0, 1], [0, 1, 2], [1, 2], [3]]
    for i, m in enumerate(mm):
        assert m.shape[1:] == (F, C)
        # the futures themselves, frames H.. of the chosen windows
        for f in m:
            j = int(f[0, 0] // 100)
            np.testing.assert_array_equal(f, win[j, H:])
    # a larger threshold takes in w0-w2 for everyone but w3
    assert [len(m) for m in multimodal_gt(win, H, 0.61)] == [3, 3, 3, 1]


def test_protocol_subset_keeps_neighbours_from_the_whole_set():
    """A subset's windows are every Nth, but their multimodal futures still come from all
    windows (the neighbours of window 2 include windows 1 and 3, which the subset drops)."""
    from export.config import DatasetConfig
    from export.data import Protocol
    H, F, C, W = 2, 3, 3, 6
    win = np.zeros((W, H + F, C), np.float32)
    win[:, H - 1, 0] = [0.0, 0.0, 0.1, 0.2, 5.0, 5.0]
    win[:, H:] = np.arange(W, dtype=np.float32)[:, None, None]
    proto = Protocol(DatasetConfig("toy", 50, H, F, 3, 2, 1, 0.5), win, multimodal_gt(win, H, 0.5))
    sub = proto.subset(2)                                       # windows 0, 2, 4
    np.testing.assert_array_equal(sub.windows, win[[0, 2, 4]])
    assert [sorted(m[:, 0, 0].astype(int).tolist()) for m in sub.mm_gt] == [[0, 1, 2, 3], [0, 1, 2, 3], [4, 5]]
    assert len(sub.mm_gt) == 3 and sub.mm_gt[1].shape == (4, F, C)
    # the futures are held once: the multimodal ground truth is indices into one array
    assert sub.mm_gt.futures.base is win or sub.mm_gt.futures.base is win.base


def test_multimodal_gt_l2_over_whole_pose():
    # two joints differ by (0.3, 0, 0) and (0.4, 0, 0): L2 over the 6 values 0.5 (not < 0.5),
    # per-joint max 0.4 and mean 0.35 would both be < 0.5
    H, C = 1, 6
    win = np.zeros((2, 2, C), np.float32)
    win[1, 0] = [0.3, 0, 0, 0.4, 0, 0]
    assert [len(m) for m in multimodal_gt(win, H, 0.49)] == [1, 1]
    assert [len(m) for m in multimodal_gt(win, H, 0.51)] == [2, 2]


# --------------------------------------------------------------- training --


def test_train_sampler_draws_windows_of_given_sequences():
    n = 10
    train = {"S1": [_seq(40, 1)], "S2": [_seq(n - 1, 2), _seq(n + 3, 3)]}   # tag 2 is too short
    s = TrainSampler(train, n, seed=0)
    b = s.batch(400, augment=False)
    assert b.shape == (400, n, 3) and b.dtype == np.float32
    tags = (b[:, 0, 0] // 1000).astype(int)
    assert set(tags.tolist()) == {1, 3}
    starts = b[:, 0, 0] - tags * 1000
    # contiguous windows of one sequence
    np.testing.assert_array_equal(b[:, :, 0] - b[:, :1, 0], np.broadcast_to(np.arange(n), (400, n)))
    # every start in [0, T - N], the last one included
    assert set(starts[tags == 3].astype(int).tolist()) == {0, 1, 2, 3}
    assert starts[tags == 1].min() >= 0 and starts[tags == 1].max() <= 30
    # a subject uniformly (not a sequence or a frame uniformly): S1 about half of the draws
    assert 0.4 < np.mean(tags == 1) < 0.6


def test_train_sampler_is_seeded():
    train = {"S1": [_seq(300, 1)], "S5": [_seq(200, 5)]}
    a = TrainSampler(train, 50, seed=3).batch(8)
    b = TrainSampler(train, 50, seed=3).batch(8)
    np.testing.assert_array_equal(a, b)


def _bone_lengths(x, parents):
    """x [..., 3*(J-1)] root-relative -> [..., J-1] distances to the parent."""
    p = x.reshape(*x.shape[:-1], -1, 3)
    full = np.concatenate([np.zeros_like(p[..., :1, :]), p], axis=-2)
    return np.stack([np.linalg.norm(full[..., j, :] - full[..., parents[j], :], axis=-1)
                     for j in range(1, len(parents))], -1)


def test_augment_batch_preserves_bones_and_height():
    rng = np.random.default_rng(0)
    x = rng.normal(0, 0.3, size=(4, 7, 48)).astype(np.float32)
    x0 = x.copy()
    changed = 0
    for seed in range(12):
        y = augment_batch(x, np.random.default_rng(seed))
        np.testing.assert_array_equal(x, x0)                      # input untouched
        assert y.shape == x.shape
        p, q = x.reshape(4, 7, 16, 3), y.reshape(4, 7, 16, 3)
        np.testing.assert_array_equal(q[..., 2], p[..., 2])       # z (vertical) untouched
        np.testing.assert_allclose(np.linalg.norm(q[..., :2], axis=-1),
                                   np.linalg.norm(p[..., :2], axis=-1), atol=1e-5)
        np.testing.assert_allclose(_bone_lengths(y, H36M_PARENTS), _bone_lengths(x, H36M_PARENTS), atol=1e-5)
        # one transform for the whole batch: the same 2x2 map for every joint and frame
        A, *_ = np.linalg.lstsq(p[..., :2].reshape(-1, 2), q[..., :2].reshape(-1, 2), rcond=None)
        np.testing.assert_allclose(p[..., :2].reshape(-1, 2) @ A, q[..., :2].reshape(-1, 2), atol=1e-5)
        np.testing.assert_allclose(A.T @ A, np.eye(2), atol=1e-5)  # orthogonal
        changed += not np.allclose(y, x)
    assert changed >= 6      # the transforms do happen (p = 0.5 each)


# ------------------------------------------------------------------ files --


def test_data_dir_default_and_env(monkeypatch, tmp_path):
    monkeypatch.delenv("HUMANMAC_DATA", raising=False)
    assert data_dir() == ROOT.parent / "shared" / "data"
    monkeypatch.setenv("HUMANMAC_DATA", str(tmp_path))
    assert data_dir() == tmp_path
    assert data_dir(tmp_path / "x") == tmp_path / "x"


@pytest.mark.parametrize("dataset", ["h36m", "humaneva"])
def test_load_npz_missing_file(dataset, tmp_path):
    with pytest.raises(DataError) as ei:
        load_npz(dataset, tmp_path)
    msg = str(ei.value)
    assert str(tmp_path / FILES[dataset]) in msg
    assert "HUMANMAC_DATA" in msg


def test_load_npz_missing_file_via_env(monkeypatch, tmp_path):
    monkeypatch.setenv("HUMANMAC_DATA", str(tmp_path))
    with pytest.raises(DataError, match="HUMANMAC_DATA") as ei:
        load_npz("h36m")
    assert str(tmp_path / FILES["h36m"]) in str(ei.value)


def _good_npz(compressed=False, joints=17) -> bytes:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **{"S1/Walking": np.zeros((30, joints, 3), np.float32)})
    return buf.getvalue()


def test_load_npz_roundtrip(tmp_path):
    (tmp_path / FILES["h36m"]).write_bytes(_good_npz(compressed=True))
    out = load_npz("h36m", tmp_path)
    assert list(out) == ["S1/Walking"] and out["S1/Walking"].shape == (30, 17, 3)


@pytest.mark.parametrize("kind", ["garbage", "empty", "truncated", "bad-crc", "wrong-shape"])
def test_load_npz_corrupt_file_raises_dataerror(kind, tmp_path):
    path = tmp_path / FILES["h36m"]
    good = _good_npz()
    data = {"garbage": bytes(np.random.default_rng(0).integers(0, 256, 2000, dtype=np.uint8)),
            "empty": b"",
            "truncated": good[:len(good) // 2],
            "bad-crc": good[:1000] + b"\x55" * 40 + good[1040:],      # inside the array data
            "wrong-shape": _good_npz(joints=16)}[kind]
    path.write_bytes(data)
    with pytest.raises(DataError) as ei:
        load_npz("h36m", tmp_path)
    assert str(path) in str(ei.value)


LOAD_NPZ_BUG = ("export/data.py load_npz (line 71) catches only OSError/ValueError/BadZipFile/EOFError; "
                "other read failures of a corrupt file escape instead of DataError")


def test_load_npz_corrupt_deflate_stream_raises_dataerror(tmp_path):
    b = bytearray(_good_npz(compressed=True))
    zi = zipfile.ZipFile(io.BytesIO(bytes(b))).infolist()[0]
    n, e = struct.unpack("<HH", b[zi.header_offset + 26:zi.header_offset + 30])
    b[zi.header_offset + 30 + n + e] = 0x07          # deflate block header BTYPE = 11 (invalid)
    (tmp_path / FILES["h36m"]).write_bytes(bytes(b))
    with pytest.raises(DataError):
        load_npz("h36m", tmp_path)


def test_load_npz_corrupt_npy_header_raises_dataerror(tmp_path):
    good = _good_npz()
    i = good.index(b"{'descr'")
    (tmp_path / FILES["h36m"]).write_bytes(good[:i + 26] + b"\x55" * 40 + good[i + 66:])
    with pytest.raises(DataError):
        load_npz("h36m", tmp_path)


def test_skeleton_tables():
    for name, joints in (("h36m", 17), ("humaneva", 15)):
        names, parents = SKELETONS[name]
        assert len(names) == len(parents) == len(BONE_LENGTHS[name]) == joints
        assert parents[0] == -1 and all(0 <= p < j for j, p in enumerate(parents) if j)
    assert H36M_PARENTS == [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15]
    assert HUMANEVA_PARENTS == [-1, 0, 1, 2, 3, 1, 5, 6, 0, 8, 9, 0, 11, 12, 1]
    assert H36M_TRAIN == ["S1", "S5", "S6", "S7", "S8"] and H36M_TEST == ["S9", "S11"]


# ------------------------------------------------------------ tier: data --

ZERO_VELOCITY = {
    "h36m": {"ADE": 0.5905, "FDE": 0.8752, "MMADE": 0.6759, "MMFDE": 0.8991},
    "humaneva": {"ADE": 0.5652, "FDE": 0.7493, "MMADE": 0.6208, "MMFDE": 0.7543},
}


def _zero_velocity(proto):
    H = proto.cfg.t_his
    rows = []
    for w, mm in zip(proto.windows, proto.mm_gt):
        pred = np.repeat(w[H - 1:H], proto.cfg.t_pred, axis=0)[None]     # K = 1
        rows.append(window_metrics(pred, w[H:], mm))
    return summarize(rows)


@pytest.mark.data
def test_h36m_test_windows(h36m_protocol):
    _, proto = h36m_protocol
    assert proto.windows.shape == (4938, 125, 48)
    assert len(proto.mm_gt) == 4938
    assert all(m.shape[1:] == (100, 48) and len(m) >= 1 for m in proto.mm_gt)


@pytest.mark.data
def test_humaneva_test_windows(humaneva_protocol):
    _, proto = humaneva_protocol
    assert proto.windows.shape == (188, 75, 42)
    assert all(m.shape[1:] == (60, 42) and len(m) >= 1 for m in proto.mm_gt)


@pytest.mark.data
@pytest.mark.parametrize("name", ["h36m", "humaneva"])
def test_zero_velocity_baseline(name, request):
    _, proto = request.getfixturevalue(f"{name}_protocol")
    got = _zero_velocity(proto)
    assert got["APD"] == 0.0
    for k, v in ZERO_VELOCITY[name].items():
        assert got[k] == pytest.approx(v, abs=1e-4), (k, got)


@pytest.mark.data
def test_h36m_train_subjects(h36m_protocol):
    train, _ = h36m_protocol
    assert sorted(train) == ["S1", "S5", "S6", "S7", "S8"]
    assert all(len(v) > 0 for v in train.values())
    assert all(s.shape[1] == 48 for v in train.values() for s in v)


@pytest.mark.data
def test_humaneva_train_subjects(humaneva_protocol):
    train, _ = humaneva_protocol
    assert sorted(train) == ["S1", "S2", "S3"]
    assert all(s.shape[0] >= 75 for v in train.values() for s in v)   # short sequences skipped


def _check_bone_lengths(name, train):
    parents = SKELETONS[name][1]
    frames = np.concatenate([s for v in train.values() for s in v])
    mean = np.concatenate([[0.0], _bone_lengths(frames, parents).mean(0)])
    np.testing.assert_allclose(BONE_LENGTHS[name], mean, atol=1e-3, rtol=0)


@pytest.mark.data
def test_bone_lengths_h36m(h36m_protocol):
    _check_bone_lengths("h36m", h36m_protocol[0])


@pytest.mark.data
def test_bone_lengths_humaneva(humaneva_protocol):
    _check_bone_lengths("humaneva", humaneva_protocol[0])


@pytest.mark.data
def test_evaluate_scores_batch_by_batch_as_the_whole_set(humaneva_protocol):
    """export.evaluate scores each batch of windows as it comes (to keep the full H36M set in
    memory budget); its numbers are those of scoring all samples at once."""
    import types

    from export.config import get_preset
    from export.evaluate import OrtNet, evaluate
    from export.predict import predict_windows
    model = ROOT / "public" / "models" / "humaneva-web.fp16.onnx"
    args = types.SimpleNamespace(model=str(model), dataset="humaneva", samples=4, steps=5, sampler="ddim",
                                 grid="uniform", every=20, baseline=None, seed=3, threads=1, batch_windows=3,
                                 data=None, x0_clip=0, rigid="off")
    row = evaluate(args)
    _, proto = humaneva_protocol
    sub = proto.subset(20)
    H = sub.cfg.t_his
    import json
    man = json.loads(model.with_suffix(".json").read_text())       # evaluate samples as the manifest says
    s = predict_windows(OrtNet(model, 1), get_preset(man["training"]["preset"]), sub.windows[:, :H], 4, 5, seed=3,
                        batch_windows=3, mod_test=man["mod_test"], cond_per=man.get("cond_per", "window"))
    whole = summarize([window_metrics(s[w, :, H:], sub.windows[w, H:], sub.mm_gt[w]) for w in range(len(s))])
    assert row["windows"] == len(sub.windows) == 10
    for k in ("APD", "ADE", "FDE", "MMADE", "MMFDE"):
        assert row[k] == pytest.approx(whole[k], abs=1e-9), k
    zero = evaluate(types.SimpleNamespace(model=None, dataset="humaneva", every=1, baseline="zero", data=None))
    for k, v in ZERO_VELOCITY["humaneva"].items():
        assert zero[k] == pytest.approx(v, abs=1e-4)


@pytest.mark.data
@pytest.mark.parametrize("model_id", ["h36m-web", "h36m-web-2step", "humaneva-web"])
def test_evaluate_reproduces_the_manifests_rows(model_id, capsys):
    """The shipped manifests' measured rows come from `python -m export.evaluate` on the ONNX file:
    its cheap rows (at most 60 windows) are re-run here with their recorded command, and give the
    recorded numbers (to the 4 decimals the manifest keeps, with room for thread-count rounding)."""
    import json
    import shlex

    from export.evaluate import main as evaluate_main
    from export.fp32 import ensure_fp32
    man = json.loads((ROOT / "public" / "models" / f"{model_id}.json").read_text())
    require_data(man["dataset"])
    # rows measured on this very file (rows that name another sha256 were measured on an earlier export)
    rows = [r for r in man["metrics"] if r["windows"] <= 60 and r.get("onnx_sha256", man["sha256"]) == man["sha256"]]
    assert rows, f"{model_id}.json has no row on a small subset to check"
    model = ensure_fp32(ROOT / "public" / "models" / f"{model_id}.onnx")   # regenerated from the fp16 file if absent
    for r in rows:
        argv = shlex.split(r["command"])[3:]                 # after "python -m export.evaluate"
        assert argv[argv.index("--model") + 1] == f"public/models/{model_id}.onnx"
        argv[argv.index("--model") + 1] = str(model)
        if "--rigid" not in argv:                            # rows without the key were sampled without the projection
            argv += ["--rigid", r.get("rigid", "off")]
        capsys.readouterr()
        assert evaluate_main(argv) == 0
        got = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert got["windows"] == r["windows"] and got["steps"] == r["steps"] and got["grid"] == r["grid"]
        for k in ("APD", "ADE", "FDE", "MMADE", "MMFDE"):
            assert got[k] == pytest.approx(r[k], abs=3e-4), (r["command"], k)
