"""The summary picture of an evaluation: each town's map, every route in the colour of its DS, every infraction marked.

One panel per town (:func:`php_cli.world.towns.plot.render` draws the map; its canvas,
:func:`~php_cli.world.towns.plot.town_canvas`, places the routes and marks on it), routes
from red (DS 0) through yellow (50) to green (100), the worst drawn last so they stay
visible; collisions are crosses, red lights triangles, off-lane and wrong-way stretches
thick dashes from where they began to where they ended, early ends (deviation, blocked,
timeout) squares. A legend strip runs along the bottom. Everything comes from the route
records (each holds its lanes), so a merged run draws like an uninterrupted one.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from php_cli.draw import write_png
from php_cli.world.routes import RoutePlanner
from php_cli.world.towns import get_town
from php_cli.world.towns.plot import render, town_canvas

BGR = tuple[int, int, int]
MARKS: dict[str, tuple[str, BGR]] = {  # infraction kind -> (shape, colour)
    "collision_vehicle": ("cross", (255, 60, 255)),
    "collision_pedestrian": ("cross", (40, 40, 255)),
    "collision_static": ("cross", (0, 165, 255)),
    "red_light": ("triangle", (0, 0, 230)),
    "stop_sign": ("triangle", (0, 120, 255)),
    "off_lane": ("dash", (255, 255, 0)),
    "wrong_way": ("dash", (255, 128, 0)),
    "deviation": ("square", (255, 255, 255)),
    "blocked": ("square", (160, 160, 160)),
    "timeout": ("square", (0, 0, 0)),
}
FONT = cv2.FONT_HERSHEY_SIMPLEX
SHIFT = 2  # cv2 sub-pixel bits of the route lines


def ds_colour(ds: float) -> BGR:
    """Red (DS 0) - yellow (50) - green (100), BGR."""
    t = float(np.clip(ds / 100.0, 0.0, 1.0))
    red = 230 if t < 0.5 else int(round(230 * (1 - t) * 2))
    green = int(round(210 * min(1.0, 2 * t)))
    return (30, green, red)


def _mark(img: np.ndarray, p: np.ndarray, shape: str, colour: BGR, r: int, end: np.ndarray | None = None) -> None:
    x, y = int(p[0]), int(p[1])
    outline = (20, 20, 20)
    if shape == "cross":
        for c, w in ((outline, 5), (colour, 3)):
            cv2.line(img, (x - r, y - r), (x + r, y + r), c, w, cv2.LINE_AA)
            cv2.line(img, (x - r, y + r), (x + r, y - r), c, w, cv2.LINE_AA)
    elif shape == "triangle":
        tri = np.array([[x, y - r], [x - r, y + r], [x + r, y + r]], np.int32)
        cv2.fillPoly(img, [tri], colour, cv2.LINE_AA)
        cv2.polylines(img, [tri], True, outline, 1, cv2.LINE_AA)
    elif shape == "square":
        cv2.rectangle(img, (x - r, y - r), (x + r, y + r), colour, -1)
        cv2.rectangle(img, (x - r, y - r), (x + r, y + r), outline, 1)
    else:  # dash: the stretch from its start to its end
        q = (int(end[0]), int(end[1])) if end is not None else (x + 1, y)
        cv2.line(img, (x, y), q, outline, 7, cv2.LINE_AA)
        cv2.line(img, (x, y), q, colour, 4, cv2.LINE_AA)


def town_panel(town_name: str, records: Sequence[Mapping[str, Any]], max_px: int = 900) -> np.ndarray:
    """One town's map with its routes and infractions (BGR)."""
    town = get_town(town_name)
    canvas = town_canvas(town, max_px=max_px)
    img = render(town, canvas)
    img = cv2.addWeighted(img, 0.6, np.zeros_like(img), 0.4, 0)  # dim the map so routes stand out
    px = canvas.to_px
    planner = RoutePlanner(town)
    width = max(2, int(round(max_px / 300)))
    for rec in sorted(records, key=lambda r: -r["scores"]["DS"]):
        route = rec["route"]
        poly = planner.build(list(route["lanes"]), route["start_s"], route["end_s"]).polyline
        line = canvas.fixed(poly, SHIFT)
        cv2.polylines(img, [line], False, ds_colour(rec["scores"]["DS"]), width, cv2.LINE_AA, SHIFT)
    r = max(4, int(round(max_px / 120)))
    for rec in records:
        for ev in rec["infractions"]:
            if ev["kind"] in MARKS and "xy" in ev:
                shape, colour = MARKS[ev["kind"]]
                end = px(ev["xy_end"]) if "xy_end" in ev else None
                _mark(img, px(ev["xy"]), shape, colour, r, end)
    ds = sum(rec["scores"]["DS"] for rec in records) / max(len(records), 1)
    title = f"{town_name}: {len(records)} routes, mean DS {ds:.1f}"
    cv2.rectangle(img, (0, 0), (img.shape[1], 40), (30, 30, 30), -1)
    cv2.putText(img, title, (10, 28), FONT, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
    return img


def legend(width: int) -> np.ndarray:
    """The legend strip: the DS colour ramp and every mark."""
    img = np.full((70, width, 3), 30, np.uint8)
    for i in range(200):
        cv2.line(img, (10 + i, 12), (10 + i, 28), ds_colour(i / 2), 1)
    cv2.putText(img, "DS 0", (10, 46), FONT, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(img, "100", (185, 46), FONT, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    x, y = 240, 20
    for kind, (shape, colour) in MARKS.items():
        _mark(img, np.array([x, y]), shape, colour, 6, np.array([x + 14, y]) if shape == "dash" else None)
        cv2.putText(img, kind.replace("collision_", "hit "), (x + 20, y + 5), FONT, 0.42, (255, 255, 255), 1,
                    cv2.LINE_AA)  # fmt: skip
        x += 150
        if x > width - 150:
            x, y = 240, y + 28
    return img


def summary_image(records: Sequence[Mapping[str, Any]], max_px: int | None = None) -> np.ndarray:
    """Every town of ``records`` as a panel, tiled, with the legend below (BGR)."""
    by_town: dict[str, list] = defaultdict(list)
    for rec in records:
        by_town[rec["town"]].append(rec)
    n = len(by_town)
    cols = math.ceil(math.sqrt(n))
    size = max_px or (1000 if n == 1 else 640)
    panels = [town_panel(t, rs, size) for t, rs in sorted(by_town.items())]
    h = max(p.shape[0] for p in panels)
    w = max(p.shape[1] for p in panels)
    rows = []
    for k in range(0, n, cols):
        row = [np.pad(p, ((0, h - p.shape[0]), (0, w - p.shape[1]), (0, 0))) for p in panels[k : k + cols]]
        row += [np.zeros((h, w, 3), np.uint8)] * (cols - len(row))
        rows.append(np.concatenate(row, axis=1))
    body = np.concatenate(rows, axis=0)
    return np.concatenate([body, legend(body.shape[1])], axis=0)


def save_summary_png(records: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Write :func:`summary_image` of ``records`` to ``path`` (through a temporary name)."""
    return write_png(path, summary_image(records), bgr=True)
