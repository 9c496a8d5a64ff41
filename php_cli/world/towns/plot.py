"""Top-down overview pictures of a town (OpenCV), to check its geometry by eye.

Road lanes are grey with white edges, junction lanes brown with orange edges, ramp
(merge) connectors with yellow edges, roundabout lanes with magenta edges; in
close-ups a small arrow every 40 m points the driving direction; signal heads are
dots coloured by phase group; crosswalks are white stripes. :func:`town_canvas` is the
picture's :class:`~php_cli.draw.Canvas` (world frame, y up), so that other pictures (the
evaluation summary) can draw on a map at the same pixels.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from php_cli.draw import Canvas, write_png
from php_cli.world.town import Town

SHIFT = 2  # OpenCV fixed-point bits for sub-pixel drawing
GROUP_COLOURS = [(60, 60, 230), (60, 200, 60), (230, 140, 40), (40, 200, 230), (200, 60, 200), (200, 200, 200)]


def town_canvas(
    town: Town,
    bounds: tuple[float, float, float, float] | None = None,
    max_px: int = 1600,
    margin: float = 20.0,
) -> Canvas:
    """The pixels of a picture of ``town``: world frame, x right, y up.

    :param bounds: world window (xmin, ymin, xmax, ymax) [m]; the whole town if None
    :param max_px: size of the longer image side [px]
    :param margin: border around the town when ``bounds`` is None [m]
    """
    if bounds is None:
        pts = np.concatenate([r.centre for r in town.lanes])
        lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
        bounds = (lo[0], lo[1], hi[0], hi[1])
    return Canvas.fit(bounds, max_px, up="y")


def render(town: Town, canvas: Canvas | None = None) -> np.ndarray:
    """Draw ``town`` onto ``canvas`` (:func:`town_canvas`, the whole town, when None): (H, W, 3) uint8 BGR."""
    canvas = canvas or town_canvas(town)
    scale = canvas.scale
    img = canvas.image((38, 64, 40))

    def px(p: np.ndarray) -> np.ndarray:
        return canvas.fixed(p, SHIFT)

    thin = max(1, int(round(scale * 0.15)))
    recs = sorted(town.lanes, key=lambda r: r.junction_id is not None)
    for r in recs:
        poly = px(np.concatenate([r.left, r.right[::-1]]))
        fill = (70, 95, 125) if r.junction else (88, 88, 88)
        cv2.fillPoly(img, [poly], fill, cv2.LINE_AA, SHIFT)
    for r in recs:
        if r.roundabout:
            edge = (200, 80, 200)
        elif r.junction:
            edge = (40, 150, 240)
        elif r.junction_id is not None:
            edge = (40, 220, 230)
        else:
            edge = (225, 225, 225)
        for side in (r.left, r.right):
            cv2.polylines(img, [px(side)], False, edge, thin, cv2.LINE_AA, SHIFT)
        if scale < 3.0:
            continue  # lanes under ~10 px wide: arrows would only blur the picture
        for k in range(10, len(r.centre) - 5, 40):
            a, z = px(r.centre[k]), px(r.centre[k + 4])
            cv2.arrowedLine(img, tuple(a), tuple(z), (160, 230, 160), thin, cv2.LINE_AA, SHIFT, 0.4)
    for cw in town.crosswalks:
        d = cw.end - cw.start
        along = d / max(np.linalg.norm(d), 1e-9)
        across = np.array([-along[1], along[0]]) * cw.width / 2
        for t in np.arange(0.25, np.linalg.norm(d), 1.0):
            p = cw.start + along * t
            quad = np.stack([p - across, p + across, p + across + along * 0.5, p - across + along * 0.5])
            cv2.fillPoly(img, [px(quad)], (235, 235, 235), cv2.LINE_AA, SHIFT)
    radius = max(2, int(round(scale * 1.2)))
    for h in town.signal_heads:
        c = px(h.position) >> SHIFT
        cv2.circle(img, (int(c[0]), int(c[1])), radius, GROUP_COLOURS[h.group % len(GROUP_COLOURS)], -1, cv2.LINE_AA)
    label = f"{town.name} ({town.split})  {len(town.lanes)} lanes"
    cv2.putText(img, label, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
    return img


def save_png(town: Town, path: str | Path, **kwargs) -> Path:
    """Write :func:`render` of ``town`` to ``path`` as PNG (keyword arguments go to :func:`town_canvas`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_png(path, render(town, town_canvas(town, **kwargs)), bgr=True)
