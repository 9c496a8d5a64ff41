"""The training loss of Section III-F: matching, then one term per paper name.

``PHPLoss(cfg)(outputs, gt)`` returns a dict with the paper's terms ``edge``, ``int``,
``dir``, ``occ``, ``plan``, ``speed``, ``signal``, plus ``exist`` (lane existence, which
the paper leaves implicit) and ``loss``, their weighted sum (weights 5:2:1:3:4:1:0.1 and
``exist`` 2 by default, every one a ``LossConfig`` field). ``edge_error_m`` (the mean
distance [m] between matched predicted and ground-truth points) is returned for logging.

- ``edge`` (Eq. 14): (1 / N_gt) sum over matched lanes and their N_p points of the L1
  distance, in BEV-normalised units (as the matching cost);
- ``int``, ``dir`` (per matched lane) and ``occ`` (per matched point): sigmoid focal loss,
  averaged; ``exist``: sigmoid focal loss over all N_d queries (matched = 1), / N_gt;
- ``plan`` (Eq. 15): sum over matched points of (rho (1 - e^-CE))^2 CE / D_p2t, with CE the
  binary cross-entropy of the point's plan and D_p2t the distance [m] from the ground-truth
  point to the target vector (the segment from the ego to T_p), clamped to at least
  ``plan_min_distance``; summed per frame as written, averaged over the frames;
- ``speed``: SmoothL1 [m/s]; ``signal``: cross-entropy (optionally class-weighted).

``gt`` holds tensors in the label batch form: ``points`` (B, nd, np, 2), ``valid``
(B, nd), ``int``, ``dir`` (B, nd), ``occ``, ``plan`` (B, nd, np), ``speed`` (B,),
``signal`` (B,), ``target_point`` (B, 2).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from php_cli.model.config import ModelConfig
from php_cli.model.matching import hungarian_match, normalise_points

TERMS = ("edge", "int", "dir", "occ", "plan", "speed", "signal", "exist")


def sigmoid_focal(logits: torch.Tensor, targets: torch.Tensor, alpha: float, gamma: float) -> torch.Tensor:
    """Element-wise focal loss (Lin et al. 2017) of binary ``targets`` given ``logits``."""
    targets = targets.float()
    ce = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
    p = torch.sigmoid(logits)
    p_t = p * targets + (1 - p) * (1 - targets)
    a_t = alpha * targets + (1 - alpha) * (1 - targets)
    return a_t * (1 - p_t) ** gamma * ce


def point_to_segment_distance(points: torch.Tensor, end: torch.Tensor) -> torch.Tensor:
    """Distance [m] from ``points`` (..., 2) to the segment from (0, 0) to ``end`` (2,)."""
    length2 = (end * end).sum()
    if float(length2) == 0.0:
        return points.norm(dim=-1)
    t = ((points * end).sum(-1) / length2).clamp(0.0, 1.0)
    return (points - t[..., None] * end).norm(dim=-1)


def plan_loss(logits: torch.Tensor, targets: torch.Tensor, distance: torch.Tensor, rho: float) -> torch.Tensor:
    """Eq. 15 summed over the given points: (rho (1 - e^-CE))^2 CE / D."""
    ce = F.binary_cross_entropy_with_logits(logits, targets.float(), reduction="none")
    return ((rho * (1 - torch.exp(-ce))) ** 2 * ce / distance).sum()


class PHPLoss(torch.nn.Module):
    LOGGED = ("loss", *TERMS, "edge_error_m")  # what the training loop logs and validates

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.lc = cfg.loss
        self.register_buffer("signal_weights", torch.tensor(cfg.loss.signal_class_weights, dtype=torch.float32))

    def forward(self, outputs: dict[str, torch.Tensor], gt: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        lc, cfg = self.lc, self.cfg
        matches = hungarian_match(outputs, gt, cfg.bev_range, lc.match_lane, lc.match_point)
        b = outputs["points"].shape[0]
        batch_idx = torch.cat([torch.full((len(q),), i, dtype=torch.long) for i, (q, _) in enumerate(matches)])
        pred_idx = torch.cat([torch.as_tensor(q) for q, _ in matches])
        gt_idx = torch.cat([torch.as_tensor(g) for _, g in matches])
        n_gt = max(len(pred_idx), 1)
        zero = outputs["points"].sum() * 0.0  # keeps the graph when a batch has no lane at all

        pts = normalise_points(outputs["points"][batch_idx, pred_idx], cfg.bev_range)
        gt_pts_m = gt["points"][batch_idx, gt_idx].float()
        gt_pts = normalise_points(gt_pts_m, cfg.bev_range)
        out: dict[str, torch.Tensor] = {}
        out["edge"] = (pts - gt_pts).abs().sum() / n_gt if len(pred_idx) else zero

        def focal(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
            if logits.numel() == 0:
                return zero
            return sigmoid_focal(logits, target, lc.focal_alpha, lc.focal_gamma).mean()

        out["int"] = focal(outputs["int"][batch_idx, pred_idx], gt["int"][batch_idx, gt_idx])
        out["dir"] = focal(outputs["dir"][batch_idx, pred_idx], gt["dir"][batch_idx, gt_idx])
        out["occ"] = focal(outputs["occ"][batch_idx, pred_idx], gt["occ"][batch_idx, gt_idx])

        exist_target = torch.zeros_like(outputs["exist"])
        exist_target[batch_idx, pred_idx] = 1.0
        out["exist"] = sigmoid_focal(outputs["exist"], exist_target, lc.focal_alpha, lc.focal_gamma).sum() / n_gt

        plan = zero
        for i in range(b):
            sel = batch_idx == i
            if not bool(sel.any()):
                continue
            d = point_to_segment_distance(gt_pts_m[sel], gt["target_point"][i].float()).clamp_min(lc.plan_min_distance)
            plan = plan + plan_loss(outputs["plan"][i, pred_idx[sel]], gt["plan"][i, gt_idx[sel]], d, lc.rho)
        out["plan"] = plan / b

        out["speed"] = F.smooth_l1_loss(outputs["speed"], gt["speed"].float())
        out["signal"] = F.cross_entropy(outputs["signal"], gt["signal"].long(), weight=self.signal_weights)
        out["loss"] = sum(getattr(lc, k) * out[k] for k in TERMS)
        with torch.no_grad():
            err = (outputs["points"][batch_idx, pred_idx].float() - gt_pts_m).norm(dim=-1)
            out["edge_error_m"] = err.mean() if err.numel() else zero.detach()
        return out
