"""Progressive distillation (export/distill.py): the student's grid, the target of two teacher steps with
DCT-completion between them, the problems drawn as the app poses them, and a resumable run on synthetic data."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from export.config import H36M, DistillConfig, get_preset
from export.diffusion import TorchDCT, cosine_alpha_bar, time_grid
from export.distill import (Stepper, best_of_distance, draw_steps, energy_distance, main as distill_main, problems, record,
                            spread, stage_grid, teacher_target)
from export.data import GROUPS

ROOT = Path(__file__).resolve().parents[2]
AB = cosine_alpha_bar(1000)


def test_the_students_grid_is_every_other_point_of_the_teachers():
    seq, mid, prev = stage_grid(4, "signal", AB)
    t8, p8 = time_grid(8, 1000, "signal", AB)
    assert seq.tolist() == [452, 658, 831, 991] and prev.tolist() == [0, 452, 658, 831]
    assert mid.tolist() == t8[0::2].tolist() == [313, 562, 747, 912]
    assert stage_grid(1, "signal", AB)[0].tolist() == [991]
    with pytest.raises(ValueError, match="not every other point"):
        stage_grid(4, "uniform", AB)                 # the reference's grid starts at 1000/S + 1: no nesting
    # 8 steps into 2 directly (DistillConfig.span 4): each row's teacher points in the order they are passed
    seq, mids, prev = stage_grid(2, "signal", AB, span=4)
    assert seq.tolist() == [658, 991] and prev.tolist() == [0, 658]
    assert mids.tolist() == [[562, 452, 313], [912, 831, 747]]


class _Lin(torch.nn.Module):
    """A teacher whose eps is not exact: its targets depend on x_t."""
    def forward(self, x, t, cond, cm):
        return 0.9 * x + 0.01 * t[:, None, None].float() / 1000


def _inexact_teacher_problem(B: int, seed: int):
    """(_Lin teacher, Stepper, x_t, the observation's mask, y_known, cond, cond_mask, completion noise z) for B rows."""
    dct = TorchDCT(H36M.n_frames, H36M.n_pre)
    g = torch.Generator().manual_seed(seed)
    L, C = H36M.n_pre, H36M.channels
    x = torch.randn(B, L, C, generator=g)
    mask = torch.zeros(B, H36M.n_frames, C)
    mask[:, :H36M.t_his] = 1.0
    y_known = dct.forward(torch.randn(B, H36M.n_frames, C, generator=g))
    z = torch.randn(B, L, C, generator=g)
    return _Lin(), Stepper(AB, dct, None), x, mask, y_known, torch.zeros(B, L, C), torch.ones(B), z


def test_a_target_over_four_teacher_steps_is_two_halvings_composed():
    """span 4: the target of one student step over four teacher steps is where the teacher's two-step
    targets, applied one after the other, land (same completion noise z throughout)."""
    B = 4
    net, st, x, mask, y_known, cond, cm, z = _inexact_teacher_problem(B, 5)
    full = lambda n: torch.full((B,), n)             # noqa: E731
    tgt = teacher_target(net, st, x, full(991), torch.tensor([[912, 831, 747]] * B), full(658), cond, cm, y_known, mask, z)
    # by hand: two halvings, each a DDIM step of its target, completed at 831 with the same z
    h1 = teacher_target(net, st, x, full(991), full(912), full(831), cond, cm, y_known, mask, z)
    x831 = st.complete(st.step(x, (x - st.coef(full(991))[0] * h1) / st.coef(full(991))[1], full(991), full(831)),
                       y_known, mask, full(831), z)
    h2 = teacher_target(net, st, x831, full(831), full(747), full(658), cond, cm, y_known, mask, z)
    x658 = st.step(x831, (x831 - st.coef(full(831))[0] * h2) / st.coef(full(831))[1], full(831), full(658))
    mine = st.step(x, (x - st.coef(full(991))[0] * tgt) / st.coef(full(991))[1], full(991), full(658))
    assert torch.allclose(mine, x658, atol=1e-4)


class PointMass(torch.nn.Module):
    """The exact eps predictor of data that is a single spectrum y*: x0 is y* from any x_t."""

    def __init__(self, y, ab):
        super().__init__()
        self.y, self.ab = y, torch.tensor(ab, dtype=torch.float32)

    def forward(self, x, t, cond, cm):
        a = self.ab[t].sqrt()[:, None, None]
        return (x - a * self.y) / (1 - a ** 2).sqrt()


def test_two_exact_teacher_steps_give_the_data_as_target_with_completion_between():
    dct = TorchDCT(H36M.n_frames, H36M.n_pre)
    g = torch.Generator().manual_seed(0)
    B, L, C = 6, H36M.n_pre, H36M.channels
    y = torch.randn(1, L, C, generator=g)
    st = Stepper(AB, dct, None)
    seq, mid, prev = (torch.tensor(a) for a in stage_grid(2, "signal", AB))
    j = torch.tensor([0, 1, 0, 1, 1, 0])
    x = torch.randn(B, L, C, generator=g)
    mask = torch.zeros(B, H36M.n_frames, C)
    mask[:, :H36M.t_his] = 1.0
    y_known = dct.forward(torch.randn(B, H36M.n_frames, C, generator=g))
    z = torch.randn(B, L, C, generator=g)
    net = PointMass(y, AB)
    cond, cm = torch.zeros(B, L, C), torch.ones(B)
    # without completion, two exact DDIM steps stay on one line: the target is the data itself
    free = teacher_target(net, st, x, seq[j], mid[j], prev[j], cond, cm, y_known, torch.zeros_like(mask), z)
    np.testing.assert_allclose(free.numpy(), y.expand(B, L, C).numpy(), atol=2e-4)
    # with the completion at t' (other known motion, other noise), one DDIM step to the target's x0 lands
    # where the teacher's two steps land
    target = teacher_target(net, st, x, seq[j], mid[j], prev[j], cond, cm, y_known, mask, z)
    assert (target - y).abs().max() > 1e-2
    a, s = st.coef(seq[j])
    a2, s2 = st.coef(prev[j])
    one = a2 * target + s2 * (x - a * target) / s
    xm = st.complete(st.step(x, PointMass(y, AB)(x, seq[j], None, None), seq[j], mid[j]), y_known, mask, mid[j], z)
    two = st.step(xm, PointMass(y, AB)(xm, mid[j], None, None), mid[j], prev[j])
    np.testing.assert_allclose(one.numpy(), two.numpy(), atol=2e-4)
    # the default completion noise continues the noise x_t's known part carries: a function of x_t alone
    a, s = st.coef(seq[j])
    own = teacher_target(net, st, x, seq[j], mid[j], prev[j], cond, cm, y_known, mask)
    same = teacher_target(net, st, x, seq[j], mid[j], prev[j], cond, cm, y_known, mask, (x - a * y_known) / s)
    assert torch.equal(own, same) and (own - target).abs().max() > 1e-3


def test_problems_are_drawn_as_the_app_poses_them():
    rng = np.random.default_rng(0)
    B, N, C, H = 40, H36M.n_frames, H36M.channels, H36M.t_his
    xb = rng.normal(size=(B, N, C)).astype(np.float32)
    groups = GROUPS["h36m"]
    known, mask = problems(xb, H36M, DistillConfig(p_switch=0, p_control=0), groups, rng)
    assert (mask[:, :H] == 1).all() and (mask[:, H:] == 0).all()
    np.testing.assert_allclose(known[:, H:], np.repeat(xb[:, H - 1:H], N - H, 1), atol=1e-6)
    known, mask = problems(xb, H36M, DistillConfig(p_switch=1, p_control=0), groups, rng)
    for b in range(B):
        M = int(mask[b, H:, 0].sum())
        assert 10 <= M <= H36M.t_pred // 2 and (mask[b, N - M:] == 1).all() and (mask[b, H:N - M] == 0).all()
        np.testing.assert_allclose(known[b, N - M:], np.repeat(xb[b, N - M][None], M, 0), atol=1e-6)
    known, mask = problems(xb, H36M, DistillConfig(p_switch=0, p_control=1), groups, rng)
    for b in range(B):
        held = [p for p, js in groups.items() if (mask[b, :, 3 * js[0]] == 1).all()]
        assert held, "a control problem holds at least one part"
        for p in held:
            ch = [3 * j + k for j in groups[p] for k in range(3)]
            np.testing.assert_allclose(known[b][:, ch], xb[b][:, ch], atol=1e-6)
        free = [3 * j for p, js in groups.items() if p not in held for j in js]
        assert (mask[b, H:][:, free] == 0).all()


def test_steps_are_drawn_uniformly_or_with_a_share_at_the_top():
    S, B = 4, 20_000
    j0 = draw_steps(S, B, 0.0, torch.Generator().manual_seed(3))
    assert torch.equal(j0, torch.randint(0, S, (B,), generator=torch.Generator().manual_seed(3)))  # the stream as before
    counts = torch.bincount(j0, minlength=S).double() / B
    assert torch.allclose(counts, torch.full((S,), 1 / S, dtype=torch.float64), atol=0.015)
    j = draw_steps(S, B, 0.6, torch.Generator().manual_seed(3))
    assert int(j.min()) >= 0 and int(j.max()) == S - 1
    share = torch.bincount(j, minlength=S).double() / B
    assert abs(float(share[-1]) - (0.6 + 0.4 / S)) < 0.015                  # the top: p_top, plus its uniform share
    assert torch.allclose(share[:-1], torch.full((S - 1,), 0.4 / S, dtype=torch.float64), atol=0.015)


def test_the_energy_distance_is_the_brute_force_sum_and_punishes_a_collapsed_student():
    """energy_distance against its definition written out pair by pair, and its two uses: near 0 for a
    student drawn as the teacher's samples are, clearly positive for one collapsed on their mean, and its
    gradient spreads a collapsed student's samples apart."""
    g = torch.Generator().manual_seed(0)
    S, T = torch.randn(2, 5, 3, generator=g, dtype=torch.float64), torch.randn(2, 5, 3, generator=g, dtype=torch.float64)
    for k in range(2):
        d = lambda a, b: float((a - b).norm())
        cross = sum(d(S[k, i], T[k, j]) for i in range(5) for j in range(5)) / 25
        ws = sum(d(S[k, i], S[k, j]) for i in range(5) for j in range(5) if i != j) / 20
        wt = sum(d(T[k, i], T[k, j]) for i in range(5) for j in range(5) if i != j) / 20
        assert float(energy_distance(S, T)[k]) == pytest.approx(2 * cross - ws - wt, rel=1e-9)
        apart = sum(d(S[k, i], T[k, j]) for i in range(5) for j in range(5) if i != j) / 20
        assert float(energy_distance(S, T, distinct=True)[k]) == pytest.approx(2 * apart - ws - wt, rel=1e-9)
        assert float(spread(S)[k]) == pytest.approx(ws, rel=1e-9)
    T = torch.randn(1, 256, 6, generator=g)
    same = float(energy_distance(torch.randn(1, 256, 6, generator=g), T))
    collapsed = T.mean(1, keepdim=True).repeat(1, 256, 1) + 0.01 * torch.randn(1, 256, 6, generator=g)
    assert float(energy_distance(collapsed, T)) > 0.5 and abs(same) < 0.05
    c = collapsed.clone().requires_grad_(True)
    energy_distance(c, T).sum().backward()
    step = c.detach() - 50 * c.grad                           # each sample's gradient is 1/256 of its pull
    assert float(spread(step)) > 5 * float(spread(collapsed)) and float(energy_distance(step, T)) < float(energy_distance(collapsed, T))
    # paired sets (row i of both from one noise, so S_i is near T_i): over all pairs the estimate falls below 0,
    # over distinct pairs it stays near 0
    paired = T + 0.05 * torch.randn(1, 256, 6, generator=g)
    assert float(energy_distance(paired, T)) < -0.02 and abs(float(energy_distance(paired, T, distinct=True))) < 0.05


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    from tests.python.test_train_dist import synthetic_h36m
    return synthetic_h36m(tmp_path_factory.mktemp("data"))


def _run(args, preset="h36m-web-2step"):
    return distill_main(["--preset", preset, "--teacher", str(ROOT / "public/models/h36m-web.json"),
                         "--threads", "1", "--iterations", "3", "--no-curve", *args])


def test_a_stopped_distillation_resumes_to_the_same_student(tmp_path, synthetic):
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(whole)]) == 0
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(split), "--stop-after", "4"]) == 0
    st = torch.load(split / "last.pt", weights_only=False)
    assert (st["stage"], st["it"]) == (1, 1) and not (split / "student.pt").exists()   # inside the second stage
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(split)]) == 0
    a = torch.load(whole / "student.pt", weights_only=False)["ema"]
    b = torch.load(split / "student.pt", weights_only=False)["ema"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    # the student moved away from the teacher it started from, and the record describes the run
    from export.onnx_export import torch_from_onnx
    t = torch_from_onnx(ROOT / "public/models/h36m-web.fp16.onnx", get_preset("h36m-web-2step")).state_dict()
    assert any(not torch.equal(a[k], t[k]) for k in a)
    rec = record(whole)
    assert rec["chain"] == [8, 4, 2] and rec["iterations"] == 6 and rec["distilled_from"]["steps"] == 8
    assert json.loads((whole / "record.json").read_text()) == json.loads(json.dumps(rec))   # written at the end
    (whole / "record.json").unlink()
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(whole)]) == 0                  # a finished folder: written again
    assert json.loads((whole / "record.json").read_text())["iterations"] == 6


def test_a_student_preset_must_match_its_teachers_sampler(tmp_path, synthetic, capsys):
    man = json.loads((ROOT / "public/models/h36m-web.json").read_text())
    bad = tmp_path / "teacher.json"
    bad.write_text(json.dumps({**man, "default_steps": 10}))
    (tmp_path / man["onnx"].replace(".onnx", ".fp16.onnx")).symlink_to(ROOT / "public/models/h36m-web.fp16.onnx")
    assert distill_main(["--preset", "h36m-web-2step", "--teacher", str(bad), "--data", str(synthetic),
                         "--ckpt-dir", str(tmp_path / "run")]) == 2
    assert "10 steps cannot be halved 2 times" in capsys.readouterr().err


def test_a_student_with_an_x0_head_starts_at_the_fit_and_resumes_through_its_second_stage(tmp_path, synthetic, capsys):
    """h36m-web-2step-x0: the x0 head at the top starts at the least-squares fit of the top step's targets
    (better than predicting 0 there), and a run stopped in its second stage, where the first stage's
    student (with its head) teaches, ends on the same student."""
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(whole)], "h36m-web-2step-x0") == 0
    out = capsys.readouterr().out
    rms, rms0 = float(out.split("RMS ")[1].split()[0]), float(out.split("(theirs ")[1].split(")")[0])
    assert 0 < rms < rms0                             # the fit explains the targets better than a head predicting 0
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(split), "--stop-after", "4"], "h36m-web-2step-x0") == 0
    st = torch.load(split / "last.pt", weights_only=False)
    assert (st["stage"], st["it"]) == (1, 1) and "x0_out.weight" in st["teacher"]
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(split)], "h36m-web-2step-x0") == 0
    a = torch.load(whole / "student.pt", weights_only=False)["ema"]
    b = torch.load(split / "student.pt", weights_only=False)["ema"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert (a["eps_eps"][:900] == 1).all() and (a["eps_eps"][900:] == 0).all()
    from export.model import TopX0TransLinear
    from export.onnx_export import load_ema
    assert isinstance(load_ema(get_preset("h36m-web-2step-x0"), whole / "student.pt"), TopX0TransLinear)


def test_a_direct_run_distils_eight_steps_into_two_in_one_stage(tmp_path, synthetic):
    """h36m-web-2step-direct (span 4, one stage): a run stopped inside its stage ends on the same student."""
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(whole), "--iterations", "4"], "h36m-web-2step-direct") == 0
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(split), "--iterations", "4", "--stop-after", "2"],
                "h36m-web-2step-direct") == 0
    assert torch.load(split / "last.pt", weights_only=False)["it"] == 2
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(split), "--iterations", "4"], "h36m-web-2step-direct") == 0
    a = torch.load(whole / "student.pt", weights_only=False)["ema"]
    b = torch.load(split / "student.pt", weights_only=False)["ema"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    rec = record(whole)
    assert rec["chain"] == [8, 2] and rec["iterations"] == 4


def test_the_step_probe_reports_every_step_and_the_top_probe_trains_only_the_top(tmp_path, synthetic):
    """export.distill_probe on synthetic data: `steps` gives one row per student step (the stage's grid,
    the error over the targets' spread), and the teacher as its own student misses its two-step targets
    (they are not its one-step results); `top` trains and keeps an EMA that loads back as the same net."""
    from export.distill_probe import Probe, main as probe_main, step_errors
    p = Probe("h36m-web-2step-x0", str(ROOT / "public/models/h36m-web.json"), str(synthetic))
    p.dc = dataclasses.replace(p.dc, batch=8)
    rows = step_errors(p, p.shipped, p.shipped, 1, batches=1)
    assert [(r["t"], r["t_next"]) for r in rows] == [(452, 0), (658, 452), (831, 658), (991, 831)]
    for r in rows:
        assert r["x0_mse"] > 0 and r["spread"] > 0 and r["ratio"] == pytest.approx(r["x0_mse"] / r["spread"])
    stage1 = tmp_path / "stage1.pt"
    torch.save({"ema": p.shipped.state_dict()}, stage1)
    out = tmp_path / "top.pt"
    assert probe_main(["top", "--student", str(stage1), "--iterations", "2", "--batches", "1", "--out", str(out),
                       "--data", str(synthetic), "--threads", "1"]) == 0
    trained = torch.load(out, weights_only=False)["ema"]
    moved = [k for k, v in trained.items() if v.is_floating_point() and not torch.equal(v, p.shipped.state_dict()[k])]
    assert moved and trained.keys() == p.shipped.state_dict().keys()


def test_an_energy_run_starts_from_the_shipped_student_and_resumes_to_the_same_student(tmp_path, synthetic, capsys):
    """h36m-web-2step-energy: --init starts the student (and its EMA) from a shipped student's ONNX weights,
    without the x0 head's least-squares start; a run stopped inside its stage ends on the same student; the
    record names the start. An init of another layout (the teacher, no x0 head) is refused in one line."""
    from export.onnx_export import torch_from_onnx
    preset = get_preset("h36m-web-2step-energy")
    init = ROOT / "public/models/h36m-web-2step.json"
    whole, split = tmp_path / "whole", tmp_path / "split"
    common = ["--data", str(synthetic), "--init", str(init), "--iterations", "4"]
    assert _run([*common, "--ckpt-dir", str(split), "--stop-after", "1"], "h36m-web-2step-energy") == 0
    assert "least-squares" not in capsys.readouterr().out
    start = torch_from_onnx(ROOT / "public/models/h36m-web-2step.fp16.onnx", preset).state_dict()
    teacher = torch_from_onnx(ROOT / "public/models/h36m-web.fp16.onnx", get_preset("h36m-web")).state_dict()
    ema1 = torch.load(split / "last.pt", weights_only=False)["ema"]
    assert ema1.keys() == start.keys()
    gap = lambda a, b: sum(float((a[k] - b[k]).abs().sum()) for k in teacher)
    assert gap(ema1, start) < 0.01 * gap(start, teacher)      # one EMA step (beta 0.998) from the init, not the teacher
    assert _run([*common, "--ckpt-dir", str(split)], "h36m-web-2step-energy") == 0
    assert _run([*common, "--ckpt-dir", str(whole)], "h36m-web-2step-energy") == 0
    a = torch.load(whole / "student.pt", weights_only=False)["ema"]
    b = torch.load(split / "student.pt", weights_only=False)["ema"]
    assert all(torch.equal(a[k], b[k]) for k in a) and any(not torch.equal(a[k], start[k]) for k in a)
    assert record(whole)["init"]["sha256"] == json.loads(init.read_text())["sha256"]
    capsys.readouterr()
    assert _run(["--data", str(synthetic), "--init", str(ROOT / "public/models/h36m-web.json"),
                 "--ckpt-dir", str(tmp_path / "bad")], "h36m-web-2step-energy") == 2
    assert "is not a student of h36m-web-2step-energy's layout" in capsys.readouterr().err


def test_an_end_to_end_energy_run_resumes_to_the_same_student_without_dropout(tmp_path, synthetic):
    """h36m-web-2step-energy-end (the final samples' energy term: both student steps end to end against the
    teacher's 8): started from a run's student.pt, without dropout, a run stopped inside its stage ends on
    the same student, and the record nests the start's own record."""
    first = tmp_path / "first"
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(first), "--iterations", "2",
                 "--init", str(ROOT / "public/models/h36m-web-2step.json")], "h36m-web-2step-energy") == 0
    common = ["--data", str(synthetic), "--init", str(first / "student.pt"), "--iterations", "4"]
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert _run([*common, "--ckpt-dir", str(whole)], "h36m-web-2step-energy-end") == 0
    assert _run([*common, "--ckpt-dir", str(split), "--stop-after", "2"], "h36m-web-2step-energy-end") == 0
    assert _run([*common, "--ckpt-dir", str(split)], "h36m-web-2step-energy-end") == 0
    a = torch.load(whole / "student.pt", weights_only=False)["ema"]
    b = torch.load(split / "student.pt", weights_only=False)["ema"]
    start = torch.load(first / "student.pt", weights_only=False)["ema"]
    assert all(torch.equal(a[k], b[k]) for k in a) and any(not torch.equal(a[k], start[k]) for k in a)
    rec = record(whole)
    assert rec["init"]["checkpoint"] == str(first / "student.pt") and rec["init"]["training"]["preset"] == "h36m-web-2step-energy"
    assert rec["init"]["training"]["init"]["sha256"] == json.loads((ROOT / "public/models/h36m-web-2step.json").read_text())["sha256"]
    assert rec["config"]["dropout"] is False and rec["config"]["energy_cross"] == "distinct"


def test_a_one_call_student_targets_the_teachers_whole_8_step_sample(tmp_path, synthetic):
    """h36m-web-1step (span 8, one stage): the student's one step runs from t = 991 to 0 and its target passes
    all 7 of the teacher's intermediate points; with a teacher whose eps is not exact, that target is the
    teacher's own 8-step sample from the same noise and completion noise (to the t = 0 step's rounding); a
    run from a 2-step student's manifest trains and records the chain 8 -> 1."""
    seq, mids, prev = stage_grid(1, "signal", AB, span=8)
    t8, p8 = time_grid(8, 1000, "signal", AB)
    assert seq.tolist() == [991] and prev.tolist() == [0] and mids.tolist() == [t8[::-1][1:].tolist()]
    B = 3
    net, st, x, mask, y_known, cond, cm, z = _inexact_teacher_problem(B, 3)
    full = lambda n: torch.full((B,), int(n))        # noqa: E731
    tgt = teacher_target(net, st, x, full(991), torch.tensor(mids).expand(B, -1), full(0), cond, cm, y_known, mask, z)
    xs, ts = x, full(991)                            # the teacher's 8 steps by hand, completed between them
    for tn in mids[0]:
        xs = st.complete(st.step(xs, net(xs, ts, cond, cm), ts, full(tn)), y_known, mask, full(tn), z)
        ts = full(tn)
    last = st.step(xs, net(xs, ts, cond, cm), ts, full(0))
    assert torch.allclose(tgt, last, atol=0.02 * float(last.abs().max())) and not torch.allclose(tgt, x, atol=0.1)
    ck = tmp_path / "one"
    assert _run(["--data", str(synthetic), "--ckpt-dir", str(ck), "--iterations", "2",
                 "--init", str(ROOT / "public/models/h36m-web-2step.json")], "h36m-web-1step") == 0
    rec = record(ck)
    assert rec["chain"] == [8, 1] and rec["config"]["span"] == 8 and rec["iterations"] == 2
    assert get_preset("h36m-web-1step").default_steps == 1


def test_energy_settings_that_cannot_work_are_refused(tmp_path, synthetic, capsys, monkeypatch):
    """Energy groups of one noise, more group rows than the batch, an end term without groups, an unknown
    cross mode, or a best-of term without the end term: the run stops before training with one line naming the setting."""
    import export.distill as distill
    base = get_preset("h36m-web-2step-energy")
    for change, words in [(dict(energy_group=1), "energy_group (1)"), (dict(energy_rows=128), "energy_rows (128)"),
                          (dict(energy=0.0, energy_end=0.5), "energy_end needs"), (dict(energy_cross="pairs"), "energy_cross"),
                          (dict(best=0.5), "best scores")]:
        bad = dataclasses.replace(base, distill=dataclasses.replace(base.distill, **change))
        monkeypatch.setattr(distill, "get_preset", lambda name, bad=bad: bad)
        capsys.readouterr()
        assert _run(["--data", str(synthetic), "--ckpt-dir", str(tmp_path / "run")], "h36m-web-2step-energy") == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / "run").exists()


def test_the_best_of_distance_is_the_nearest_sample_and_pulls_only_it():
    """best_of_distance: per group, the distance from the data to its nearest sample, written out; its gradient
    moves that sample towards the data and leaves the others."""
    g = torch.Generator().manual_seed(1)
    S, Y = torch.randn(3, 5, 4, generator=g, dtype=torch.float64), torch.randn(3, 4, generator=g, dtype=torch.float64)
    got = best_of_distance(S, Y)
    for k in range(3):
        d = [float((S[k, i] - Y[k]).norm()) for i in range(5)]
        assert float(got[k]) == pytest.approx(min(d), rel=1e-9)
    s = S.clone().requires_grad_(True)
    best_of_distance(s, Y).sum().backward()
    nearest = [int(np.argmin([float((S[k, i] - Y[k]).norm()) for i in range(5)])) for k in range(3)]
    for k in range(3):
        for i in range(5):
            gi = s.grad[k, i]
            if i == nearest[k]:
                assert torch.allclose(gi, (S[k, i] - Y[k]) / (S[k, i] - Y[k]).norm(), atol=1e-9)
            else:
                assert torch.equal(gi, torch.zeros(4, dtype=torch.float64))


def test_a_run_with_the_best_of_term_differs_from_one_without_it(tmp_path, synthetic):
    """h36m-web-2step-energy-best: the best-of term joins the loss (the same draws without it end on another
    student) and its record says so."""
    common = ["--data", str(synthetic), "--init", str(ROOT / "public/models/h36m-web-2step.json"), "--iterations", "2"]
    assert _run([*common, "--ckpt-dir", str(tmp_path / "best")], "h36m-web-2step-energy-best") == 0
    assert _run([*common, "--ckpt-dir", str(tmp_path / "plain")], "h36m-web-2step-energy-end") == 0
    a = torch.load(tmp_path / "best" / "student.pt", weights_only=False)["ema"]
    c = torch.load(tmp_path / "plain" / "student.pt", weights_only=False)["ema"]
    assert any(not torch.equal(a[k], c[k]) for k in a)
    assert record(tmp_path / "best")["config"]["best"] == 0.5
