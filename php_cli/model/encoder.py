"""The double-edge transformer encoder (paper Section III-C, Eq. 1).

Each camera's feature map f (C x H x W) goes through a 1x1 convolution to z (E x H x W);
its H*W positions become tokens v = z + e with e a fixed 2D sinusoidal encoding, plus a
learned embedding of the camera (so tokens of different views at the same pixel differ);
the tokens of all cameras are concatenated and pass through K standard transformer
encoder layers (multi-head self-attention, MLP, layer norm).
"""

from __future__ import annotations

import math

import torch
from torch import nn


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
        self, channels: int, dim: int, layers: int, heads: int, ffn: int, dropout: float, cameras: int
    ) -> None:
        super().__init__()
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
        v = z + self.position(h, w, feats.device)[None, None] + self.camera[None, :, None, :]
        v = v.reshape(b, n * h * w, self.dim)
        return self.layers(v) if self.layers is not None else v
