"""Hierarchical feature early fusion, HEF (paper Section III-D, Eq. 4-6).

Eq. 4: the lane-level int and dir features are broadcast over the N_p points of their
double-edge, reshaped to (E, N_d N_p), and multiplied into
``f_int2dir = R(f_int)^T R(f_dir)``, an (N_d N_p) x (N_d N_p) matrix.
Eq. 5: ``f_fusion = R(f_occ) Softmax(f_int2dir)``, the occupancy features weighted by
that probability matrix (the figure's matrix product: attention with queries from int,
keys from dir and values from occ).
Eq. 6: ``f_plan = gamma * f_fusion + f_double-edge`` with ``gamma`` learnable, starting at 0.

Because int and dir are lane-level, every row of ``f_int2dir`` for one lane is the same,
and each key lane's logit appears N_p times in a row. The softmax over the N_d N_p
columns therefore equals the softmax over the N_d lanes divided by N_p, and Eq. 5 equals
lane attention over the occupancy features averaged over each lane's points. That is
what :class:`HEF` computes (N_d x N_d instead of 600 x 600 per frame); :func:`hef_literal`
computes the equations as written, and a test checks that the two agree. The logits are
scaled by 1/sqrt(E), as in every dot-product attention (the paper is silent on it).
"""

from __future__ import annotations

import math

import torch
from torch import nn


def hef_literal(
    f_int: torch.Tensor, f_dir: torch.Tensor, f_occ: torch.Tensor, f_de: torch.Tensor, gamma: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 4-6 as written. f_int, f_dir (B, nd, E); f_occ, f_de (B, nd, np, E).

    :return: f_plan (B, nd, np, E) and Softmax(f_int2dir) (B, nd*np, nd*np)
    """
    b, nd, n, e = f_occ.shape
    r_int = f_int[:, :, None, :].expand(b, nd, n, e).reshape(b, nd * n, e)
    r_dir = f_dir[:, :, None, :].expand(b, nd, n, e).reshape(b, nd * n, e)
    int2dir = r_int @ r_dir.transpose(1, 2) / math.sqrt(e)  # Eq. 4
    prob = int2dir.softmax(-1)
    fusion = prob @ f_occ.reshape(b, nd * n, e)  # Eq. 5
    return gamma * fusion.reshape(b, nd, n, e) + f_de, prob  # Eq. 6


class HEF(nn.Module):
    """f_int, f_dir (B, nd, E), f_occ, f_double-edge (B, nd, np, E) -> f_plan (B, nd, np, E)."""

    def __init__(self) -> None:
        super().__init__()
        self.gamma = nn.Parameter(torch.zeros(()))

    @staticmethod
    def lane_attention(f_int: torch.Tensor, f_dir: torch.Tensor) -> torch.Tensor:
        """(B, nd, nd): row i is lane i's weights over the lanes; N_p times a block of Softmax(f_int2dir)."""
        return (f_int @ f_dir.transpose(1, 2) / math.sqrt(f_int.shape[-1])).softmax(-1)

    def forward(
        self, f_int: torch.Tensor, f_dir: torch.Tensor, f_occ: torch.Tensor, f_de: torch.Tensor
    ) -> torch.Tensor:
        fusion = self.lane_attention(f_int, f_dir) @ f_occ.mean(2)  # (B, nd, E), the same for a lane's points
        return self.gamma * fusion[:, :, None, :] + f_de
