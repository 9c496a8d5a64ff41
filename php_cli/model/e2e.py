"""The end-to-end baseline: camera images, target point and speed to future waypoints.

The paper's Fig. 1(a), "traditional end-to-end framework", and its CILRS / LBC / AIM rows,
built as AIM (Prakash et al., CVPR 2021, the image-only TransFuser) and TransFuser (Chitta
et al., PAMI 2022) decode waypoints, on the PHP network's backbone, inputs and data:

- the backbone (``backbone.ResNet`` of the config's ``backbone`` and ``width``) runs on every
  camera; its stride-32 features are averaged over the image (as AIM's ResNet pooling) and the
  cameras' vectors concatenated, the ego's speed / ``speed_scale`` appended (CILRS's
  measurement input; ``e2e.speed_input``);
- an MLP (``join_dim``, ``join_dim / 2``, ``hidden``) gives the GRU's first hidden state;
- a GRU cell steps ``waypoints`` times: its input is the current waypoint and the target point
  (both / ``position_scale``), its output through a linear layer the offset to the next
  waypoint; the first waypoint is the offset from the ego (0, 0);
- with ``e2e.signal`` > 0, a linear traffic-light head on the pooled features (an auxiliary
  loss; AIM and TransFuser have none).

``E2ENet(cfg)(images, target_point, speed)`` maps B frames of uint8 images (B, n_cam, 3, H, W),
the target point (B, 2) [m, ego frame] and the speed (B,) [m/s] to ``waypoints`` (B, K, 2)
[m, ego frame: x forward, y left], the ego's centre ``waypoint_dt``, 2 ``waypoint_dt``, ...
ahead in time, and ``signal`` (B, 4) logits when it has the head.

``E2ELoss(cfg)(outputs, gt)`` returns ``wp`` (L1 on the waypoints [m], averaged over the
coordinates of the valid waypoints: those the episode's recording reaches), ``signal``
(cross-entropy, 0 without the head) and ``loss`` = ``e2e.wp`` wp + ``e2e.signal`` signal;
for logging ``ade_m`` and ``fde_m`` (:func:`waypoint_errors`).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from php_cli.model.backbone import ResNet, camera_features, load_weights
from php_cli.model.config import ModelConfig

E2E_TERMS = ("wp", "signal")


class E2ENet(nn.Module):
    def __init__(self, cfg: ModelConfig, rig: object = None) -> None:
        """``rig`` is not read (the network has no ray encoding); the argument keeps one signature with PHPNet."""
        super().__init__()
        assert cfg.kind == "e2e", f"E2ENet builds model.kind = e2e, not {cfg.kind!r}"
        self.cfg = cfg
        ec = cfg.e2e
        self.backbone = ResNet(cfg.backbone, cfg.width)
        if cfg.pretrained:
            load_weights(self.backbone, cfg.pretrained)
        pooled = len(cfg.cameras) * self.backbone.out_channels
        self.join = nn.Sequential(
            nn.Linear(pooled + (1 if ec.speed_input else 0), ec.join_dim),
            nn.ReLU(inplace=True),
            nn.Linear(ec.join_dim, ec.join_dim // 2),
            nn.ReLU(inplace=True),
            nn.Linear(ec.join_dim // 2, ec.hidden),
            nn.ReLU(inplace=True),
        )
        self.decoder = nn.GRUCell(4, ec.hidden)  # input: (current waypoint, target point) / position_scale
        self.output = nn.Linear(ec.hidden, 2)
        self.signal_head = nn.Linear(pooled, 4) if ec.signal > 0 else None

    def forward(self, images: torch.Tensor, target_point: torch.Tensor, speed: torch.Tensor) -> dict[str, torch.Tensor]:
        ec = self.cfg.e2e
        feats = camera_features(self.backbone, images)  # (B, n, C, h, w)
        pooled = feats.mean((3, 4)).flatten(1)  # (B, n*C)
        joined = torch.cat([pooled, speed.float()[:, None] / ec.speed_scale], 1) if ec.speed_input else pooled
        z = self.join(joined)  # (B, hidden)
        target = target_point.float() / ec.position_scale
        x = torch.zeros_like(target)  # the ego, where the first offset starts
        waypoints = []
        for _ in range(ec.waypoints):
            z = self.decoder(torch.cat([x, target], 1), z)
            x = x + self.output(z)
            waypoints.append(x)
        out = {"waypoints": torch.stack(waypoints, 1) * ec.position_scale}  # (B, K, 2) [m]
        if self.signal_head is not None:
            out["signal"] = self.signal_head(pooled)
        return out


def waypoint_errors(pred: torch.Tensor, true: torch.Tensor, valid: torch.Tensor) -> dict[str, torch.Tensor]:
    """Sums and counts of the waypoint errors, so that batches add up to a whole set's means.

    :param pred: (B, K, 2) predicted waypoints [m]
    :param true: (B, K, 2) the expert's [m]
    :param valid: (B, K) bool, the waypoints the recording reaches
    :return: ``abs`` (sum of |error| over the valid waypoints' coordinates [m]), ``dist`` (sum of the
        valid waypoints' distances [m]), ``n`` (valid waypoints), ``last`` (sum of the last waypoint's
        distance [m] over the frames where it is valid) and ``n_last`` (those frames)
    """
    v = valid.float()
    dist = (pred - true).norm(dim=-1)  # (B, K)
    return {
        "abs": ((pred - true).abs().sum(-1) * v).sum(),
        "dist": (dist * v).sum(),
        "n": v.sum(),
        "last": (dist[:, -1] * v[:, -1]).sum(),
        "n_last": v[:, -1].sum(),
    }


def waypoint_metrics(sums: dict[str, float]) -> dict[str, float | None]:
    """``l1_m`` (mean |error| per coordinate), ``ade_m``, ``fde_m`` [m] of :func:`waypoint_errors`' sums (None: no waypoint)."""
    n, n_last = float(sums["n"]), float(sums["n_last"])
    return {
        "l1_m": float(sums["abs"]) / (2 * n) if n else None,
        "ade_m": float(sums["dist"]) / n if n else None,
        "fde_m": float(sums["last"]) / n_last if n_last else None,
    }


class E2ELoss(nn.Module):
    LOGGED = ("loss", *E2E_TERMS, "ade_m", "fde_m")  # what the training loop logs and validates

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg

    def forward(self, outputs: dict[str, torch.Tensor], gt: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``gt``: ``waypoints`` (B, K, 2) [m], ``waypoint_valid`` (B, K) and ``signal`` (B,)."""
        ec = self.cfg.e2e
        pred, true, valid = outputs["waypoints"], gt["waypoints"].float(), gt["waypoint_valid"].bool()
        sums = waypoint_errors(pred, true, valid)
        zero = pred.sum() * 0.0  # keeps the graph when a batch has no valid waypoint
        out = {"wp": sums["abs"] / (2 * sums["n"]) if float(sums["n"]) else zero}
        out["signal"] = F.cross_entropy(outputs["signal"], gt["signal"].long()) if "signal" in outputs else zero
        out["loss"] = ec.wp * out["wp"] + ec.signal * out["signal"]
        with torch.no_grad():
            out["ade_m"] = sums["dist"] / sums["n"].clamp_min(1.0)
            out["fde_m"] = sums["last"] / sums["n_last"].clamp_min(1.0)
        return out
