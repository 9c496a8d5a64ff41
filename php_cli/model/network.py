"""The PHP network (paper Fig. 2): backbone, encoder, decoder, branches, HEF, TGP, heads.

``PHPNet(cfg)(images, target_point)`` maps B frames of ``len(cfg.cameras)`` uint8 images
(B, n_cam, 3, H, W) and the target point (B, 2) [m, ego frame] to a dict of raw outputs:

- ``points`` (B, nd, np, 2) [m], ego frame, bounded to the BEV range (BEV regression branch)
- ``exist`` (B, nd) logits: the double-edge is a real lane (not in the paper; see docs/model.md)
- ``int``, ``dir`` (B, nd) logits, from lane features pooled over points (int / dir branches)
- ``occ`` (B, nd, np) logits of occ = 1 (free), ``plan`` (B, nd, np) logits of plan = 1
- ``speed`` (B,) [m/s] from the speed query, ``signal`` (B, 4) logits from the traffic query

The four cameras share one backbone, run as one batched call over B x n_cam images.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from php_cli.model.backbone import ResNet, camera_features, load_weights
from php_cli.model.config import ModelConfig
from php_cli.model.decoder import DoubleEdgeDecoder
from php_cli.model.encoder import ImageEncoder, feature_grid, ray_features
from php_cli.model.hef import HEF
from php_cli.model.layout import rig_for
from php_cli.model.tgp import TGP
from php_cli.sensors.camera import CameraRig


def _head(dim: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, out))


def _branch(dim: int) -> nn.Sequential:
    """A feature extraction branch (f_int, f_dir, f_occ) of the double-edge features."""
    return nn.Sequential(nn.Linear(dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim), nn.LayerNorm(dim))


def network_rig(cameras: tuple[str, ...], rig: CameraRig | None) -> CameraRig:
    """The cameras ``cameras`` of ``rig`` (else of gen-data's default rig, focus camera included), in that order."""
    return rig_for("the network", cameras, rig or CameraRig.default(focus=True))


class PHPNet(nn.Module):
    def __init__(self, cfg: ModelConfig, rig: CameraRig | None = None) -> None:
        """``rig``: the cameras' geometry, read by the ray position encoding (``cfg.position``); a
        checkpoint keeps the rays it was trained with."""
        super().__init__()
        self.cfg = cfg
        e = cfg.embed_dim
        self.backbone = ResNet(cfg.backbone, cfg.width)
        if cfg.pretrained:
            load_weights(self.backbone, cfg.pretrained)
        x0, y0, x1, y1 = cfg.bev_range
        rays = None
        if "ray" in cfg.position:
            cams = tuple(network_rig(tuple(cfg.cameras), rig))
            rays = ray_features(cams, feature_grid(cfg.image_size), (max(abs(x0), x1), max(abs(y0), y1)))
        self.encoder = ImageEncoder(
            self.backbone.out_channels, e, cfg.enc_layers, cfg.heads, cfg.ffn_dim, cfg.dropout, len(cfg.cameras),
            cfg.position, rays,
        )  # fmt: skip
        self.decoder = DoubleEdgeDecoder(cfg.nd, cfg.np, e, cfg.dec_layers, cfg.heads, cfg.ffn_dim, cfg.dropout)
        self.points_head = _head(e, 2)
        self.exist_head = _head(e, 1)
        self.int_branch, self.dir_branch, self.occ_branch = _branch(e), _branch(e), _branch(e)
        self.int_head, self.dir_head, self.occ_head = nn.Linear(e, 1), nn.Linear(e, 1), nn.Linear(e, 1)
        self.hef = HEF() if cfg.hef else None
        self.tgp = (
            TGP(
                e,
                cfg.heads,
                cfg.ffn_dim,
                cfg.dropout,
                cfg.target_tokens,
                cfg.rff_features,
                cfg.rff_scale,
                (x1 - x0, y1 - y0),
            )
            if cfg.tgp
            else None
        )
        self.plan_head = _head(e, 1)
        self.speed_head = _head(e, 1)
        self.signal_head = nn.Linear(e, 4)
        nn.init.constant_(self.speed_head[-1].bias, 10.0)  # softplus(10) ~ 10 m/s, near typical limits
        self.register_buffer("bev_low", torch.tensor([x0, y0], dtype=torch.float32))
        self.register_buffer("bev_size", torch.tensor([x1 - x0, y1 - y0], dtype=torch.float32))

    def forward(self, images: torch.Tensor, target_point: torch.Tensor) -> dict[str, torch.Tensor]:
        memory = self.encoder(camera_features(self.backbone, images))  # (B, n*h*w, E)
        f_de, f_speed, f_traffic = self.decoder(memory)  # (B, nd, np, E), (B, E), (B, E)
        lane = f_de.mean(2)  # (B, nd, E): lane-level features pooled over points
        f_int, f_dir = self.int_branch(lane), self.dir_branch(lane)
        f_occ = self.occ_branch(f_de)
        f_plan = self.hef(f_int, f_dir, f_occ, f_de) if self.hef is not None else f_de
        if self.tgp is not None:
            f_plan = self.tgp(f_plan, target_point.float())
        return {
            "points": self.bev_low + torch.sigmoid(self.points_head(f_de)) * self.bev_size,
            "exist": self.exist_head(lane).squeeze(-1),
            "int": self.int_head(f_int).squeeze(-1),
            "dir": self.dir_head(f_dir).squeeze(-1),
            "occ": self.occ_head(f_occ).squeeze(-1),
            "plan": self.plan_head(f_plan).squeeze(-1),
            "speed": F.softplus(self.speed_head(f_speed).squeeze(-1)),
            "signal": self.signal_head(f_traffic),
        }
