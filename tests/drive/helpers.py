"""Hand-built double-edges for the driving tests: lanes from centre lines, attributes by hand."""

from __future__ import annotations

import numpy as np

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.world import geometry as geo

NH = LabelConfig().points_per_edge  # 10 points per edge


def straight(y: float, x0: float = -20.0, x1: float = 40.0) -> np.ndarray:
    """A centre line along +x at ``y`` [m]."""
    return np.array([[x0, y], [x1, y]])


def arc(radius: float, degrees: float, start=(0.0, 0.0)) -> np.ndarray:
    """A left-turning centre line from ``start`` heading +x, of ``radius`` [m] over ``degrees``."""
    th = np.linspace(0.0, np.deg2rad(degrees), 200)
    return np.stack([start[0] + radius * np.sin(th), start[1] + radius * (1 - np.cos(th))], -1)


def make_label(lanes: list[dict], speed: float = 10.0, signal: int = 0) -> DoubleEdgeLabel:
    """A label with ``lanes``: dicts of ``centre`` (polyline), optional ``width`` [m], ``dir``, ``int``
    (0/1), ``plan`` and ``occ`` (NH section values, or one value for all)."""
    lab = DoubleEdgeLabel.empty(LabelConfig())
    for i, ln in enumerate(lanes):
        line = np.asarray(ln["centre"], float)
        centre = geo.resample(line, NH)
        h = geo.interpolate_heading(line, np.linspace(0.0, geo.cumulative_length(line)[-1], NH))  # the lane's own
        normal = np.stack([-np.sin(h), np.cos(h)], -1) * ln.get("width", 3.5) / 2
        lab.points[i, :NH] = centre + normal
        lab.points[i, NH:] = centre - normal
        lab.valid[i] = True
        lab.lane_id[i] = i
        lab.dir[i] = ln.get("dir", 1)
        lab.int[i] = ln.get("int", 0)
        for key, default in (("plan", 1), ("occ", 1)):
            v = np.broadcast_to(np.asarray(ln.get(key, default), np.uint8), (NH,))
            getattr(lab, key)[i] = np.concatenate([v, v])
    lab.speed = speed
    lab.signal = signal
    return lab


def sections_x(x0: float = -20.0, x1: float = 40.0) -> np.ndarray:
    """The x of the NH cross-sections of a straight lane from x0 to x1."""
    return np.linspace(x0, x1, NH)
