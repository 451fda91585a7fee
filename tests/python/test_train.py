"""The training schedule and the continued-run (init_from) path of export.train."""
import json

import pytest
import torch

from export.config import get_preset
from export.train import lr_at, main as train_main


def test_reference_like_schedule_warmup_and_halvings():
    p = get_preset("h36m-web")
    assert lr_at(0, p) == pytest.approx(1e-3 / 500)
    assert lr_at(499, p) == pytest.approx(1e-3)
    assert lr_at(15_999, p) == pytest.approx(1e-3)
    assert lr_at(16_000, p) == pytest.approx(5e-4)
    assert lr_at(22_500, p) == pytest.approx(1e-3 / 16)


def test_cosine_schedule_and_min_snr_weights():
    import dataclasses
    import torch
    from export.diffusion import cosine_alpha_bar
    from export.train import eps_loss
    p = get_preset("h36m-eff-cosine")
    assert lr_at(499, p) == pytest.approx(1e-3)
    assert lr_at(500 + 1250, p) == pytest.approx(5e-4)            # half way through the decay
    assert lr_at(2999, p) == pytest.approx(0.0, abs=1e-6)
    bad = dataclasses.replace(p, train=dataclasses.replace(p.train, lr_schedule="linear"))
    with pytest.raises(ValueError, match="lr_schedule"):
        lr_at(0, bad)
    ab = torch.tensor(cosine_alpha_bar(1000), dtype=torch.float32)
    eps, hat = torch.zeros(2, 3, 4), torch.ones(2, 3, 4)
    t = torch.tensor([10, 900])                                     # SNR far above 5, and far below
    assert eps_loss(hat, eps, t, ab).item() == pytest.approx(1.0)
    snr = (ab[10] / (1 - ab[10])).item()
    assert snr > 5 and (ab[900] / (1 - ab[900])).item() < 5
    assert eps_loss(hat, eps, t, ab, 5.0).item() == pytest.approx((5 / snr + 1) / 2, rel=1e-5)


def test_continued_schedule_counts_from_its_restart():
    p = get_preset("h36m-web-2")
    assert p.train.restart == 23_000 and p.train.init_from == "h36m-web"
    assert lr_at(23_000, p) == pytest.approx(4e-4 / 300)        # warm-up again, from the parent's end
    assert lr_at(23_300, p) == pytest.approx(4e-4)
    assert lr_at(36_999, p) == pytest.approx(4e-4)
    assert lr_at(37_000, p) == pytest.approx(2e-4)
    assert lr_at(51_999, p) == pytest.approx(4e-4 / 16)


def test_continued_run_needs_its_parent(tmp_path, capsys):
    assert train_main(["--preset", "h36m-web-2", "--ckpt-dir", str(tmp_path / "run"), "--data", str(tmp_path)]) == 2
    assert "--init-from" in capsys.readouterr().err


def _fake_parent(folder, it=23_000, preset="h36m-web"):
    folder.mkdir()
    torch.save({"preset": preset, "it": it, "wall": 7200.0, "model": {"w": torch.ones(2)}}, folder / "last.pt")
    rows = [{"it": 50, "loss": 0.5, "lr": 1e-3, "it_s": 8.0, "wall_h": 0.01},
            {"it": 22_000, "ADE": 0.49, "FDE": 0.65, "windows": 50, "K": 10, "steps": 20, "kind": "curve"},
            {"it": 23_000, "loss": 0.04, "lr": 6e-5, "it_s": 8.0, "wall_h": 2.0},
            {"it": 23_050, "loss": 0.05, "lr": 1e-4, "it_s": 8.0, "wall_h": 2.01}]   # logged after the checkpoint
    (folder / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (folder / "config.json").write_text(json.dumps({"preset": {"name": preset}}))


def test_init_continued_takes_the_parents_state_log_and_notes_it(tmp_path):
    from export.record import record
    from export.train import init_continued
    parent, run = tmp_path / "parent", tmp_path / "run"
    _fake_parent(parent)
    init_continued(run, parent, get_preset("h36m-web-2"), params=123)
    st = torch.load(run / "last.pt", weights_only=False)
    assert st["preset"] == "h36m-web-2" and st["it"] == 23_000 and torch.equal(st["model"]["w"], torch.ones(2))
    logged = [json.loads(l)["it"] for l in (run / "log.jsonl").read_text().splitlines()]
    assert logged == [50, 22_000, 23_000]                                       # nothing past the checkpoint
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["init_from"]["preset"] == "h36m-web" and cfg["init_from"]["wall_h"] == 2.0 and cfg["params"] == 123
    rec = record(run, "h36m-web-2")
    assert rec["iterations"] == 23_000 and rec["learning_curve"][0]["it"] == 22_000
    assert rec["continued_from"]["preset"] == "h36m-web" and rec["continued_from"]["iterations"] == 23_000
    assert list(rec["continued_from"]["config"]["milestones"]) == [16, 19, 21, 22]    # the parent's schedule, not ours
    assert not (run / "last.pt.tmp").exists()


@pytest.mark.parametrize("what, match", [("it", "at iteration 22000"), ("preset", "is h36m-web-long"),
                                         ("missing", "no log.jsonl")])
def test_init_continued_refuses_a_wrong_parent(tmp_path, what, match):
    from export.train import init_continued
    parent = tmp_path / "parent"
    _fake_parent(parent, it=22_000 if what == "it" else 23_000, preset="h36m-web-long" if what == "preset" else "h36m-web")
    if what == "missing":
        (parent / "log.jsonl").unlink()
    with pytest.raises(ValueError, match=match):
        init_continued(tmp_path / "run", parent, get_preset("h36m-web-2"), params=1)
    assert not (tmp_path / "run" / "last.pt").exists()


def test_init_from_is_refused_for_a_preset_that_starts_from_scratch(tmp_path, capsys):
    assert train_main(["--preset", "h36m-web", "--ckpt-dir", str(tmp_path / "run"), "--init-from", str(tmp_path)]) == 2
    assert "starts from scratch" in capsys.readouterr().err


def test_record_lists_the_whole_chain_of_schedules(tmp_path):
    """h36m-web-3 continues h36m-web-2, which continues h36m-web: the record names all three, with
    the iterations each covered, its lr halvings in absolute iterations and the hours at its end."""
    from export.record import lineage, markdown, record
    run = tmp_path / "run"
    run.mkdir()
    rows = [{"it": it, "loss": 0.05, "lr": 1e-4, "it_s": 7.0, "wall_h": h}
            for it, h in [(50, 0.01), (23_000, 1.5), (52_000, 3.2), (60_000, 3.6)]]
    (run / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run / "config.json").write_text(json.dumps({"preset": {"name": "h36m-web-3", "model": {}},
                                                 "init_from": {"preset": "h36m-web-2", "it": 52_000, "wall_h": 3.2}}))
    chain = lineage("h36m-web-3", rows)
    assert [(l["preset"], l["from"], l["to"], l["wall_clock_hours"]) for l in chain] == [
        ("h36m-web", 0, 23_000, 1.5), ("h36m-web-2", 23_000, 52_000, 3.2), ("h36m-web-3", 52_000, 60_000, 3.6)]
    assert chain[1]["milestones"] == [37_000, 43_000, 47_000, 50_000] and chain[1]["lr"] == 4e-4
    assert chain[2]["milestones"] == [70_000, 78_000, 84_000, 88_000]
    md = markdown(record(run, "h36m-web-3"))
    assert "| h36m-web-2 | 23000-52000 | 0.0004 | 300 | 37000, 43000, 47000, 50000 | 3.2 h |" in md
    assert lineage("h36m-web", rows[:2]) == [{"preset": "h36m-web", "from": 0, "to": 23_000, "wall_clock_hours": 1.5,
                                               "lr": 1e-3, "warmup": 500,
                                               "milestones": [16_000, 19_000, 21_000, 22_000]}]
    assert "iterations 0-52000: the run of preset h36m-web-2" not in md    # the table says it right: 23000-52000
    # a log thinned by a manifest (a continuation from the shipped file): each link's hours are its
    # last row's before its end, and a link without any row says so instead of "None h"
    thin = [rows[0], {**rows[1], "it": 22_400, "wall_h": 1.45}, rows[3]]
    assert [l["wall_clock_hours"] for l in lineage("h36m-web-3", thin)] == [1.45, None, 3.6]
    md = markdown({**record(run, "h36m-web-3"), "lineage": lineage("h36m-web-3", thin)})
    table = [l for l in md.splitlines() if l.startswith("| h36m-web")]
    assert table[1].endswith("| 37000, 43000, 47000, 50000 | – |") and table[0].endswith("| 1.45 h |")
    assert not any("None" in l for l in table)


def test_record_states_the_runs_own_overrides_and_hardware(tmp_path):
    """A run's --bf16/--batch/--iterations and its device go into the record, not the preset's."""
    from export.record import record
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.jsonl").write_text(json.dumps({"it": 500, "loss": 0.1, "lr": 1e-3, "it_s": 4.0, "wall_h": 0.03}) + "\n")
    base = {"preset": {"name": "h36m-web", "model": {}, "train": {"bf16": True}}, "host": "x86_64", "threads": 2}
    (run / "config.json").write_text(json.dumps({**base, "overrides": {"bf16": False, "batch": 128}}))
    rec = record(run, "h36m-web")
    assert rec["config"]["bf16"] is False and rec["config"]["batch"] == 128 and rec["config"]["iterations"] == 23_000
    assert rec["hardware"] == "x86_64, 2 CPU threads, no GPU"
    (run / "config.json").write_text(json.dumps({**base, "preset": {"name": "h36m-web", "model": {}, "train": {"bf16": False}}}))
    assert record(run, "h36m-web")["config"]["bf16"] is False          # an older run: the bf16 it started with
    (run / "config.json").write_text(json.dumps({**base, "overrides": {"iterations": 9000}, "device": "cuda",
                                                 "world_size": 2, "gpu": "NVIDIA H100 80GB HBM3"}))
    rec = record(run, "h36m-web")
    assert rec["config"]["iterations"] == 9000 and rec["config"]["bf16"] is True
    assert rec["hardware"] == "2 x NVIDIA H100 80GB HBM3 (host x86_64)"
