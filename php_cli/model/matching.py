"""Hungarian matching of predicted to ground-truth double-edges (paper Eq. 11-13).

The cost of assigning prediction q to ground truth g is
``alpha * L_lane + beta * L_point`` (alpha:beta = 5:2), with

- ``L_lane = -log p(exist)_q - log p(int)_q[int_g]`` (Eq. 12: the negative log-probability
  of the lane being there with the ground truth's intersection attribute), and
- ``L_point = sum_j |p_qj - p_gj|_1`` over the N_p points (Eq. 13), in BEV-normalised units
  (x and y divided by the BEV extent) so that both terms are of order one.

Each frame is solved with ``scipy.optimize.linear_sum_assignment``; only the valid
ground-truth lanes take part.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment


def normalise_points(points: torch.Tensor, bev_range: tuple[float, float, float, float]) -> torch.Tensor:
    """[m] -> [0, 1] per axis over the BEV range."""
    x0, y0, x1, y1 = bev_range
    low = points.new_tensor([x0, y0])
    size = points.new_tensor([x1 - x0, y1 - y0])
    return (points - low) / size


@torch.no_grad()
def match_cost(
    exist_logit: torch.Tensor,
    int_logit: torch.Tensor,
    points: torch.Tensor,
    gt_int: torch.Tensor,
    gt_points: torch.Tensor,
    alpha: float,
    beta: float,
) -> torch.Tensor:
    """One frame's (q, g) cost matrix.

    :param exist_logit: (q,) prediction existence logits
    :param int_logit: (q,) prediction int logits
    :param points: (q, np, 2) predicted points, BEV-normalised
    :param gt_int: (g,) ground-truth int (0/1)
    :param gt_points: (g, np, 2) ground-truth points, BEV-normalised
    """
    log_exist = F.logsigmoid(exist_logit)  # (q,)
    log_int = torch.stack([F.logsigmoid(-int_logit), F.logsigmoid(int_logit)], 1)  # (q, 2): log p(int = 0), p(int = 1)
    lane = -log_exist[:, None] - log_int[:, gt_int.long()]  # (q, g)
    point = (points[:, None] - gt_points[None]).abs().sum((-1, -2))  # (q, g)
    return alpha * lane + beta * point


@torch.no_grad()
def hungarian_match(
    outputs: dict[str, torch.Tensor],
    gt: dict[str, torch.Tensor],
    bev_range: tuple[float, float, float, float],
    alpha: float = 5.0,
    beta: float = 2.0,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per frame, ``(pred_indices, gt_indices)`` of the optimal assignment of valid ground truth.

    :param outputs: ``exist``, ``int`` (B, q) logits, ``points`` (B, q, np, 2) [m]
    :param gt: ``valid`` (B, nd) bool, ``int`` (B, nd), ``points`` (B, nd, np, 2) [m]
    """
    pred_pts = normalise_points(outputs["points"].float(), bev_range)
    gt_pts = normalise_points(gt["points"].float(), bev_range)
    result = []
    for b in range(pred_pts.shape[0]):
        g = torch.nonzero(gt["valid"][b]).flatten()
        if len(g) == 0:
            result.append((np.zeros(0, np.int64), np.zeros(0, np.int64)))
            continue
        cost = match_cost(
            outputs["exist"][b].float(),
            outputs["int"][b].float(),
            pred_pts[b],
            gt["int"][b][g],
            gt_pts[b][g],
            alpha,
            beta,
        )
        q_idx, g_idx = linear_sum_assignment(cost.cpu().numpy())
        result.append((q_idx.astype(np.int64), g[g_idx].cpu().numpy().astype(np.int64)))
    return result
