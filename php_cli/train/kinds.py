"""What the training loop does differently for each network kind (``model.kind``).

``php`` is the PHP network (``PHPNet``, ``PHPLoss``; validated by the open-loop metrics, best
by the mean Chamfer AP); ``e2e`` the end-to-end baseline (``E2ENet``, ``E2ELoss``; validated
by waypoint L1 / ADE / FDE [m], best by the lowest ADE). The loop itself (sampling, schedule,
checkpoints, resume, ``metrics.jsonl``, curves) is the same for both.
"""

from __future__ import annotations

import torch
from torch import nn

from php_cli.model.config import ModelConfig
from php_cli.model.e2e import E2ELoss, E2ENet, waypoint_errors, waypoint_metrics
from php_cli.model.inference import outputs_to_numpy
from php_cli.model.loss import PHPLoss
from php_cli.model.network import PHPNet
from php_cli.sensors.camera import CameraRig
from php_cli.train.data import FrameCache


def build_network(cfg: ModelConfig, rig: CameraRig | None) -> nn.Module:
    return E2ENet(cfg, rig) if cfg.kind == "e2e" else PHPNet(cfg, rig)


def build_loss(cfg: ModelConfig) -> nn.Module:
    return E2ELoss(cfg) if cfg.kind == "e2e" else PHPLoss(cfg)


def frame_waypoints(cfg: ModelConfig) -> tuple[int, float] | None:
    """What ``load_frames(waypoints=)`` needs for this network: (count, dt [s]), or None."""
    return (cfg.e2e.waypoints, cfg.e2e.waypoint_dt) if cfg.kind == "e2e" else None


def forward(net: nn.Module, cfg: ModelConfig, images: torch.Tensor, target: torch.Tensor,
            labels: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:  # fmt: skip
    """The network's outputs for a batch (on its device): the e2e network reads the ego's speed too."""
    if cfg.kind == "e2e":
        return net(images, target, labels["ego_speed"])
    return net(images, target)


def to_device(labels: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) for k, v in labels.items()}


@torch.no_grad()
def validate(model: nn.Module, loss_fn: nn.Module, cache: FrameCache, batch_size: int, device: torch.device) -> dict:
    """Mean loss terms (``loss_fn.LOGGED``) and the kind's metrics on ``cache``: the open-loop metrics
    (php), or ``l1_m`` / ``ade_m`` / ``fde_m`` over every valid waypoint (e2e)."""
    from php_cli.evaluate.open_loop import OpenLoopConfig, OpenLoopMetrics

    cfg: ModelConfig = model.cfg
    model.eval()
    metrics = OpenLoopMetrics(OpenLoopConfig(min_score=float(cfg.min_score))) if cfg.kind == "php" else None
    sums: dict[str, float] = {}
    errors = dict.fromkeys(("abs", "dist", "n", "last", "n_last"), 0.0)
    n = 0
    for start in range(0, len(cache), batch_size):
        idx = torch.arange(start, min(start + batch_size, len(cache)))
        images, target, labels = cache.batch(idx)
        labels = to_device(labels, device)
        out = forward(model, cfg, images.to(device), target.to(device), labels)
        terms = loss_fn(out, labels)
        for k in loss_fn.LOGGED:
            sums[k] = sums.get(k, 0.0) + float(terms[k]) * len(idx)
        n += len(idx)
        if metrics is not None:
            metrics.update(outputs_to_numpy(out), {k: v.cpu().numpy() for k, v in labels.items()})
        else:
            batch = waypoint_errors(out["waypoints"], labels["waypoints"].float(), labels["waypoint_valid"])
            for k, v in batch.items():
                errors[k] += float(v)
    model.train()
    result = {"loss": {k: v / max(n, 1) for k, v in sums.items()}, "frames": n}
    result.update(metrics.compute() if metrics is not None else waypoint_metrics(errors))
    return result


def score(val: dict) -> float:
    """Higher is better: the mean Chamfer AP (``map``; None without ground truth), else minus the
    waypoints' ADE [m] (e2e), else minus the loss."""
    if val.get("map") is not None:
        return float(val["map"])
    if val.get("ade_m") is not None:
        return -float(val["ade_m"])
    return -float(val["loss"]["loss"])
