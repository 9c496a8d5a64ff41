"""Panels laid out in rows: one picture from several, with white gaps between."""

from __future__ import annotations

import numpy as np

GAP = 4  # white pixels between panels and rows

Rows = list[list[np.ndarray]]


def tile(rows: Rows, gap: int = GAP) -> np.ndarray:
    """Panels (H, W, 3) uint8 side by side in each row, rows one above the other, ``gap`` white pixels
    between; every panel and row is aligned to the top left and padded with white."""
    strips = []
    for panels in rows:
        h = max(p.shape[0] for p in panels)
        padded = []
        for p in panels:
            cell = np.full((h, p.shape[1], 3), 255, np.uint8)
            cell[: p.shape[0]] = p
            padded += [cell, np.full((h, gap, 3), 255, np.uint8)]
        strips.append(np.concatenate(padded[:-1], axis=1))
    width = max(s.shape[1] for s in strips)
    out = []
    for s in strips:
        row = np.full((s.shape[0], width, 3), 255, np.uint8)
        row[:, : s.shape[1]] = s
        out += [row, np.full((gap, width, 3), 255, np.uint8)]
    return np.concatenate(out[:-1], axis=0)
