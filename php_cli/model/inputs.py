"""Camera images as the network sees them: resized once, stacked, uint8.

Training (``php_cli.train.data``) and inference (``php_cli.model.inference``) both go
through :func:`prepare_views`, so a live frame is resized exactly as the training frames
were.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np


def resize_image(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 -> (h, w, 3) uint8 with ``size`` = (w, h); area interpolation when shrinking."""
    w, h = int(size[0]), int(size[1])
    if image.shape[1] == w and image.shape[0] == h:
        return np.ascontiguousarray(image)
    shrink = image.shape[1] > w or image.shape[0] > h
    return cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def prepare_views(images: Mapping[str, np.ndarray], cameras: Sequence[str], size: tuple[int, int]) -> np.ndarray:
    """Camera name -> (B, H, W, 3) uint8 RGB  ==>  (B, n_cam, 3, h, w) uint8, cameras in ``cameras`` order."""
    missing = [c for c in cameras if c not in images]
    if missing:
        raise KeyError(f"images lack camera(s) {', '.join(missing)}; have {', '.join(images)}")
    per_cam = []
    for name in cameras:
        batch = np.asarray(images[name])
        if batch.ndim == 3:
            batch = batch[None]
        per_cam.append(np.stack([resize_image(im, size) for im in batch]))
    return np.ascontiguousarray(np.stack(per_cam, 1).transpose(0, 1, 4, 2, 3))
