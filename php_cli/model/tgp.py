"""Target-guided planning, TGP (paper Section III-E, Eq. 7-8).

Eq. 7: ``f_vec = Encoder_vec(T_p)``. The target vector runs from the ego to the target
point; ``target_tokens`` points are taken evenly along it (the last is T_p itself),
normalised by the BEV extent, and mapped through random Fourier features (fixed
Gaussian frequencies: "position embeddings from random spatial distributions") and a
linear layer, plus a learned index embedding: f_vec (B, M, E).
Eq. 8: ``F_plan = PTA(MLP(TPA(TSA(f_vec), f_plan)), f_plan)``: target self-attention,
target-to-planning cross-attention, an MLP, then planning-to-target cross-attention in
which every point of f_plan queries the target tokens; the plan head reads F_plan.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from php_cli.model.decoder import _MLP, _Attention


class TargetEncoder(nn.Module):
    """Encoder_vec: target point (B, 2) [m] -> f_vec (B, M, E)."""

    def __init__(self, dim: int, tokens: int, features: int, scale: float, extent: tuple[float, float]) -> None:
        super().__init__()
        self.register_buffer("freq", torch.randn(2, features // 2, generator=torch.Generator().manual_seed(0)) * scale)
        self.register_buffer("extent", torch.tensor(extent, dtype=torch.float32))
        self.register_buffer("steps", torch.arange(1, tokens + 1, dtype=torch.float32) / tokens)
        self.proj = nn.Linear(features, dim)
        self.index = nn.Parameter(torch.randn(tokens, dim) * 0.02)

    def forward(self, target: torch.Tensor) -> torch.Tensor:
        pts = self.steps[None, :, None] * (target / self.extent)[:, None, :]  # (B, M, 2), normalised
        phase = 2 * math.pi * pts @ self.freq  # (B, M, F/2)
        return self.proj(torch.cat([phase.sin(), phase.cos()], -1)) + self.index


class TGP(nn.Module):
    """(f_plan (B, nd, np, E), target (B, 2) [m]) -> F_plan (B, nd, np, E)."""

    def __init__(
        self,
        dim: int,
        heads: int,
        ffn: int,
        dropout: float,
        tokens: int,
        features: int,
        scale: float,
        extent: tuple[float, float],
    ) -> None:
        super().__init__()
        self.encoder = TargetEncoder(dim, tokens, features, scale, extent)
        self.tsa = _Attention(dim, heads, dropout)
        self.tpa = _Attention(dim, heads, dropout)
        self.mlp = _MLP(dim, ffn, dropout)
        self.pta = _Attention(dim, heads, dropout)
        self.plan_norm = nn.LayerNorm(dim)

    def forward(self, f_plan: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        b, nd, n, e = f_plan.shape
        flat = f_plan.reshape(b, nd * n, e)
        memory = self.plan_norm(flat)
        vec = self.tsa(self.encoder(target))  # TSA(f_vec)
        vec = self.mlp(self.tpa(vec, memory))  # MLP(TPA(., f_plan))
        out = self.pta(flat, self.pta.norm(vec))  # PTA(., f_plan): the plan points query the target tokens
        return out.reshape(b, nd, n, e)
