"""Things standing on the ground, as flat-shaded quads: agents' boxes and traffic lights.

A frame's quads are built once in the world frame (:func:`scene_quads`), then each camera
culls them (back faces, frustum, distance), clips the ones crossing its near plane in
camera space, and paints them far to near (:func:`draw_quads`). Quads belong to groups
(one agent, one traffic light); groups are sorted by distance and a group's quads by
their ``order`` (a car's body before its cabin, a light's housing before its lamps).
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import cv2
import numpy as np

from php_cli.sensors.camera import CameraConfig, camera_from_world, ego_from_world
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.background import haze, headlight
from php_cli.sensors.ground import ONE, SHIFT
from php_cli.sensors.weather import Weather
from php_cli.world.scene import AGENT_PEDESTRIAN, AGENT_VEHICLE, SIGNAL_GREEN, SIGNAL_RED, SIGNAL_YELLOW, SceneState

# Corner indices of a box's faces: base corners 0-3 (front-left, rear-left, rear-right,
# front-right), top corners 4-7 above them.
FACES = np.array([[4, 5, 6, 7], [0, 3, 2, 1], [0, 3, 7, 4], [1, 5, 6, 2], [0, 4, 5, 1], [3, 2, 6, 7]])
FRONT, REAR = 2, 3

GLASS = np.array([38.0, 46.0, 56.0])
POLE = np.array([96.0, 98.0, 100.0])
HOUSING = np.array([32.0, 34.0, 30.0])
LAMPS = {SIGNAL_RED: (0, (255.0, 40.0, 30.0)), SIGNAL_YELLOW: (1, (255.0, 190.0, 20.0)),
         SIGNAL_GREEN: (2, (40.0, 255.0, 110.0))}  # fmt: skip
LIGHT_POLE_HEIGHT = 3.0  # the lamp housing spans 3.0-4.0 m above the ground [m]


@dataclass
class Quads:
    """Flat quads in the world frame, lit but not yet fogged."""

    points: np.ndarray  # (M, 4, 3) [m]
    normal: np.ndarray  # (M, 3) outward unit normal
    colour: np.ndarray  # (M, 3) RGB after lighting
    emissive: np.ndarray  # (M,) bool, lamps that glow at night
    group: np.ndarray  # (M,) int, index into ``centre``
    order: np.ndarray  # (M,) int, painting order within a group
    centre: np.ndarray  # (G, 3) group centres [m]

    def __len__(self) -> int:
        return len(self.points)


class _Builder:
    """Collects boxes and flat lamps, then turns them into quads and lights them all at once."""

    def __init__(self) -> None:
        self.box_parts: list[tuple] = []
        self.flat_parts: list[tuple] = []
        self.centres: list[np.ndarray] = []

    def group(self, centres: np.ndarray) -> np.ndarray:
        first = sum(len(c) for c in self.centres)
        self.centres.append(np.asarray(centres, dtype=float).reshape(-1, 3))
        return first + np.arange(len(self.centres[-1]))

    def boxes(self, xy, heading, length, width, z0, z1, albedo, group, order) -> None:
        """Boxes standing on their base; ``albedo`` (B, 3), everything else (B,) or scalars."""
        n = len(xy)
        cols = [np.broadcast_to(np.asarray(v, float), (n,)) for v in (heading, length, width, z0, z1, group, order)]
        self.box_parts.append((np.asarray(xy, float).reshape(n, 2), np.stack(cols, axis=1),
                               np.broadcast_to(np.asarray(albedo, float), (n, 3))))  # fmt: skip

    def flats(self, points, normal, albedo, emissive, group, order) -> None:
        n = len(points)
        self.flat_parts.append((np.asarray(points, float), np.asarray(normal, float),
                                np.broadcast_to(np.asarray(albedo, float), (n, 3)),
                                np.broadcast_to(emissive, (n,)), np.broadcast_to(group, (n,)),
                                np.broadcast_to(order, (n,))))  # fmt: skip

    def _box_quads(self) -> tuple:
        xy = np.concatenate([p[0] for p in self.box_parts])
        heading, length, width, z0, z1, group, order = np.concatenate([p[1] for p in self.box_parts]).T
        albedo = np.concatenate([p[2] for p in self.box_parts])
        n = len(xy)
        c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
        lx = length[:, None] / 2 * np.array([1.0, -1.0, -1.0, 1.0])
        ly = width[:, None] / 2 * np.array([1.0, 1.0, -1.0, -1.0])
        corners = np.empty((n, 8, 3))
        corners[:, :4, 0] = corners[:, 4:, 0] = xy[:, :1] + c * lx - s * ly
        corners[:, :4, 1] = corners[:, 4:, 1] = xy[:, 1:] + s * lx + c * ly
        corners[:, :4, 2], corners[:, 4:, 2] = z0[:, None], z1[:, None]
        normal = np.zeros((n, 6, 3))
        normal[:, 0, 2], normal[:, 1, 2] = 1.0, -1.0
        c, s = c[:, 0], s[:, 0]
        normal[:, 2, 0], normal[:, 2, 1] = c, s
        normal[:, 3, 0], normal[:, 3, 1] = -c, -s
        normal[:, 4, 0], normal[:, 4, 1] = -s, c
        normal[:, 5, 0], normal[:, 5, 1] = s, -c
        six = lambda v: np.repeat(v, 6, axis=0)  # noqa: E731
        return (corners[:, FACES].reshape(-1, 4, 3), normal.reshape(-1, 3), six(albedo), np.zeros(6 * n, bool),
                six(group.astype(np.int64)), six(order.astype(np.int64)))  # fmt: skip

    def build(self, weather: Weather, ego_pose: np.ndarray) -> Quads:
        parts = ([self._box_quads()] if self.box_parts else []) + self.flat_parts
        if not parts:
            z = np.zeros(0, np.int64)
            return Quads(np.zeros((0, 4, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, bool), z, z,
                         np.zeros((0, 3)))  # fmt: skip
        pts, normal, albedo, emissive, group, order = (np.concatenate(p) for p in zip(*parts, strict=True))
        sun = weather.sun_direction()
        light = np.asarray(weather.ambient)[None] * (0.75 + 0.25 * normal[:, 2:3])  # sky light mostly from above
        light = light + np.asarray(weather.sun)[None] * np.maximum(normal @ sun, 0.0)[:, None]
        if weather.night:
            to_ego = ego_from_world(ego_pose)
            ego_xy = pts.mean(axis=1) @ to_ego[:3, :3].T + to_ego[:3, 3]
            facing = np.maximum(-(normal[:, :2] @ np.array([np.cos(ego_pose[2]), np.sin(ego_pose[2])])), 0.0)
            light = light + 1.6 * headlight(ego_xy[:, :2], weather) * (0.3 + 0.7 * facing)[:, None]
        colour = albedo * light
        lamp = emissive & weather.night
        colour[lamp] = albedo[lamp]
        return Quads(pts, normal, np.clip(colour, 0, 255), lamp, group.astype(np.int64), order.astype(np.int64),
                     np.concatenate(self.centres))  # fmt: skip


def agent_colours(kind: np.ndarray) -> np.ndarray:
    """Distinct albedos (A, 3) per agent, from its index and kind (golden-ratio hues)."""
    idx = np.arange(len(kind))
    out = np.empty((len(kind), 3))
    for i, k in zip(idx, kind, strict=True):
        hue = (0.13 + 0.618034 * i) % 1.0
        if k == AGENT_VEHICLE:
            rgb = colorsys.hsv_to_rgb(hue, 0.35 + 0.4 * ((i * 7) % 3) / 2, 0.55 + 0.4 * ((i * 5) % 4) / 3)
        elif k == AGENT_PEDESTRIAN:
            rgb = colorsys.hsv_to_rgb(hue, 0.7, 0.8)
        else:  # obstacles: traffic-cone orange to warning yellow
            rgb = colorsys.hsv_to_rgb(0.05 + 0.08 * ((i * 3) % 4) / 3, 0.85, 0.95)
        out[i] = rgb
    return out * 255.0


def scene_quads(scene: SceneState, weather: Weather, config: RenderConfig) -> Quads:
    """All agents and traffic lights within ``config.max_distance`` of the ego as lit quads."""
    b = _Builder()
    ego = np.asarray(scene.ego_pose, dtype=float)
    agents = scene.agents
    if len(agents):
        keep = np.hypot(*(agents.xy - ego[:2]).T) < config.max_distance
        idx = np.flatnonzero(keep)
        kind = agents.kind[idx]
        xy, h = agents.xy[idx].astype(float), agents.heading[idx].astype(float)
        ln, wd, ht = (getattr(agents, f)[idx].astype(float) for f in ("length", "width", "height"))
        albedo = agent_colours(agents.kind)[idx]
        groups = b.group(np.column_stack([xy, ht / 2]))
        _vehicles(b, kind == AGENT_VEHICLE, xy, h, ln, wd, ht, albedo, groups)
        _pedestrians(b, kind == AGENT_PEDESTRIAN, xy, h, ln, wd, ht, albedo, groups)
        other = (kind != AGENT_VEHICLE) & (kind != AGENT_PEDESTRIAN)
        b.boxes(xy[other], h[other], ln[other], wd[other], 0.0, ht[other], albedo[other], groups[other], 0)
    if len(scene.lights):
        _lights(b, scene, ego, config)
    return b.build(weather, ego)


def _vehicles(b: _Builder, sel, xy, h, ln, wd, ht, albedo, groups) -> None:
    if not sel.any():
        return
    xy, h, ln, wd, ht, albedo, groups = xy[sel], h[sel], ln[sel], wd[sel], ht[sel], albedo[sel], groups[sel]
    fwd = np.stack([np.cos(h), np.sin(h)], -1)
    left = np.stack([-np.sin(h), np.cos(h)], -1)
    truck = ln > 6.5
    body_top = np.where(truck, ht, 0.6 * ht)
    b.boxes(xy, h, ln, wd, 0.0, body_top, albedo, groups, 0)
    car = ~truck
    if car.any():  # cabin: shorter, set back, glass tinted by the body colour
        cabin_xy = xy[car] - 0.06 * ln[car, None] * fwd[car]
        glass = 0.3 * albedo[car] + 0.7 * GLASS
        b.boxes(cabin_xy, h[car], 0.55 * ln[car], 0.9 * wd[car], body_top[car], ht[car], glass, groups[car], 1)
    # Head and tail lamps: flat quads just outside the front and rear faces.
    lamp_z0, lamp_z1 = 0.3 * np.minimum(ht, 1.6), 0.42 * np.minimum(ht, 1.6)
    quads, normals, colours, grp = [], [], [], []
    for end, colour in ((1.0, (240.0, 238.0, 220.0)), (-1.0, (200.0, 20.0, 18.0))):
        centre = xy + end * (ln / 2 + 0.02)[:, None] * fwd
        for side in (-1.0, 1.0):
            y0, y1 = side * (wd / 2 - 0.12), side * (wd / 2 - 0.42)
            p0, p1 = centre + y0[:, None] * left, centre + y1[:, None] * left
            quad = np.stack([np.column_stack([p0, lamp_z0]), np.column_stack([p1, lamp_z0]),
                             np.column_stack([p1, lamp_z1]), np.column_stack([p0, lamp_z1])], axis=1)  # fmt: skip
            quads.append(quad)
            normals.append(np.column_stack([end * fwd, np.zeros(len(xy))]))
            colours.append(np.broadcast_to(colour, (len(xy), 3)))
            grp.append(groups)
    b.flats(np.concatenate(quads), np.concatenate(normals), np.concatenate(colours), True, np.concatenate(grp), 2)


def _pedestrians(b: _Builder, sel, xy, h, ln, wd, ht, albedo, groups) -> None:
    if not sel.any():
        return
    xy, h, ln, wd, ht, albedo, groups = xy[sel], h[sel], ln[sel], wd[sel], ht[sel], albedo[sel], groups[sel]
    legs = np.broadcast_to([50.0, 52.0, 70.0], albedo.shape)
    skin = np.broadcast_to([205.0, 160.0, 130.0], albedo.shape)
    b.boxes(xy, h, 0.7 * ln, 0.8 * wd, 0.0, 0.47 * ht, legs, groups, 0)
    b.boxes(xy, h, ln, wd, 0.47 * ht, 0.86 * ht, albedo, groups, 1)
    b.boxes(xy, h, 0.45 * ln, 0.45 * wd, 0.86 * ht, ht, skin, groups, 2)


def _lights(b: _Builder, scene: SceneState, ego: np.ndarray, config: RenderConfig) -> None:
    """A pole right of each stop line and a lamp housing facing the approaching traffic."""
    lights = scene.lights
    h = lights.heading.astype(float)
    fwd = np.stack([np.cos(h), np.sin(h)], -1)
    right = np.stack([np.sin(h), -np.cos(h)], -1)
    base = lights.xy.astype(float) + (lights.width[:, None] / 2 + 0.8) * right
    keep = np.hypot(*(base - ego[:2]).T) < config.max_distance
    if not keep.any():
        return
    base, h, fwd, right, state = base[keep], h[keep], fwd[keep], right[keep], lights.state[keep]
    n = len(base)
    top = LIGHT_POLE_HEIGHT + 1.0
    groups = b.group(np.column_stack([base, np.full(n, top / 2)]))
    b.boxes(base, h, 0.14, 0.14, 0.0, LIGHT_POLE_HEIGHT, np.broadcast_to(POLE, (n, 3)), groups, 0)
    b.boxes(base, h, 0.32, 0.42, LIGHT_POLE_HEIGHT, top, np.broadcast_to(HOUSING, (n, 3)), groups, 1)
    # Three lamps (red top, yellow, green bottom) on the face towards the traffic, just proud of it.
    face = base - (0.16 + 0.02) * fwd
    quads, colours, emissive = [], [], []
    for signal, (slot, lit) in LAMPS.items():
        zc = top - 0.18 - 0.32 * slot
        on = state == signal
        p0, p1 = face - 0.13 * right, face + 0.13 * right
        quads.append(np.stack([np.column_stack([p0, np.full(n, zc - 0.13)]), np.column_stack([p1, np.full(n, zc - 0.13)]),
                               np.column_stack([p1, np.full(n, zc + 0.13)]), np.column_stack([p0, np.full(n, zc + 0.13)])],
                              axis=1))  # fmt: skip
        colours.append(np.where(on[:, None], np.asarray(lit) * 1.6, 0.22 * np.asarray(lit) + 10.0))
        emissive.append(on)
    normal = np.tile(np.column_stack([-fwd, np.zeros(n)]), (3, 1))
    b.flats(np.concatenate(quads), normal, np.concatenate(colours), np.concatenate(emissive), np.tile(groups, 3), 2)


def _clip_near(poly: np.ndarray, near: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of a camera-space polygon (K, 3) with z >= near."""
    out = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        ina, inb = a[2] >= near, b[2] >= near
        if ina:
            out.append(a)
        if ina != inb:
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out)


def draw_quads(image: np.ndarray, quads: Quads, ego_pose: np.ndarray, cam: CameraConfig, weather: Weather,
               config: RenderConfig) -> None:  # fmt: skip
    """Paint the quads ``cam`` sees onto its image, far to near, clipped at the near plane."""
    if not len(quads):
        return
    m = camera_from_world(ego_pose, cam)
    cam_pos = np.linalg.inv(m)[:3, 3]
    pts = quads.points
    facing = np.einsum("ij,ij->i", quads.normal, cam_pos - pts[:, 0]) > 1e-6
    pc = pts @ m[:3, :3].T + m[:3, 3]  # (M, 4, 3) camera frame
    x, y, z = pc[..., 0], pc[..., 1], pc[..., 2]
    f, hw, hh = cam.focal, cam.width / 2 + 1, cam.height / 2 + 1
    outside = (
        (z < config.near).all(1)
        | (f * x > hw * z).all(1)
        | (f * x < -hw * z).all(1)
        | (f * y > hh * z).all(1)
        | (f * y < -hh * z).all(1)
    )
    vis = np.flatnonzero(facing & ~outside)
    if not len(vis):
        return
    gdist = np.linalg.norm(quads.centre - cam_pos, axis=1)
    vis = vis[np.lexsort((quads.order[vis], -gdist[quads.group[vis]]))]
    # Fog by each quad's own distance; lamps shine through it more.
    dist = np.linalg.norm(pc[vis].mean(axis=1), axis=1)
    fog = haze(dist, weather, config) * np.where(quads.emissive[vis], 0.5, 1.0)
    colour = quads.colour[vis] * (1 - fog[:, None]) + fog[:, None] * np.asarray(weather.fog_colour)
    k = cam.intrinsics()
    inside = (z[vis] >= config.near).all(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([k[0, 0] * x[vis] / z[vis] + k[0, 2], k[1, 1] * y[vis] / z[vis] + k[1, 2]], axis=-1)
    fixed = np.round(np.clip(np.nan_to_num(uv), -1e6, 1e6) * ONE).astype(np.int32)
    aa = cv2.LINE_AA if config.antialias else cv2.LINE_8
    glow = weather.night and quads.emissive[vis].any()
    if glow:
        halo = np.zeros_like(image)
    for j, (q, col) in enumerate(zip(vis, colour.tolist(), strict=True)):
        if inside[j]:
            poly = fixed[j]
        else:
            clipped = _clip_near(pc[q], config.near)
            if len(clipped) < 3:
                continue
            proj = clipped @ k.T
            poly = np.round(np.clip(proj[:, :2] / proj[:, 2:], -1e6, 1e6) * ONE).astype(np.int32)
        cv2.fillConvexPoly(image, poly, col, aa, SHIFT)
        if glow and quads.emissive[q]:
            c = poly.mean(axis=0) / ONE
            r = max(2.0, 2.2 * float(np.ptp(poly[:, 0])) / ONE)
            cv2.circle(halo, (int(c[0]), int(c[1])), int(r), [0.35 * v for v in col], -1, cv2.LINE_AA)
            cv2.circle(halo, (int(c[0]), int(c[1])), int(r * 0.6), [0.35 * v for v in col], -1, cv2.LINE_AA)
    if glow:
        cv2.add(image, halo, dst=image)
