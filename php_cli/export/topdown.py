"""Top-down (bird's-eye) pictures of a scene state, ego-centred with the ego driving up.

``TopdownView`` maps world points to pixels (through the ego frame onto a
:class:`~php_cli.draw.Canvas`); ``draw_topdown`` paints a scene through
one: lanes (surface, edges, faint centre lines; junction lanes tinted), crosswalks,
traffic lights coloured by their lamp, agents and the ego as boxes, the plan path and
the target point. Other pictures (the labeller's BEV panels) can share the view and
draw on top of, or beside, the same frame. Images are RGB uint8; lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from php_cli.draw import Canvas, fixed
from php_cli.world import geometry as geo
from php_cli.world.scene import AGENT_OBSTACLE, AGENT_PEDESTRIAN, SceneState

SHIFT = 4  # cv2 sub-pixel bits: coordinates are drawn in 1/16 px
COLOURS = {
    "background": (38, 40, 44),
    "lane": (92, 94, 98),
    "junction": (92, 104, 150),
    "edge": (215, 215, 215),
    "junction_edge": (150, 160, 200),
    "centre": (120, 122, 128),
    "crosswalk": (200, 200, 200),
    "vehicle": (70, 130, 235),
    "pedestrian": (245, 150, 40),
    "obstacle": (150, 150, 150),
    "ego": (40, 205, 90),
    "plan": (255, 215, 0),
    "target": (235, 50, 50),
    "text": (235, 235, 235),
}
LIGHT_COLOURS = {0: (150, 150, 150), 1: (40, 220, 60), 2: (240, 200, 0), 3: (235, 40, 40)}  # SIGNAL_*


@dataclass(frozen=True)
class TopdownView:
    """A square window ``metres`` wide around the ego, heading up, ``ahead`` m of it above the centre."""

    ego_pose: np.ndarray  # (3,) x [m], y [m], heading [rad]
    size_px: int = 448
    metres: float = 80.0
    ahead: float = 20.0  # the picture centre lies this far ahead of the ego [m]

    @cached_property
    def canvas(self) -> Canvas:
        """The window in the ego frame: centred ``ahead`` m in front of the ego, on the middle pixel."""
        return Canvas.around((self.ahead, 0.0), self.size_px, self.metres, up="x")

    @property
    def scale(self) -> float:
        """Pixels per metre."""
        return self.canvas.scale

    def to_px(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 2) [m] to pixel coordinates (..., 2) (u right, v down)."""
        local = geo.to_frame(np.asarray(points, np.float64), np.asarray(self.ego_pose, np.float64))
        return self.canvas.to_px(local)

    def fixed(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 2) [m] as cv2's fixed-point pixel coordinates, int32 (draw with ``shift=SHIFT``)."""
        return fixed(self.to_px(points), SHIFT)


def _lines(img: np.ndarray, view: TopdownView, lines: list[np.ndarray], colour, thickness: int = 1) -> None:
    lines = [view.fixed(p) for p in lines if len(p) >= 2]
    if lines:
        cv2.polylines(img, lines, False, colour, thickness, cv2.LINE_AA, SHIFT)


def _polygons(img: np.ndarray, view: TopdownView, polygons: list[np.ndarray], colour) -> None:
    # One call per polygon: a multi-contour fillPoly leaves holes where polygons overlap (junctions).
    for p in polygons:
        if len(p) >= 3:
            cv2.fillPoly(img, [view.fixed(p)], colour, cv2.LINE_AA, SHIFT)


def draw_lanes(img: np.ndarray, view: TopdownView, scene: SceneState) -> None:
    lanes = scene.lanes
    surfaces = {True: [], False: []}
    edges = {True: [], False: []}
    centres = []
    for i in range(len(lanes)):
        left, right = lanes.polyline(i, "left"), lanes.polyline(i, "right")
        junction = bool(lanes.junction[i])
        surfaces[junction].append(np.concatenate([left, right[::-1]]))
        edges[junction] += [left, right]
        centres.append(lanes.polyline(i, "centre"))
    _polygons(img, view, surfaces[False], COLOURS["lane"])
    _polygons(img, view, surfaces[True], COLOURS["junction"])
    _lines(img, view, centres, COLOURS["centre"])
    _lines(img, view, edges[True], COLOURS["junction_edge"])
    _lines(img, view, edges[False], COLOURS["edge"])


def _boxes(xy: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray) -> np.ndarray:
    return geo.box_corners(np.asarray(xy, float).reshape(-1, 2), heading, length, width)


def draw_agents(img: np.ndarray, view: TopdownView, scene: SceneState) -> None:
    a = scene.agents
    if len(a):
        corners = _boxes(a.xy, a.heading, a.length, a.width)
        for kind, colour in ((None, "vehicle"), (AGENT_PEDESTRIAN, "pedestrian"), (AGENT_OBSTACLE, "obstacle")):
            sel = ~np.isin(a.kind, (AGENT_PEDESTRIAN, AGENT_OBSTACLE)) if kind is None else a.kind == kind
            _polygons(img, view, list(corners[sel]), COLOURS[colour])
        fronts = [c[[0, 3]] for c in corners]  # front-left, front-right
        _lines(img, view, fronts, (255, 255, 255))
    ego = _boxes(scene.ego_pose[:2], [scene.ego_pose[2]], [scene.ego_size[0]], [scene.ego_size[1]])[0]
    _polygons(img, view, [ego], COLOURS["ego"])
    _lines(img, view, [ego[[0, 3]]], (255, 255, 255), 2)


def draw_lights(img: np.ndarray, view: TopdownView, scene: SceneState) -> None:
    lights = scene.lights
    thickness = max(2, round(0.6 * view.scale))
    for xy, heading, width, state in zip(lights.xy, lights.heading, lights.width, lights.state, strict=True):
        n = np.array([-np.sin(heading), np.cos(heading)]) * width / 2
        _lines(img, view, [np.stack([xy - n, xy + n])], LIGHT_COLOURS.get(int(state), LIGHT_COLOURS[0]), thickness)


def draw_plan(img: np.ndarray, view: TopdownView, scene: SceneState) -> None:
    _lines(img, view, [np.asarray(scene.plan_path, float)], COLOURS["plan"], max(2, round(0.3 * view.scale)))
    target = geo.from_frame(np.asarray(scene.target_point, float), np.asarray(scene.ego_pose, float))
    u, v = np.round(view.to_px(target)).astype(int)
    cv2.circle(img, (int(u), int(v)), max(3, round(0.8 * view.scale)), COLOURS["target"], 2, cv2.LINE_AA)


def draw_topdown(
    scene: SceneState, size_px: int = 448, metres: float = 80.0, view: TopdownView | None = None
) -> np.ndarray:
    """The scene from above: ``(size_px, size_px, 3)`` uint8 RGB, ``metres`` across, the ego driving up."""
    view = view or TopdownView(np.asarray(scene.ego_pose, float), size_px, metres, ahead=metres / 4)
    img = view.canvas.image(COLOURS["background"])
    draw_lanes(img, view, scene)
    _polygons(img, view, list(np.asarray(scene.crosswalks.corners, float)), COLOURS["crosswalk"])
    draw_lights(img, view, scene)
    draw_plan(img, view, scene)
    draw_agents(img, view, scene)
    draw_scale_bar(img, view)
    return img


def draw_scale_bar(img: np.ndarray, view: TopdownView, metres: float = 10.0) -> None:
    """A ``metres`` bar at the bottom left, labelled."""
    h = img.shape[0]
    x0, y = 8, h - 10
    x1 = x0 + int(round(metres * view.scale))
    cv2.line(img, (x0, y), (x1, y), COLOURS["text"], 2)
    put_text(img, f"{metres:g} m", (x1 + 4, y + 4))


def put_text(img: np.ndarray, text: str, origin: tuple[int, int], scale: float = 0.4) -> None:
    """Small white text on a black box (readable on any background); ``origin`` is its baseline start."""
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = origin
    cv2.rectangle(img, (x - 2, y - h - 2), (x + w + 2, y + base), (0, 0, 0), -1)
    cv2.putText(img, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, COLOURS["text"], 1, cv2.LINE_AA)
