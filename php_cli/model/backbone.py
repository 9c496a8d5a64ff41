"""The image backbone: the ResNet family (He et al. 2016) in plain torch, with a width multiplier.

``ResNet(depth, width)`` follows torchvision's layout (7x7 stem, max-pool, four stages
of Basic or Bottleneck blocks) with the first stage's channels set by ``width`` (64 in
the original) and doubled per stage; it returns the last stage's feature map at stride
32 (the paper's f in R^{C x H0/32 x W0/32}). No pretrained weights can be downloaded
here, so the network trains from scratch unless ``load_weights`` is given a local file.
"""

from __future__ import annotations

import os

import torch
from torch import nn

_LAYOUT = {
    "resnet18": ("basic", (2, 2, 2, 2)),
    "resnet34": ("basic", (3, 4, 6, 3)),
    "resnet50": ("bottleneck", (3, 4, 6, 3)),
}


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, cin: int, width: int, stride: int) -> None:
        super().__init__()
        cout = width * self.expansion
        self.conv1 = nn.Conv2d(cin, width, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        nn.init.zeros_(self.bn2.weight)  # each residual block starts as the identity
        self.down = _downsample(cin, cout, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return torch.relu(y + (self.down(x) if self.down is not None else x))


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, cin: int, width: int, stride: int) -> None:
        super().__init__()
        cout = width * self.expansion
        self.conv1 = nn.Conv2d(cin, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, cout, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(cout)
        nn.init.zeros_(self.bn3.weight)
        self.down = _downsample(cin, cout, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        y = torch.relu(self.bn2(self.conv2(y)))
        y = self.bn3(self.conv3(y))
        return torch.relu(y + (self.down(x) if self.down is not None else x))


def _downsample(cin: int, cout: int, stride: int) -> nn.Module | None:
    if stride == 1 and cin == cout:
        return None
    return nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))


class ResNet(nn.Module):
    """(N, 3, H, W) float images in [0, 1] -> (N, C, H/32, W/32) features; ``out_channels`` = C."""

    def __init__(self, depth: str = "resnet18", width: int = 64) -> None:
        super().__init__()
        kind, blocks = _LAYOUT[depth]
        block = BasicBlock if kind == "basic" else Bottleneck
        self.stem = nn.Sequential(
            nn.Conv2d(3, width, 7, 2, 3, bias=False),
            nn.BatchNorm2d(width),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1),
        )
        stages, cin = [], width
        for i, n in enumerate(blocks):
            w = width * 2**i
            layers = []
            for j in range(n):
                layers.append(block(cin, w, 2 if (j == 0 and i > 0) else 1))
                cin = w * block.expansion
            stages.append(nn.Sequential(*layers))
        self.stages = nn.Sequential(*stages)
        self.out_channels = cin
        # ImageNet statistics: a weights file trained the usual way expects them
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = (images - self.mean) / self.std
        return self.stages(self.stem(x))


def camera_features(backbone: ResNet, images: torch.Tensor) -> torch.Tensor:
    """(B, n_cam, 3, H, W) images (uint8, or floats in [0, 1]) -> (B, n_cam, C, H/32, W/32): the cameras share
    the backbone, run as one batched call over B x n_cam images (channels_last, the faster layout on CPU)."""
    b, n = images.shape[:2]
    x = images.flatten(0, 1)
    x = (x.float() / 255.0 if x.dtype == torch.uint8 else x).contiguous(memory_format=torch.channels_last)
    feats = backbone(x)  # (B*n, C, H/32, W/32)
    return feats.reshape(b, n, *feats.shape[1:])


def load_weights(backbone: ResNet, path: str | os.PathLike) -> list[str]:
    """Load a local state dict (or a checkpoint with ``model`` / ``state_dict``) into ``backbone``.

    Keys may use torchvision's names (``conv1``, ``bn1``, ``layer1.0...``); the classifier
    (``fc``) is skipped. Returns the backbone's keys the file did not provide.
    """
    state = torch.load(path, map_location="cpu", weights_only=True)
    for key in ("model", "state_dict"):
        if isinstance(state, dict) and isinstance(state.get(key), dict):
            state = state[key]
    renamed = {}
    for k, v in state.items():
        k = k.removeprefix("backbone.").removeprefix("module.")
        if k.startswith("fc."):
            continue
        k = k.replace("conv1.", "stem.0.", 1) if k.startswith("conv1.") else k
        k = k.replace("bn1.", "stem.1.", 1) if k.startswith("bn1.") else k
        if k.startswith("layer"):
            stage = int(k[5]) - 1
            k = f"stages.{stage}" + k[6:]
        k = k.replace(".downsample.", ".down.")
        renamed[k] = v
    missing, _ = backbone.load_state_dict(renamed, strict=False)
    return list(missing)
