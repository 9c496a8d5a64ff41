"""The double-edge transformer encoder (paper Section III-C, Eq. 1).

Each camera's feature map f (C x H x W) goes through a 1x1 convolution to z (E x H x W);
its H*W positions become tokens v = z + e with e a fixed 2D sinusoidal encoding, plus a
learned embedding of the camera (so tokens of different views at the same pixel differ);
the tokens of all cameras are concatenated and pass through K standard transformer
encoder layers (multi-head self-attention, MLP, layer norm).

``position`` chooses e: ``sine`` (the paper's), ``ray`` or ``sine+ray``. The 2D sinusoid
says where a token is in its image, not where it looks in the world. The ray encoding
(PETR's 3D position embedding, made exact for a flat world) describes each token by the
ray through its cell's centre in the ego frame and the ground point that ray meets [m],
through a small MLP; the rays come from the camera rig, fixed per network.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from php_cli.sensors.camera import CameraConfig

POSITIONS = ("sine", "ray", "sine+ray")
RAY_FREQUENCIES = 6  # Fourier frequencies of the ground point, per axis
RAY_RANGE = 100.0  # rays that meet the ground farther than this (or not at all) end here [m]
RAY_FEATURES = 3 + 2 + 4 * RAY_FREQUENCIES  # direction, ground flag and log-distance, Fourier of (x, y)


def feature_grid(image_size: tuple[int, int], halvings: int = 5) -> tuple[int, int]:
    """(h, w) of a stride-32 ResNet feature map for a (W, H) input: each stride-2 layer rounds up."""
    w, h = int(image_size[0]), int(image_size[1])
    for _ in range(halvings):
        w, h = (w + 1) // 2, (h + 1) // 2
    return h, w


def ray_features(cameras: Sequence[CameraConfig], grid: tuple[int, int], extent: tuple[float, float]) -> np.ndarray:
    """(n_cam, h*w, RAY_FEATURES) float32: what each token's ray sees, for the ray encoding.

    For the centre of every cell of an (h, w) grid laid over each camera's image: the unit ray
    in the ego frame (x forward, y left, z up), whether it meets the ground within
    ``RAY_RANGE`` (1 or 0), ``log1p`` of that distance over ``log1p(RAY_RANGE)``, and Fourier
    features of the ground point's x and y divided by the BEV ``extent`` (x, y) [m]: for x,
    then y, ``sin(pi 2^k v)`` for the ``RAY_FREQUENCIES`` octaves k, then the cosines.
    """
    h, w = grid
    out = np.zeros((len(cameras), h * w, RAY_FEATURES), np.float32)
    for k, cam in enumerate(cameras):
        u = (np.arange(w) + 0.5) * cam.width / w - 0.5
        v = (np.arange(h) + 0.5) * cam.height / h - 0.5
        uu, vv = np.meshgrid(u, v)  # (h, w), row-major like the tokens
        pix = np.stack([uu.ravel(), vv.ravel(), np.ones(h * w)], 1)
        rays = pix @ (np.linalg.inv(cam.intrinsics()).T @ cam.rotation())  # camera -> ego: R^T on row vectors
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        down = -rays[:, 2]
        with np.errstate(divide="ignore"):
            t = np.where(down > 1e-6, cam.z / np.maximum(down, 1e-6), np.inf)
        flat = np.linalg.norm(rays[:, :2], axis=1).clip(1e-6)
        ground = t * flat <= RAY_RANGE  # the ray meets the ground within range
        dist = np.where(ground, t * flat, RAY_RANGE)
        xy = np.array([cam.x, cam.y]) + rays[:, :2] / flat[:, None] * dist[:, None]
        scaled = xy / np.asarray(extent, float)  # about [-1, 1] over the BEV range
        octaves = np.pi * 2.0 ** np.arange(RAY_FREQUENCIES)
        ang = scaled[:, :, None] * octaves  # (hw, 2, F)
        fourier = np.concatenate([np.sin(ang), np.cos(ang)], 2).reshape(h * w, -1)
        out[k] = np.concatenate([rays, ground[:, None], np.log1p(dist)[:, None] / math.log1p(RAY_RANGE), fourier], 1)
    return out


def sine_encoding_2d(height: int, width: int, dim: int) -> torch.Tensor:
    """(H*W, dim) fixed encoding: dim/4 frequencies each of sin/cos over y and over x (DETR's)."""
    assert dim % 4 == 0, dim
    quarter = dim // 4
    freq = torch.exp(-math.log(10000.0) * torch.arange(quarter, dtype=torch.float32) / quarter)
    ys = (torch.arange(height, dtype=torch.float32) + 0.5) / height * 2 * math.pi
    xs = (torch.arange(width, dtype=torch.float32) + 0.5) / width * 2 * math.pi
    ey = ys[:, None] * freq[None]  # (H, dim/4)
    ex = xs[:, None] * freq[None]  # (W, dim/4)
    ey = torch.cat([ey.sin(), ey.cos()], 1)[:, None, :].expand(height, width, dim // 2)
    ex = torch.cat([ex.sin(), ex.cos()], 1)[None, :, :].expand(height, width, dim // 2)
    return torch.cat([ey, ex], 2).reshape(height * width, dim)


class ImageEncoder(nn.Module):
    """(B, n_cam, C, H, W) features -> (B, n_cam*H*W, E) memory tokens."""

    def __init__(
        self,
        channels: int,
        dim: int,
        layers: int,
        heads: int,
        ffn: int,
        dropout: float,
        cameras: int,
        position: str = "sine",
        rays: np.ndarray | None = None,
    ) -> None:
        """``rays``: ``ray_features`` of the cameras over the feature grid, needed unless ``position`` is sine."""
        super().__init__()
        if position not in POSITIONS:
            raise ValueError(f"position must be one of {', '.join(POSITIONS)}, got {position!r}")
        self.sine = "sine" in position
        self.ray_mlp: nn.Module | None = None
        if "ray" in position:
            assert rays is not None and rays.shape[0] == cameras, "the ray encoding needs each camera's rays"
            self.register_buffer("rays", torch.from_numpy(np.ascontiguousarray(rays, np.float32)))
            self.ray_mlp = nn.Sequential(nn.Linear(rays.shape[-1], dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))
        self.proj = nn.Conv2d(channels, dim, 1)
        self.camera = nn.Parameter(torch.zeros(cameras, dim))
        nn.init.normal_(self.camera, std=0.02)
        self.dim = dim
        layer = nn.TransformerEncoderLayer(dim, heads, ffn, dropout, batch_first=True, norm_first=True)
        self.layers = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False) if layers else None
        self._pe: dict[tuple[int, int], torch.Tensor] = {}

    def position(self, height: int, width: int, device: torch.device) -> torch.Tensor:
        key = (height, width)
        if key not in self._pe:
            self._pe[key] = sine_encoding_2d(height, width, self.dim)
        return self._pe[key].to(device)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        b, n, c, h, w = feats.shape
        z = self.proj(feats.flatten(0, 1))  # (B*n, E, H, W)
        z = z.flatten(2).transpose(1, 2).reshape(b, n, h * w, self.dim)  # (B, n, HW, E)
        v = z + self.camera[None, :, None, :]
        if self.sine:
            v = v + self.position(h, w, feats.device)[None, None]
        if self.ray_mlp is not None:
            assert self.rays.shape[1] == h * w, f"rays laid over {self.rays.shape[1]} cells, the features have {h * w}"
            v = v + self.ray_mlp(self.rays)[None]  # (1, n, HW, E)
        v = v.reshape(b, n * h * w, self.dim)
        return self.layers(v) if self.layers is not None else v
