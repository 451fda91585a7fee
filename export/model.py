"""TransLinear, the noise network of HumanMAC (Chen et al., ICCV 2023).

A transformer over the L DCT coefficients of a motion (tokens), conditioned on
the diffusion step and on the spectrum of the padded observation, with FiLM
("stylization") after attention and feed-forward and U-Net-like skips. The
layer structure follows the reference code (itself derived from MotionDiffuse,
Zhang et al. 2022).
"""
from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

from .config import ModelConfig


def zero_module(m: nn.Module) -> nn.Module:
    for p in m.parameters():
        nn.init.zeros_(p)
    return m


def timestep_embedding(t: torch.Tensor, dim: int, max_period: float = 10000.0) -> torch.Tensor:
    """Sinusoidal embedding of the raw integer step, cos half first then sin."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=t.device) / half)
    args = t.float()[:, None] * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


class Stylization(nn.Module):
    """FiLM: h = LN(y) * (1 + scale) + shift; out = Linear_zero(Dropout(SiLU(h)))."""

    def __init__(self, d: int, emb_dim: int, dropout: float):
        super().__init__()
        self.emb_layers = nn.Sequential(nn.SiLU(), nn.Linear(emb_dim, 2 * d))
        self.norm = nn.LayerNorm(d)
        self.out_layers = nn.Sequential(nn.SiLU(), nn.Dropout(dropout), zero_module(nn.Linear(d, d)))

    def forward(self, h: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        scale, shift = self.emb_layers(emb).unsqueeze(1).chunk(2, dim=2)
        return self.out_layers(self.norm(h) * (1 + scale) + shift)


class SelfAttention(nn.Module):
    def __init__(self, d: int, heads: int, dropout: float, emb_dim: int):
        super().__init__()
        self.heads = heads
        self.norm = nn.LayerNorm(d)
        self.query = nn.Linear(d, d, bias=False)
        self.key = nn.Linear(d, d, bias=False)
        self.value = nn.Linear(d, d, bias=False)
        self.dropout = nn.Dropout(dropout)
        self.proj_out = Stylization(d, emb_dim, dropout)

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        B, T, D = x.shape
        H = self.heads
        n = self.norm(x)
        q = self.query(n).view(B, T, H, D // H).transpose(1, 2)       # [B, H, T, d]
        k = self.key(n).view(B, T, H, D // H).transpose(1, 2)
        v = self.value(n).view(B, T, H, D // H).transpose(1, 2)
        w = self.dropout(torch.softmax(q @ k.transpose(-1, -2) / math.sqrt(D // H), dim=-1))
        y = (w @ v).transpose(1, 2).reshape(B, T, D)
        return x + self.proj_out(y, emb)


class FeedForward(nn.Module):
    def __init__(self, d: int, ff: int, dropout: float, emb_dim: int):
        super().__init__()
        self.linear1 = nn.Linear(d, ff)
        self.linear2 = zero_module(nn.Linear(ff, d))
        self.dropout = nn.Dropout(dropout)
        self.proj_out = Stylization(d, emb_dim, dropout)

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        y = self.linear2(self.dropout(F.gelu(self.linear1(x))))
        return x + self.proj_out(y, emb)


class DecoderLayer(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.sa = SelfAttention(d, cfg.heads, cfg.dropout, d)
        self.ffn = FeedForward(d, cfg.ff, cfg.dropout, d)

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        return self.ffn(self.sa(x, emb), emb)


class TransLinear(nn.Module):
    """eps = net(x_t [B, L, C], t [B], cond [B, L, C], cond_mask [B])."""

    def __init__(self, cfg: ModelConfig, n_pre: int, channels: int):
        super().__init__()
        if cfg.layers % 2:
            raise ValueError("layers must be even (the U-Net skips pair them)")
        d = cfg.d_model
        self.cfg, self.n_pre, self.channels = cfg, n_pre, channels
        self.sequence_embedding = nn.Parameter(torch.randn(n_pre, d))
        self.joint_embed = nn.Linear(channels, d)
        self.cond_embed = nn.Linear(channels * n_pre, d)
        self.time_embed = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.blocks = nn.ModuleList(DecoderLayer(cfg) for _ in range(cfg.layers))
        self.out = zero_module(nn.Linear(d, channels))

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, cond: torch.Tensor,
                cond_mask: torch.Tensor) -> torch.Tensor:
        return self.out(self.features(x_t, t, cond, cond_mask))

    def features(self, x_t: torch.Tensor, t: torch.Tensor, cond: torch.Tensor,
                 cond_mask: torch.Tensor) -> torch.Tensor:
        """The last layer's tokens [B, L, d], before the output head."""
        B = x_t.shape[0]
        emb = self.time_embed(timestep_embedding(t, self.cfg.d_model))
        emb = emb + cond_mask.to(emb.dtype)[:, None] * self.cond_embed(cond.reshape(B, -1))
        h = self.joint_embed(x_t) + self.sequence_embedding[None]
        skips = []
        half = len(self.blocks) // 2
        for i, block in enumerate(self.blocks):
            if i < half:
                skips.append(h)
                h = block(h, emb)
            else:
                h = block(h, emb) + skips.pop()
        return h


class TopX0TransLinear(TransLinear):
    """A distilled student's net: TransLinear with a second output head that predicts x0 directly,
    used at the steps t >= x0_from; there it returns the eps of that x0,
    eps = (x_t - sqrt(ab_t) x0) / sqrt(1 - ab_t), so the ONNX contract (eps out) stays.

    Why: at the top step (t = 991, sqrt(ab) = 0.014) an eps net's x0 = (x_t - sqrt(1 - ab) eps) / sqrt(ab)
    turns an eps error into a 70x larger x0 error. A student must map pure noise to the teacher's
    sample in one step, and through eps it cannot do so precisely (Salimans & Ho, ICLR 2022, sec. 4:
    predict x, v or both instead). Below x0_from the eps head is the teacher's, unchanged. The
    coefficients are buffers [T] gathered by t (eps = eps_x[t] x_t + eps_x0[t] x0 + eps_eps[t] eps_head),
    so the file alone holds them (`export.onnx_export.torch_from_onnx`)."""

    def __init__(self, cfg: ModelConfig, n_pre: int, channels: int, alpha_bar, x0_from: int):
        super().__init__(cfg, n_pre, channels)
        self.x0_out = nn.Linear(cfg.d_model, channels)
        ab = torch.as_tensor(alpha_bar, dtype=torch.float64)
        top = torch.arange(len(ab)) >= x0_from
        s = (1 - ab).sqrt()
        self.register_buffer("eps_x", torch.where(top, 1 / s, torch.zeros_like(s)).float())
        self.register_buffer("eps_x0", torch.where(top, -ab.sqrt() / s, torch.zeros_like(s)).float())
        self.register_buffer("eps_eps", (~top).float())

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, cond: torch.Tensor,
                cond_mask: torch.Tensor) -> torch.Tensor:
        h = self.features(x_t, t, cond, cond_mask)
        c = lambda b: b[t][:, None, None]                     # noqa: E731
        return c(self.eps_x) * x_t + c(self.eps_x0) * self.x0_out(h) + c(self.eps_eps) * self.out(h)


def count_parameters(m: nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def randomize_(m: nn.Module, seed: int = 0, std: float = 0.05) -> nn.Module:
    """Overwrite every parameter with small random values (zero-init layers would
    make parity tests pass for a broken net)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in m.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * std)
    return m
