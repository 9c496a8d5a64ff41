"""Pictures of a double-edge frame: the paper's Figure 3 BEV panels and its Figure 5 view.

:func:`bev_panel` draws one attribute of a label over the BEV range, ego frame x forward
pointing up and y left pointing left: (a) ``int`` junction lanes in blue, (b) ``dir``
lanes along the ego's direction in green, (c) ``occ`` free points in orange, (d)
``plan`` planned points in yellow, zeros in grey. Both edges of every valid double-edge
are drawn; lane-level attributes colour the edge lines, point-level ones the points (drawn
a little inside their lane, so that two lanes sharing an edge do not hide each other's).
:func:`draw_planned_lane` fills the planned lane into a camera image (the cross-sections
with ``plan = 1``, on the ground, through the camera's own projection).
:func:`render_label` tiles the four cameras above the four panels; it takes any label,
so predictions draw the same way. :func:`render_frame` does it for a labelled dataset's frame.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import replace

import cv2
import numpy as np

from php_cli.draw import GAP, Canvas, fixed, tile
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.label.reader import LabelledDataset
from php_cli.sensors.camera import CameraConfig, CameraRig, project
from php_cli.world import geometry as geo
from php_cli.world.scene import SIGNAL_NAMES, SceneState

RGB = tuple[int, int, int]
COLOURS: dict[str, RGB] = {"int": (91, 155, 213), "dir": (116, 171, 79), "occ": (244, 173, 124), "plan": (255, 192, 0)}
TITLES = {"int": "(a) int: junction", "dir": "(b) dir: ego direction", "occ": "(c) occ: free", "plan": "(d) plan"}
ATTRIBUTES = ("int", "dir", "occ", "plan")
GREY: RGB = (170, 170, 170)
INK: RGB = (40, 40, 40)
AGENT: RGB = (205, 110, 50)  # dashed boxes of the traffic participants in the occ panel
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SHIFT = 4  # fixed-point bits for sub-pixel drawing
_INSET = 0.15  # point-level dots are drawn this fraction of their cross-section into their lane


def bev_canvas(bev_range: tuple[float, float, float, float], size: int = 320) -> Canvas:
    """The pixels of a BEV plot: ``bev_range`` [m] (ego frame) scaled to ``size`` px on its longer side,
    x forward up, y left pointing left."""
    return Canvas.fit(bev_range, size, up="x")


_MARGIN = {"left": 34, "top": 24, "bottom": 22, "right": 10}  # around the plot: axis labels and title [px]


def _polylines(image: np.ndarray, lines: Sequence[np.ndarray], colour: RGB, thickness: int) -> None:
    if len(lines):
        cv2.polylines(image, [fixed(p, _SHIFT) for p in lines], False, colour, thickness, cv2.LINE_AA, _SHIFT)


def _dots(image: np.ndarray, px: np.ndarray, colour: RGB, radius: float | np.ndarray) -> None:
    """Filled dots at ``px`` (N, 2); ``radius`` [px] one for all or one per dot."""
    radii = np.broadcast_to(np.round(np.asarray(radius, float) * (1 << _SHIFT)).astype(int), (len(px),))
    for (u, v), r in zip(fixed(px.reshape(-1, 2), _SHIFT), radii, strict=True):
        cv2.circle(image, (int(u), int(v)), int(r), colour, -1, cv2.LINE_AA, _SHIFT)


def _point_radius(px: np.ndarray, largest: float) -> np.ndarray:
    """Dot radius [px] per point of (n, np, 2) double-edges: smaller on short lanes, so their dots stay apart."""
    nh = px.shape[1] // 2
    spacing = np.linalg.norm(np.diff(px[:, :nh], axis=1), axis=-1).mean(axis=1) if nh > 1 else np.full(len(px), 9.0)
    radius = np.clip(0.3 * spacing, 1.0, largest)
    return np.repeat(radius, px.shape[1])


def _dashed_polygon(image: np.ndarray, px: np.ndarray, colour: RGB, dash: float = 4.0) -> None:
    closed = np.concatenate([px, px[:1]])
    length = geo.cumulative_length(closed)[-1]
    s = np.arange(0.0, length, dash)
    for a, b in zip(s[::2], s[1::2], strict=False):
        seg = geo.interpolate(closed, np.array([a, b]))
        _polylines(image, [seg], colour, 1)


def _grid(plot: np.ndarray, canvas: Canvas, step: float) -> None:
    x0, y0, x1, y1 = canvas.bounds
    h, w = plot.shape[:2]
    for x in np.arange(math.ceil(x0 / step) * step, x1 + 1e-9, step):
        v = int(round(canvas.to_px(np.array([x, 0.0]))[1]))
        cv2.line(plot, (0, v), (w - 1, v), (235, 235, 235), 1)
    for y in np.arange(math.ceil(y0 / step) * step, y1 + 1e-9, step):
        u = int(round(canvas.to_px(np.array([0.0, y]))[0]))
        cv2.line(plot, (u, 0), (u, h - 1), (235, 235, 235), 1)


def _frame(plot: np.ndarray, canvas: Canvas, step: float, title: str) -> np.ndarray:
    """The plot inside its margins: border, tick labels (x forward up the left side, y left along the bottom), title."""
    x0, y0, x1, y1 = canvas.bounds
    h, w = plot.shape[:2]
    left, top = _MARGIN["left"], _MARGIN["top"]
    image = np.full((top + h + _MARGIN["bottom"], left + w + _MARGIN["right"], 3), 255, np.uint8)
    image[top : top + h, left : left + w] = plot
    cv2.rectangle(image, (left - 1, top - 1), (left + w, top + h), INK, 1)
    for x in np.arange(math.ceil(x0 / step) * step, x1 + 1e-9, step):
        v = top + int(round(canvas.to_px(np.array([x, 0.0]))[1]))
        cv2.line(image, (left - 4, v), (left - 1, v), INK, 1)
        (tw, _), _ = cv2.getTextSize(f"{x:g}", _FONT, 0.33, 1)
        cv2.putText(image, f"{x:g}", (left - 6 - tw, v + 4), _FONT, 0.33, INK, 1, cv2.LINE_AA)
    for y in np.arange(math.ceil(y0 / step) * step, y1 + 1e-9, step):
        u = left + int(round(canvas.to_px(np.array([0.0, y]))[0]))
        cv2.line(image, (u, top + h), (u, top + h + 3), INK, 1)
        (tw, _), _ = cv2.getTextSize(f"{y:g}", _FONT, 0.33, 1)
        cv2.putText(image, f"{y:g}", (u - tw // 2, top + h + 14), _FONT, 0.33, INK, 1, cv2.LINE_AA)
    cv2.putText(image, "x [m]", (2, top - 6), _FONT, 0.33, INK, 1, cv2.LINE_AA)
    (tw, _), _ = cv2.getTextSize("y [m]", _FONT, 0.33, 1)
    cv2.putText(image, "y [m]", (image.shape[1] - tw - 2, image.shape[0] - 2), _FONT, 0.33, INK, 1, cv2.LINE_AA)
    cv2.putText(image, title, (left + 40, top - 7), _FONT, 0.45, INK, 1, cv2.LINE_AA)
    return image


def _ego(image: np.ndarray, canvas: Canvas, size: tuple[float, float]) -> None:
    length, width = size
    box = geo.box_corners(np.zeros((1, 2)), np.zeros(1), np.array([length]), np.array([width]))[0]
    px = canvas.to_px(box)
    cv2.fillPoly(image, [fixed(px, _SHIFT)], INK, cv2.LINE_AA, _SHIFT)
    nose = canvas.to_px(np.array([[length / 2, 0.0], [length / 2 - 1.4, 0.6], [length / 2 - 1.4, -0.6]]))
    cv2.fillPoly(image, [fixed(nose, _SHIFT)], (255, 255, 255), cv2.LINE_AA, _SHIFT)


def _target(image: np.ndarray, canvas: Canvas, target: np.ndarray) -> None:
    """The target point as a cross, pulled onto the range's border when it lies outside."""
    x0, y0, x1, y1 = canvas.bounds
    t = np.asarray(target, float)
    inside = x0 <= t[0] <= x1 and y0 <= t[1] <= y1
    if not inside:
        k = min(
            abs((x1 if t[0] > 0 else x0) / t[0]) if t[0] else np.inf,
            abs((y1 if t[1] > 0 else y0) / t[1]) if t[1] else np.inf,
        )
        t = t * k * 0.97  # just inside the border
    u, v = canvas.to_px(t)
    r = 5
    colour = (200, 30, 30)
    cv2.line(image, (int(u - r), int(v - r)), (int(u + r), int(v + r)), colour, 2, cv2.LINE_AA)
    cv2.line(image, (int(u - r), int(v + r)), (int(u + r), int(v - r)), colour, 2, cv2.LINE_AA)
    text = "target" if inside else "target (beyond)"
    (tw, _), _ = cv2.getTextSize(text, _FONT, 0.33, 1)
    tu = int(u) + 6 if u + 6 + tw < image.shape[1] else int(u) - 6 - tw
    tv = int(v) + 14 if v + 14 < image.shape[0] else int(v) - 8
    cv2.putText(image, text, (tu, tv), _FONT, 0.33, colour, 1, cv2.LINE_AA)


def bev_panel(
    label: DoubleEdgeLabel,
    cfg: LabelConfig,
    attribute: str,
    *,
    size: int = 320,
    ego_size: tuple[float, float] = (4.5, 1.9),
    agents: np.ndarray | None = None,
) -> np.ndarray:
    """One Figure 3 panel of ``label``: (H, W, 3) uint8 RGB.

    :param attribute: ``"int"``, ``"dir"``, ``"occ"`` or ``"plan"``
    :param size: pixels along the longer side of the BEV range
    :param ego_size: ego length, width [m]
    :param agents: (A, 4, 2) ego-frame box corners [m] of the traffic participants, drawn
        dashed in the ``occ`` panel
    """
    if attribute not in ATTRIBUTES:
        raise ValueError(f"attribute must be one of {ATTRIBUTES}, not {attribute!r}")
    canvas = bev_canvas(cfg.bev_range, size)
    x0, y0, x1, y1 = canvas.bounds
    step = 10.0 if max(x1 - x0, y1 - y0) <= 120 else 20.0
    plot = canvas.image()
    _grid(plot, canvas, step)
    nh = label.points.shape[1] // 2
    valid = np.flatnonzero(label.valid)
    px = canvas.to_px(label.points[valid])  # (n, np, 2)
    colour = COLOURS[attribute]
    on = getattr(label, attribute)[valid].astype(bool)
    largest = float(np.clip(size / 110, 1.5, 3.0))  # dot radius [px]
    if attribute in ("int", "dir"):
        for sel, c in ((~on, GREY), (on, colour)):
            _polylines(plot, [p for p in px[sel, :nh]] + [p for p in px[sel, nh:]], c, 2)
            _dots(plot, px[sel].reshape(-1, 2), c, _point_radius(px[sel], 0.7 * largest))
    else:
        if attribute == "occ" and agents is not None and len(agents):
            for box in canvas.to_px(np.asarray(agents, float)):
                _dashed_polygon(plot, box, AGENT)
        _polylines(plot, [p for p in px[:, :nh]] + [p for p in px[:, nh:]], GREY, 1)
        # Two lanes sharing an edge put points in one place: draw each a little into its own lane.
        across = np.concatenate([px[:, nh:], px[:, :nh]], axis=1) - px
        inset = px + _INSET * across
        radius = _point_radius(px, largest).reshape(on.shape)
        _dots(plot, inset[on], colour, radius[on])
        _dots(plot, inset[~on], GREY, radius[~on])
    _ego(plot, canvas, ego_size)
    if attribute == "plan":
        _target(plot, canvas, label.target_point)
    return _frame(plot, canvas, step, TITLES[attribute])


# -- the planned lane on a camera image ------------------------------------------------


def _clip_near(poly: np.ndarray, cam: CameraConfig, near: float) -> np.ndarray:
    """Sutherland-Hodgman of an ego-frame polygon (N, 3) against the plane ``near`` m before the camera."""
    forward = cam.rotation()[2]
    depth = (poly - np.array([cam.x, cam.y, cam.z])) @ forward - near
    out = []
    for j in range(len(poly)):
        a, b, da, db = poly[j - 1], poly[j], depth[j - 1], depth[j]
        if da >= 0:
            out.append(a)
        if (da >= 0) != (db >= 0):
            out.append(a + (b - a) * (da / (da - db)))
    return np.asarray(out).reshape(-1, 3)


def planned_quads(label: DoubleEdgeLabel) -> list[np.ndarray]:
    """Ground quads (4, 2) [m] between consecutive planned cross-sections of every double-edge."""
    nh = label.points.shape[1] // 2
    quads = []
    for i in np.flatnonzero(label.valid):
        planned = label.plan[i, :nh].astype(bool)
        left, right = label.points[i, :nh], label.points[i, nh:]
        for k in np.flatnonzero(planned[:-1] & planned[1:]):
            quads.append(np.stack([left[k], left[k + 1], right[k + 1], right[k]]).astype(float))
    return quads


def draw_planned_lane(
    image: np.ndarray, label: DoubleEdgeLabel, cam: CameraConfig, *, alpha: float = 0.45, near: float = 0.2
) -> np.ndarray:
    """``image`` (H, W, 3) uint8 RGB with the planned lane filled in yellow, semi-transparent.

    ``cam`` is the camera that took the image; its width and height are set to the image's
    (a resized image is the same camera with a scaled focal length).
    """
    h, w = image.shape[:2]
    cam = replace(cam, width=w, height=h)
    mask = np.zeros((h, w), np.uint8)
    for quad in planned_quads(label):
        poly = _clip_near(np.concatenate([quad, np.zeros((4, 1))], axis=1), cam, near)
        if len(poly) < 3:
            continue
        uv, _ = project(poly, np.zeros(3), cam)  # ego frame = world frame at the zero pose
        if np.all(np.isfinite(uv)):
            cv2.fillPoly(mask, [fixed(np.clip(uv, -4 * w, 5 * w), _SHIFT)], 255, cv2.LINE_AA, _SHIFT)
    a = (mask.astype(np.float32) * (alpha / 255.0))[..., None]
    return (image * (1 - a) + np.array(COLOURS["plan"], np.float32) * a).round().astype(np.uint8)


# -- whole frames ----------------------------------------------------------------------


def _resize(image: np.ndarray, width: int) -> np.ndarray:
    h = max(1, round(image.shape[0] * width / image.shape[1]))
    return cv2.resize(image, (width, h), interpolation=cv2.INTER_AREA if image.shape[1] > width else cv2.INTER_LINEAR)


def _name(image: np.ndarray, name: str) -> np.ndarray:
    out = image.copy()
    (tw, th), base = cv2.getTextSize(name, _FONT, 0.45, 1)
    cv2.rectangle(out, (0, 0), (tw + 8, th + base + 6), (0, 0, 0), -1)
    cv2.putText(out, name, (4, th + 3), _FONT, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def agent_boxes(scene: SceneState) -> np.ndarray:
    """The scene's traffic participants as ego-frame box corners (A, 4, 2) [m]."""
    a = scene.agents
    if not len(a):
        return np.zeros((0, 4, 2))
    pose = np.asarray(scene.ego_pose, float)
    xy = geo.to_frame(np.asarray(a.xy, float), pose)
    return geo.box_corners(
        xy, np.asarray(a.heading, float) - pose[2], np.asarray(a.length, float), np.asarray(a.width, float)
    )


def render_label(
    label: DoubleEdgeLabel,
    cfg: LabelConfig,
    images: Mapping[str, np.ndarray] | None = None,
    rig: CameraRig | None = None,
    *,
    panel: int = 300,
    ego_size: tuple[float, float] = (4.5, 1.9),
    agents: np.ndarray | None = None,
    caption: str = "",
) -> np.ndarray:
    """Cameras (the front one with the planned lane) above the four BEV panels: (H, W, 3) uint8 RGB.

    :param images: camera name -> (H, W, 3) uint8 RGB; none gives the panels alone
    :param rig: the cameras that took ``images``; without it no lane is drawn into them
    :param panel: pixels along the longer side of each panel's BEV range
    :param agents: ego-frame boxes (A, 4, 2) [m] for the occ panel (:func:`agent_boxes`)
    :param caption: a line of text under the picture
    """
    panels = [bev_panel(label, cfg, a, size=panel, ego_size=ego_size, agents=agents) for a in ATTRIBUTES]
    rows = [panels]
    width = panels[0].shape[1]
    if images:
        tiles = []
        for name, img in images.items():
            cam = _resize(img, width)
            if name == "front" and rig is not None and name in rig.names:
                cam = draw_planned_lane(cam, label, rig[name])
            tiles.append(_name(cam, name))
        rows.insert(0, tiles)
    body = tile(rows)
    full_width = body.shape[1]
    text = f"{caption}  speed limit {label.speed:.1f} m/s, signal {SIGNAL_NAMES[int(label.signal)]}".strip()
    foot = np.full((22, full_width, 3), 255, np.uint8)
    cv2.putText(foot, text, (6, 15), _FONT, 0.45, INK, 1, cv2.LINE_AA)
    parts = [body, foot] if len(rows) > 1 else [body, np.full((GAP, full_width, 3), 255, np.uint8), foot]
    return np.concatenate(parts, axis=0)


def render_frame(ds: LabelledDataset, i: int, *, panel: int = 300) -> np.ndarray:
    """The picture of frame ``i`` of a labelled dataset (Figures 3 and 5)."""
    frame = ds.frame(i)
    scene = ds.scene(i)
    key = ds.labels.episode_key(frame["episode_index"])
    ident = ", ".join(f"{k} {key[k]}" for k in ds.labels.key_fields if k in key)
    caption = f"episode {frame['episode_index']} ({ident}) frame {frame['frame_index']}:"
    return render_label(
        frame["label"],
        ds.config,
        frame["images"],
        ds.cameras,
        panel=panel,
        ego_size=tuple(float(v) for v in scene.ego_size),
        agents=agent_boxes(scene),
        caption=caption,
    )


def render_labelled_frame(
    root: str | os.PathLike,
    episode_index: int,
    frame_index: int,
    *,
    raw: str | os.PathLike | None = None,
    panel: int = 300,
) -> np.ndarray:
    """The picture of one frame of the labelled dataset at ``root`` (what ``php view`` draws for one).

    :raises DatasetError: the labelled dataset or its raw dataset cannot be read
    :raises KeyError, IndexError: no such episode or frame
    """
    with LabelledDataset(root, raw) as ds:
        return render_frame(ds, ds.index(episode_index, frame_index), panel=panel)
