"""Configuration as frozen dataclasses with named presets (no YAML).

`get_preset(name)` returns a `Preset`; an unknown name raises a ValueError that
lists the valid ones.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class DatasetConfig:
    name: str                 # "h36m" | "humaneva"
    fps: int                  # frames per second of the data
    t_his: int                # observed frames H
    t_pred: int               # predicted frames F
    n_pre: int                # DCT coefficients kept, L
    joints: int               # joints with the root
    test_step: int            # stride of the test windows
    multimodal_threshold: float = 0.5

    @property
    def n_frames(self) -> int:
        return self.t_his + self.t_pred

    @property
    def channels(self) -> int:
        return 3 * (self.joints - 1)


H36M = DatasetConfig(name="h36m", fps=50, t_his=25, t_pred=100, n_pre=20, joints=17, test_step=25)
HUMANEVA = DatasetConfig(name="humaneva", fps=60, t_his=15, t_pred=60, n_pre=10, joints=15, test_step=15)
DATASETS = {"h36m": H36M, "humaneva": HUMANEVA}


@dataclass(frozen=True)
class ModelConfig:
    d_model: int = 512        # latent width d
    ff: int = 1024            # feed-forward width
    layers: int = 8           # decoder layers (even: U-Net skips pair them)
    heads: int = 8
    dropout: float = 0.2


@dataclass(frozen=True)
class TrainConfig:
    iterations: int = 781 * 1001         # the reference's H36M: 1001 epochs of 781 iterations (50000 windows / batch 64)
    batch: int = 64
    lr: float = 3e-4
    iters_per_epoch: int = 781
    milestones: tuple[int, ...] = (75, 150, 225, 275, 350, 450)   # epochs
    gamma: float = 0.9
    warmup: int = 0                      # linear lr warm-up iterations (0 = the reference)
    ema_beta: float = 0.995
    ema_start: int = 2000                # EMA copies the weights until this step
    mod_train: float = 0.8               # P(conditioning kept) per batch
    bf16: bool = False                   # autocast to bfloat16 on CPU (AMX)
    eval_every: int = 2000               # learning-curve evaluation period (iterations)
    eval_windows_every: int = 100        # learning curve: every Nth test window
    eval_samples: int = 10
    eval_steps: int = 20
    ckpt_every: int = 500
    restart: int = 0                     # a continued run: warm-up and milestones count from here
    init_from: str = ""                  # a continued run: the preset whose final checkpoint it starts from
    lr_schedule: str = "step"            # "step": halvings at the milestones; "cosine": lr -> 0 at `iterations`
    snr_gamma: float = 0.0               # > 0: min-SNR-gamma loss weights min(SNR, gamma) / SNR (Hang et al. 2023); 0: plain MSE


@dataclass(frozen=True)
class DistillConfig:
    """Progressive distillation of a shipped sampler (export/distill.py): `halvings` stages, each
    dividing the teacher's steps by `span` (2: halving them), `iterations` each."""
    halvings: int = 2                    # stages
    iterations: int = 4000               # per stage
    # teacher steps per student step in each stage: 2 halves the steps per stage (progressive distillation);
    # 4 with one stage distils 8 steps into 2 directly, each target four teacher steps
    span: int = 2
    batch: int = 64
    lr: float = 5e-5                     # Adam; linear warm-up, then cosine to 0 within each stage
    warmup: int = 100
    ema_beta: float = 0.998
    grad_clip: float = 1.0
    p_switch: float = 0.2                # problems drawn per window: switch, control, else prediction
    p_control: float = 0.2
    switch_min: int = 10                 # switch targets held over the last M frames, M in switch_min..t_pred/2
    bf16: bool = False                   # bf16 autocast: 1.5x on a CPU with AMX, 7x slower without (AMD EPYC here)
    ckpt_every: int = 250
    x0_from: int = 0                     # > 0: the student predicts x0 itself at t >= x0_from (model.TopX0TransLinear)
    p_top: float = 0.0                   # share of a batch's rows at the top step (pure noise); the rest uniform over the steps
    # energy distance at the top step (distill.energy_distance): weight of the term, and the batch's rows
    # given to it, energy_rows // energy_group windows with energy_group noises each (0 = off)
    energy: float = 0.0
    energy_rows: int = 32
    energy_group: int = 8
    energy_end: float = 0.0              # > 0: also the energy distance of the final samples (both student steps, end to end)
    # the cross term over all pairs of student and teacher samples ("all"), or only over pairs of distinct noises
    # ("distinct": row i of both sets shares its noise, so those pairs are near and bias the estimate below 0)
    energy_cross: str = "all"
    # the student's dropout while it trains (the teacher's 0.1); off, the spread the energy terms see is the sampler's own
    dropout: bool = True
    # > 0 (with energy_end): weight of the best-of-m distance between each energy group's final samples and the
    # window's real continuation (distill.best_of_distance; the "variety loss" of Social GAN): ADE and FDE score
    # the best of K samples, and this pulls the nearest one of each group to the data, not to the teacher
    best: float = 0.0


@dataclass(frozen=True)
class Preset:
    name: str
    dataset: DatasetConfig
    model: ModelConfig
    train: TrainConfig
    noise_steps: int = 1000
    mod_test: float = 1.0                # P(conditioning used) per sampling call
    cond_per: str = "window"             # "window": mod_test per sampling call; "sample": that share of each window's samples
    default_steps: int = 100             # default sampling steps of the shipped model
    default_grid: str = "uniform"        # default time grid (export.diffusion.GRIDS)
    # switch: the target mask is dropped once t <= late_t (the reference: 200, i.e. the
    # last 20 of 100 DDIM steps). The web presets hold it to the end (late_t = 0):
    # with the compact nets the released steps drift off the drawn target (measured in
    # the app with h36m-web: 5.3 cm per joint released vs 0.5 cm held, 20 steps, K=10).
    late_t: int = 200
    # pose-space x0 clipping (not in the reference): each joint of every x0 estimate is kept
    # within x0_clip x its bone chain's length from the root; None = off (the reference)
    x0_clip: float | None = None
    # rigid skeletons (not in the reference, export/rigid.py): where sampling holds every bone at
    # the observed length: "end" (the samples), "x0" (every x0 estimate), "both", "off" (the reference).
    # On every 10th H36M test window "end" and "both" give ADE/FDE about 1 % under "off", "end" the
    # highest APD, and "end" costs nothing per step, so the web presets use it (docs/sampling.md)
    rigid: str = "off"
    # a distilled student (export/distill.py): how it was distilled from its teacher's shipped sampler
    distill: DistillConfig | None = None
    notes: str = ""


_PRESETS: dict[str, Preset] = {}


def _register(p: Preset) -> None:
    _PRESETS[p.name] = p


_register(Preset(
    name="h36m-paper", dataset=H36M, model=ModelConfig(512, 1024, 8, 8, 0.2),
    train=TrainConfig(mod_train=0.8), mod_test=1.0,
    notes="The reference's H36M configuration (about 28.4M parameters)."))
_register(Preset(
    name="humaneva-paper", dataset=HUMANEVA, model=ModelConfig(512, 1024, 4, 8, 0.2),
    train=TrainConfig(iterations=781 * 501, mod_train=1.0), mod_test=0.5,
    notes="The reference's HumanEva-I configuration (about 14.5M parameters, 501 epochs of 781 iterations)."))
# Browser presets: a compact net that a laptop runs at interactive rates and
# that trains on two CPU cores in hours. Deviations from the reference are in
# the optimiser schedule only (warm-up, a larger lr and a faster decay, because
# they train for about a ninth of the reference's iterations); the loss, data protocol,
# schedule and sampler are the reference's.
_register(Preset(
    name="h36m-web", dataset=H36M, model=ModelConfig(256, 512, 4, 8, 0.1),
    train=TrainConfig(iterations=23_000, batch=64, lr=1e-3, warmup=500, iters_per_epoch=1000,
                      milestones=(16, 19, 21, 22), gamma=0.5, mod_train=0.8, bf16=True),
    mod_test=1.0, default_steps=5, default_grid="signal", late_t=0, x0_clip=1.15, rigid="end",
    notes="Compact H36M net for the browser (d=256, ff=512, 4 layers)."))
_register(Preset(
    name="h36m-web-long", dataset=H36M, model=ModelConfig(256, 512, 4, 8, 0.1),
    train=TrainConfig(iterations=120_000, batch=64, lr=1e-3, warmup=500, iters_per_epoch=1000,
                      milestones=(60, 80, 95, 105, 115), gamma=0.5, mod_train=0.8, bf16=True),
    mod_test=1.0, default_steps=5, default_grid="signal", late_t=0, x0_clip=1.15, rigid="end",
    notes="h36m-web's net and recipe on a 120k-iteration schedule, for training across sessions "
          "(the shipped h36m-web stopped at 23k with its learning curve still falling)."))


def _register_continued(name: str, parent: str, restart: int, iterations: int, lr: float,
                        milestones: tuple[int, ...], default_steps: int, notes: str,
                        snr_gamma: float = 0.0, eval_every: int = 5000) -> None:
    """An H36M web run continued from `parent`'s checkpoint at `restart` (train.init_from): the same
    net and recipe (min-SNR loss weights where `snr_gamma` > 0), a new schedule (lr after a
    300-iteration warm-up, halved at restart + milestones k)."""
    _register(Preset(
        name=name, dataset=H36M, model=ModelConfig(256, 512, 4, 8, 0.1),
        train=TrainConfig(iterations=iterations, batch=64, lr=lr, warmup=300, iters_per_epoch=1000,
                          milestones=milestones, gamma=0.5, mod_train=0.8, bf16=True,
                          restart=restart, init_from=parent, eval_every=eval_every, snr_gamma=snr_gamma),
        mod_test=1.0, default_steps=default_steps, default_grid="signal", late_t=0, x0_clip=1.15, rigid="end", notes=notes))


_register_continued(
    "h36m-web-2", "h36m-web", 23_000, 52_000, 4e-4, (14, 20, 24, 27), 5,
    "h36m-web continued: its 23k-iteration checkpoint (weights, EMA and Adam state), trained on "
    "for 29k more iterations with a second schedule (lr 4e-4 after a 300-iteration warm-up, "
    "halved at +14k, +20k, +24k and +27k), because its learning curve was still falling.")
_register_continued(
    "h36m-web-3", "h36m-web-2", 52_000, 90_000, 2e-4, (18, 26, 32, 36), 8,
    "h36m-web-2 continued: its 52k-iteration checkpoint, trained on to 90k with a third schedule "
    "(lr 2e-4 after a 300-iteration warm-up, halved at +18k, +26k, +32k and +36k), because the "
    "learning curve was still falling at 52k. Its default is 8 signal steps, not 5: on every 10th "
    "test window 5 / 6 / 8 steps give ADE 0.4246 / 0.4212 / 0.4179 (K=50, x0 clip).")
_register_continued(
    "h36m-web-4", "h36m-web-3", 90_000, 130_000, 1e-4, (20, 28, 34, 38), 8,
    "h36m-web-3 continued: its 90k-iteration checkpoint, trained on to 130k with a fourth schedule "
    "(lr 1e-4 after a 300-iteration warm-up, halved at +20k, +28k, +34k and +38k). The third "
    "schedule's restart at 2e-4 cost about 8k iterations before the curve passed its start, so "
    "this one restarts lower.")
_register_continued(
    "h36m-web-5", "h36m-web-3", 90_000, 110_000, 1e-4, (10, 14, 17, 19), 8,
    "h36m-web-3 continued from the shipped model alone (train --init-from public/models/h36m-web.json): "
    "the ONNX file's EMA weights as weights and EMA, a fresh Adam state, lr 1e-4 after the warm-up, "
    "halved at +10k, +14k, +17k and +19k. Needs no folder outside the repository.")
_register_continued(
    "h36m-web-6", "h36m-web-3", 90_000, 95_000, 1e-4, (3, 4), 8,
    "h36m-web-5's restart from the shipped model alone with the one lever the efficiency table found: "
    "min-SNR-5 loss weights. lr 1e-4 after the warm-up, halved at +3k and +4k, a curve point "
    "every 1k iterations.", snr_gamma=5.0, eval_every=1000)
def _register_student(name: str, distill: DistillConfig, notes: str, steps: int = 2) -> None:
    """A student of the H36M default (h36m-web-3's net, 8 DDIM steps on the signal grid) that samples with
    `steps` steps (network calls) on the same grid, x0 clip and rigid end (export/distill.py)."""
    _register(Preset(
        name=name, dataset=H36M, model=ModelConfig(256, 512, 4, 8, 0.1),
        train=TrainConfig(iterations=0, batch=64, lr=5e-5, mod_train=1.0, bf16=False, restart=90_000,
                          init_from="h36m-web-3"),
        mod_test=1.0, default_steps=steps, default_grid="signal", late_t=0, x0_clip=1.15, rigid="end",
        distill=distill, notes=notes))


_register_student(
    "h36m-web-2step", DistillConfig(halvings=2, iterations=3000),
    "h36m-web-3 (8 DDIM steps on the signal grid) distilled progressively into 2 steps "
    "(8 -> 4 -> 2, export/distill.py): the same net, two network calls per prediction.")
_register_student(
    "h36m-web-2step-x0", DistillConfig(halvings=2, iterations=3000, x0_from=900),
    "h36m-web-2step with an x0 head at the top step (t >= 900, model.TopX0TransLinear): from pure noise "
    "the student predicts x0 itself instead of through eps, whose x0 is 70x as sensitive there.")
_register_student(
    "h36m-web-2step-top", DistillConfig(halvings=2, iterations=3000, x0_from=900, p_top=0.5),
    "h36m-web-2step-x0 with half of each batch's rows at the top step (p_top 0.5; 62.5 % there in all): "
    "the top step is where the student misses, the lower steps are nearly exact.")
_register_student(
    "h36m-web-2step-direct", DistillConfig(halvings=1, span=4, iterations=3000, x0_from=900),
    "h36m-web-2step-x0 in one stage: each of the 2 student steps lands where 4 teacher steps land "
    "(8 -> 2 directly), so the student learns the teacher's own samples, not a 4-step student's.")
_register_student(
    "h36m-web-2step-energy", DistillConfig(halvings=1, span=4, iterations=1200, x0_from=900, energy=0.5, warmup=50),
    "h36m-web-2step-direct's targets, started from h36m-web-2step-x0's student (distill --init), with an energy "
    "distance at the top step: 4 windows x 8 noises of each batch also match the spread of the teacher's "
    "samples for the same problem, not only each sample (a regression alone shrinks the spread).")
_ENERGY_END = DistillConfig(halvings=1, span=4, iterations=1200, x0_from=900, energy=0.5, energy_end=0.5, warmup=50,
                            dropout=False, energy_cross="distinct")
_register_student(
    "h36m-web-2step-energy-end", _ENERGY_END,
    "h36m-web-2step-energy with the energy groups also scored on their final samples: the student's two steps "
    "end to end (differentiated through both) against the teacher's 8 steps from the same noise and problem; "
    "the student trains without dropout, which would add its own spread to the samples the terms compare; the "
    "cross terms skip the pairs that share a noise.")
_register_student(
    "h36m-web-2step-energy-best", dataclasses.replace(_ENERGY_END, best=0.5),
    "h36m-web-2step-energy-end with a best-of-8 term on the final samples: per energy group, the distance from "
    "the window's real continuation to the nearest of the student's 8 samples (weight 0.5), the quantity ADE and "
    "FDE take the mean of, while the energy terms keep the spread of the teacher's samples.")
_register_student(
    "h36m-web-2step-energy-best2", dataclasses.replace(_ENERGY_END, best=0.25),
    "h36m-web-2step-energy-best with half the best-of weight (0.25), run from its student: the best-of term "
    "brought the errors under the teacher's but narrowed the samples' spread (APD 89 % of the default's).")
_register_student(
    "h36m-web-1step", DistillConfig(halvings=1, span=8, iterations=1500, x0_from=900, energy=0.5, warmup=50,
                                    dropout=False, energy_cross="distinct"),
    "One network call: the x0 head at t = 991 maps pure noise (and the completion) to the teacher's 8-step "
    "sample from the same noise, with the energy distance of h36m-web-2step-energy on its 4 x 8 groups. Started "
    "(distill --init) from a 2-step student's checkpoint, whose top-step x0 head is the nearest start.",
    steps=1)
_register(Preset(
    name="humaneva-web", dataset=HUMANEVA, model=ModelConfig(256, 512, 4, 8, 0.1),
    train=TrainConfig(iterations=20_000, batch=64, lr=1e-3, warmup=500, iters_per_epoch=1000,
                      milestones=(10, 14, 17, 19), gamma=0.5, mod_train=1.0, bf16=True,
                      eval_windows_every=5),
    # Deviation: the reference samples HumanEva-I with mod_test = 0.5, but with
    # mod_train = 1.0 the net never learns the unconditioned case, and those
    # samples are far off (measured: ADE 0.70 vs 0.23 conditioned, K=50, every
    # 5th window at 13.7k iterations). The web model always conditions.
    mod_test=1.0, default_steps=10, late_t=0, x0_clip=1.15, rigid="end",
    notes="Compact HumanEva-I net for the browser (d=256, ff=512, 4 layers)."))
_register(Preset(
    name="humaneva-web-2", dataset=HUMANEVA, model=ModelConfig(256, 512, 4, 8, 0.1),
    train=TrainConfig(iterations=14_000, batch=64, lr=1e-3, warmup=500, iters_per_epoch=1000,
                      milestones=(7, 10, 12, 13), gamma=0.5, mod_train=0.8, bf16=True,
                      eval_windows_every=5),
    mod_test=0.5, default_steps=10, late_t=0, x0_clip=1.15, rigid="end",
    notes="humaneva-web's net on a shorter schedule (14k iterations, lr halved at 7k, 10k, 12k, 13k), trained the way the reference's revised HumanEva-I "
          "configuration is: the conditioning dropped for a whole batch with probability 0.2 "
          "(mod_train 0.8), and sampled with it on for half the windows (mod_test 0.5)."))
_register(Preset(
    name="humaneva-web-3", dataset=HUMANEVA, model=ModelConfig(256, 512, 4, 8, 0.1),
    train=TrainConfig(iterations=30_000, batch=64, lr=3e-4, warmup=300, iters_per_epoch=1000,
                      milestones=(4, 6, 8, 9), gamma=0.5, mod_train=0.8, bf16=True,
                      restart=20_000, init_from="humaneva-web", eval_every=2000, eval_windows_every=5),
    mod_test=0.5, cond_per="sample", default_steps=10, late_t=0, x0_clip=1.15, rigid="end",
    notes="humaneva-web continued from the shipped model alone (train --init-from "
          "public/models/humaneva-web.json) for 10k iterations the way the reference's revised "
          "HumanEva-I configuration trains: the conditioning dropped for a whole batch with "
          "probability 0.2 (mod_train 0.8); lr 3e-4 after the warm-up, halved at +4k, +6k, +8k, +9k. "
          "It samples half of each window's samples with the conditioning and half without (cond_per sample, "
          "mod_test 0.5): on all 188 test windows that gives APD 5.77 at ADE 0.224, where the reference's "
          "per-window draw gives APD 4.71 at ADE 0.351 (docs/sampling.md)."))
# Efficiency at equal CPU time (docs/training.md): short runs of the H36M web net from scratch, the
# same seed, data stream and iterations, one lever changed each.
_EFF = dict(iterations=3000, batch=64, lr=1e-3, warmup=500, iters_per_epoch=1000, milestones=(), gamma=0.5,
            mod_train=0.8, bf16=True, eval_every=1000, ckpt_every=500)
for _name, _over, _what in (
        ("h36m-eff-base", {}, "the h36m-web recipe's first 3k iterations (lr 1e-3 after a 500-iteration warm-up)"),
        ("h36m-eff-minsnr", {"snr_gamma": 5.0}, "min-SNR-5 loss weights"),
        ("h36m-eff-cosine", {"lr_schedule": "cosine"}, "cosine lr decay to 0 at 3k"),
        ("h36m-eff-ema999", {"ema_beta": 0.999, "ema_start": 1000}, "EMA 0.999 from 1k (the base: 0.995 from 2k)")):
    _register(Preset(name=_name, dataset=H36M, model=ModelConfig(256, 512, 4, 8, 0.1),
                     train=TrainConfig(**{**_EFF, **_over}), mod_test=1.0, default_steps=8, default_grid="signal",
                     late_t=0, x0_clip=1.15, rigid="end",
                     notes=f"Efficiency comparison, 3k iterations from scratch: {_what}."))
# One GPU job (scripts/gpu-job.sh, docs/training.md): the paper's nets at the batch a GPU wants, a
# cosine lr over as many iterations as the job's time allows (the script measures the rate and sets
# --iterations), min-SNR-5 loss weights (the efficiency table's best lever), the web presets'
# sampling defaults.
_GPU = dict(batch=256, lr=5e-4, warmup=1000, iters_per_epoch=1000, milestones=(), lr_schedule="cosine",
            snr_gamma=5.0, mod_train=0.8, bf16=True, eval_every=5000, ckpt_every=1000)
_register(Preset(
    name="h36m-gpu", dataset=H36M, model=ModelConfig(512, 1024, 8, 8, 0.2),
    train=TrainConfig(iterations=40_000, **_GPU), mod_test=1.0, default_steps=8, default_grid="signal",
    late_t=0, x0_clip=1.15, rigid="end",
    notes="The paper's H36M net trained by the GPU job: batch 256, lr 5e-4 cosine to 0 over the job's iterations, "
          "min-SNR-5 loss weights."))
_register(Preset(
    name="humaneva-gpu", dataset=HUMANEVA, model=ModelConfig(512, 1024, 4, 8, 0.2),
    train=TrainConfig(iterations=40_000, **{**_GPU, "eval_windows_every": 5}), mod_test=0.5, cond_per="sample",
    default_steps=10, default_grid="uniform", late_t=0, x0_clip=1.15, rigid="end",
    notes="The paper's HumanEva-I net trained by the GPU job: batch 256, lr 5e-4 cosine to 0 over the job's "
          "iterations, min-SNR-5 loss weights, mod_train 0.8; samples as humaneva-web-3 (half of each window's "
          "samples conditioned)."))
_register(Preset(
    name="tiny-test", dataset=H36M, model=ModelConfig(32, 64, 2, 4, 0.0),
    train=TrainConfig(iterations=20, batch=8, eval_every=10, ckpt_every=10, eval_samples=2,
                      eval_steps=10, ema_start=5),
    notes="A tiny net for tests and fixtures."))


def preset_names() -> list[str]:
    return sorted(_PRESETS)


def get_preset(name: str, **train_overrides) -> Preset:
    if name not in _PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(preset_names())}")
    p = _PRESETS[name]
    if train_overrides:
        p = dataclasses.replace(p, train=dataclasses.replace(p.train, **train_overrides))
    return p


def to_dict(obj) -> dict:
    return dataclasses.asdict(obj)
