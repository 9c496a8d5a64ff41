"""A rectangle of the plane drawn as pixels: its bounds [m], its scale [px/m], which axis points up.

Two orientations cover every picture here. ``up="y"`` is a map seen from above: x to the
right, y up (a town, an evaluation's routes). ``up="x"`` is the ego frame: x forward up
the picture, y left pointing left (the BEV panels, ``php view``'s top-down scene).
Pixels are (u right, v down) in OpenCV's coordinates, where an integer is a pixel's centre.

The transform is fixed by one point of the plane, ``anchor``, landing on pixel
``anchor_px``: :meth:`Canvas.fit` puts the bounds' top-left corner on pixel (0, 0) (the
labeller's panels, the town maps); :meth:`Canvas.around` puts a centre on the picture's
middle pixel (the top-down view around the ego). Both are written as
``anchor_px -+ (p - anchor) * scale`` so that the pixels come out bit for bit as the
drawings had them before they shared this class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_ROUND_OFF = 1e-9  # [px] an extent this close above a whole number of pixels is that number (float error)


def fixed(px: np.ndarray, shift: int) -> np.ndarray:
    """Pixel coordinates (..., 2) as cv2's fixed-point int32: draw with ``shift=shift`` (1/2**shift px)."""
    return np.round(np.asarray(px) * (1 << shift)).astype(np.int32)


@dataclass(frozen=True)
class Canvas:
    """``bounds`` of the plane drawn at ``scale``; see the module docstring for ``up`` and the anchor."""

    bounds: tuple[float, float, float, float]  # x_min, y_min, x_max, y_max [m]
    scale: float  # [px/m]
    up: str = "y"  # "y": a map (x right, y up); "x": the ego frame (x forward up, y left pointing left)
    anchor: tuple[float, float] | None = None  # a point [m] of the plane; None: the bounds' top-left corner
    anchor_px: tuple[float, float] = (0.0, 0.0)  # the pixel (u, v) that ``anchor`` lands on

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.bounds
        if self.up not in ("x", "y"):
            raise ValueError(f"up must be 'x' or 'y', not {self.up!r}")
        if not (x1 > x0 and y1 > y0 and self.scale > 0):
            raise ValueError(f"empty canvas: bounds {self.bounds!r}, scale {self.scale!r}")

    @classmethod
    def fit(cls, bounds: tuple[float, float, float, float], longer_px: int, up: str = "y") -> Canvas:
        """``bounds`` (x_min, y_min, x_max, y_max) [m] scaled to ``longer_px`` px on their longer side,
        the top-left corner on pixel (0, 0)."""
        x0, y0, x1, y1 = (float(v) for v in bounds)
        return cls((x0, y0, x1, y1), longer_px / max(x1 - x0, y1 - y0), up)

    @classmethod
    def around(cls, centre: tuple[float, float], size_px: int, metres: float, up: str = "x") -> Canvas:
        """A square ``metres`` [m] wide drawn ``size_px`` px wide, ``centre`` [m] on its middle pixel."""
        cx, cy = (float(v) for v in centre)
        half = metres / 2.0
        middle = (size_px - 1) / 2.0
        return cls((cx - half, cy - half, cx + half, cy + half), size_px / metres, up, (cx, cy), (middle, middle))

    @property
    def corner(self) -> tuple[float, float]:
        """The bounds' top-left corner [m]: (x_min, y_max) of a map, (x_max, y_max) of the ego frame."""
        x0, _, x1, y1 = self.bounds
        return (x0, y1) if self.up == "y" else (x1, y1)

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) [px]: the bounds' extent in pixels, rounded up."""
        x0, y0, x1, y1 = self.bounds
        across, along = ((x1 - x0), (y1 - y0)) if self.up == "y" else ((y1 - y0), (x1 - x0))
        return math.ceil(along * self.scale - _ROUND_OFF), math.ceil(across * self.scale - _ROUND_OFF)

    def image(self, fill: int | tuple[int, int, int] = 255) -> np.ndarray:
        """A blank (height, width, 3) uint8 picture of the canvas, every pixel ``fill``."""
        return np.full((*self.shape, 3), fill, np.uint8)

    def to_px(self, points: np.ndarray) -> np.ndarray:
        """Points (..., 2) [m] of the plane to pixel coordinates (..., 2) (u right, v down), float."""
        p = np.asarray(points, np.float64)
        ax, ay = self.anchor if self.anchor is not None else self.corner
        au, av = self.anchor_px
        s = self.scale
        if self.up == "y":
            return np.stack([au + (p[..., 0] - ax) * s, av - (p[..., 1] - ay) * s], axis=-1)
        return np.stack([au - (p[..., 1] - ay) * s, av - (p[..., 0] - ax) * s], axis=-1)

    def fixed(self, points: np.ndarray, shift: int) -> np.ndarray:
        """Points (..., 2) [m] as cv2's fixed-point pixel coordinates (int32; draw with ``shift=shift``)."""
        return fixed(self.to_px(points), shift)
