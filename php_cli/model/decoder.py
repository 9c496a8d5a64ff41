"""The double-edge transformer decoder (paper Section III-C) with hierarchical queries.

Queries: ``q_double-edge`` = instance embedding (N_d, E) + point embedding (N_p, E),
broadcast to N_d x N_p point queries (paper Fig. 4: a pair of edge queries of N_p/2
points each per double-edge), plus the speed query ``q_s`` and the traffic query ``q_t``.

Each of the K layers: self-attention within each double-edge (over its N_p points),
self-attention across double-edges (over the N_d lanes, per point index), the two extra
queries' self-attention over themselves and the lane summaries, cross-attention of all
queries to the encoder memory, and an MLP; pre-norm residual blocks. Splitting the
self-attention into lane and point parts (MapTR's decoupled self-attention) keeps the
cost linear in N_d + N_p instead of quadratic in N_d * N_p; the outputs are the paper's.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class _Attention(nn.Module):
    """Pre-norm residual multi-head attention: x + MHA(LN(x), kv, kv).

    Written out rather than ``nn.MultiheadAttention``: that module's training path works
    sequence-first and copies every input and output between layouts, which here cost a
    fifth of a training step. One fused projection for q, k and v (q only when ``kv`` is
    given), then ``scaled_dot_product_attention`` on (B, heads, L, E/heads).
    """

    def __init__(self, dim: int, heads: int, dropout: float) -> None:
        super().__init__()
        assert dim % heads == 0, (dim, heads)
        self.norm = nn.LayerNorm(dim)
        self.heads = heads
        self.dropout = dropout
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor, kv: torch.Tensor | None = None) -> torch.Tensor:
        b, n, e = x.shape
        h = self.heads
        if kv is None:
            q, k, v = self.qkv(self.norm(x)).view(b, n, 3, h, e // h).permute(2, 0, 3, 1, 4)
        else:
            w, bias = self.qkv.weight, self.qkv.bias
            q = F.linear(self.norm(x), w[:e], bias[:e]).view(b, n, h, e // h).transpose(1, 2)
            k, v = F.linear(kv, w[e:], bias[e:]).view(b, kv.shape[1], 2, h, e // h).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(q, k, v, dropout_p=self.dropout if self.training else 0.0)
        return x + self.out(y.transpose(1, 2).reshape(b, n, e))


class _MLP(nn.Module):
    def __init__(self, dim: int, hidden: int, dropout: float) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.LayerNorm(dim), nn.Linear(dim, hidden), nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, dim)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.net(x)


class DecoderLayer(nn.Module):
    def __init__(self, dim: int, heads: int, ffn: int, dropout: float) -> None:
        super().__init__()
        self.intra = _Attention(dim, heads, dropout)  # over the N_p points of one double-edge
        self.inter = _Attention(dim, heads, dropout)  # over the N_d double-edges at one point index
        self.extra = _Attention(dim, heads, dropout)  # speed + traffic queries over themselves and the lanes
        self.cross = _Attention(dim, heads, dropout)
        self.mlp = _MLP(dim, ffn, dropout)
        self.memory_norm = nn.LayerNorm(dim)

    def forward(self, lanes: torch.Tensor, extra: torch.Tensor, memory: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """lanes (B, nd, np, E), extra (B, 2, E), memory (B, T, E)."""
        b, nd, n, e = lanes.shape
        lanes = self.intra(lanes.reshape(b * nd, n, e)).reshape(b, nd, n, e)
        lanes = self.inter(lanes.transpose(1, 2).reshape(b * n, nd, e)).reshape(b, n, nd, e).transpose(1, 2)
        summary = torch.cat([extra, lanes.mean(2)], 1)  # (B, 2 + nd, E)
        extra = self.extra(extra, self.extra.norm(summary))
        queries = torch.cat([lanes.reshape(b, nd * n, e), extra], 1)
        queries = self.mlp(self.cross(queries, self.memory_norm(memory)))
        return queries[:, : nd * n].reshape(b, nd, n, e), queries[:, nd * n :]


class DoubleEdgeDecoder(nn.Module):
    """Memory (B, T, E) -> f_double-edge (B, nd, np, E), speed feature (B, E), traffic feature (B, E)."""

    def __init__(self, nd: int, n_points: int, dim: int, layers: int, heads: int, ffn: int, dropout: float) -> None:
        super().__init__()
        self.instance = nn.Parameter(torch.randn(nd, dim) * 0.02)  # one per double-edge
        self.point = nn.Parameter(torch.randn(n_points, dim) * 0.02)  # one per point index (left then right)
        self.speed_query = nn.Parameter(torch.randn(1, dim) * 0.02)  # q_s
        self.traffic_query = nn.Parameter(torch.randn(1, dim) * 0.02)  # q_t
        self.layers = nn.ModuleList(DecoderLayer(dim, heads, ffn, dropout) for _ in range(layers))
        self.norm = nn.LayerNorm(dim)

    def forward(self, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        b = memory.shape[0]
        lanes = (self.instance[:, None, :] + self.point[None, :, :]).expand(b, -1, -1, -1)
        extra = torch.cat([self.speed_query, self.traffic_query], 0).expand(b, -1, -1)
        for layer in self.layers:
            lanes, extra = layer(lanes, extra, memory)
        lanes, extra = self.norm(lanes), self.norm(extra)
        return lanes, extra[:, 0], extra[:, 1]
