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
        return self.out(h)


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
