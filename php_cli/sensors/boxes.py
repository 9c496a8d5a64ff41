"""Things standing on the ground, as flat-shaded quads: agents and traffic lights.

Every agent and light is a small set of boxes in its own frame, from a per-kind
template (a car: body, cabin and four lamps; a pedestrian: legs, torso, head; a light:
pole, housing and three lamps); lamps are boxes of zero depth that keep one face. A
frame's quads are built once in the world frame (:func:`scene_quads`); the cameras then
cull them (back faces, frustum) and order them far to near, all at once
(:func:`project_quads`): groups (one agent, one light) by distance, a group's quads by
their template ``order``. Each camera paints its list, clipping the quads that cross its
near plane in camera space (:func:`paint_quads`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from php_cli.sensors.background import haze, headlight
from php_cli.sensors.camera import CameraConfig, camera_matrix, ego_from_world
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.ground import ONE, SHIFT
from php_cli.sensors.weather import Weather
from php_cli.world.scene import AGENT_PEDESTRIAN, AGENT_VEHICLE, SIGNAL_GREEN, SIGNAL_RED, SIGNAL_YELLOW, SceneState

# A box's corners: base 0-3 (front-left, rear-left, rear-right, front-right), top 4-7 above.
# Faces: top, bottom, front, rear, left, right.
FACES = np.array([[4, 5, 6, 7], [0, 3, 2, 1], [0, 3, 7, 4], [1, 5, 6, 2], [0, 4, 5, 1], [3, 2, 6, 7]])
ALL, FRONT_ONLY, REAR_ONLY = 0b111111, 0b000100, 0b001000
FAR_HEAD_RANGE = 60.0  # a junction's opposite stop line is at most this far ahead of an approach's [m]
LIGHT_POLE_HEIGHT = 3.0  # the lamp housing spans 3.0-4.0 m above the ground [m]
TRUCK_LENGTH = 6.5  # vehicles longer than this get no separate cabin [m]


@dataclass(frozen=True)
class Template:
    """Boxes in a parent's frame, each value ``a + b * parent_dimension`` (dx, length along its
    length L, dy, width along its width W, z0, z1 along its height H); colours mix the parent's
    albedo (weight ``mix``) with a fixed one."""

    dx: np.ndarray  # (K, 2)
    dy: np.ndarray
    length: np.ndarray
    width: np.ndarray
    z0: np.ndarray
    z1: np.ndarray
    mix: np.ndarray  # (K,)
    colour: np.ndarray  # (K, 3)
    emissive: np.ndarray  # (K,) bool: glows at night
    order: np.ndarray  # (K,) int
    faces: np.ndarray  # (K,) int bit mask of FACES kept

    @staticmethod
    def of(rows: list[tuple]) -> Template:
        """From rows ``(dx, dy, length, width, z0, z1, mix, colour, emissive, order, faces)``."""
        cols = list(zip(*rows, strict=True))
        pair = lambda i: np.array([v if isinstance(v, tuple) else (v, 0.0) for v in cols[i]], float)  # noqa: E731
        return Template(pair(0), pair(1), pair(2), pair(3), pair(4), pair(5), np.array(cols[6], float),
                        np.array(cols[7], float), np.array(cols[8], bool), np.array(cols[9]), np.array(cols[10]))  # fmt: skip


HEAD, TAIL, GLASS = (240.0, 238.0, 220.0), (200.0, 20.0, 18.0), (38.0, 46.0, 56.0)
_LAMPS = [  # head and tail lamps just proud of the front and rear faces, 0.3-0.42 of the height up
    ((e * 0.02, e * 0.5), (-0.27 * s, 0.5 * s), 0.0, 0.3, (0.0, 0.3), (0.0, 0.42), 0.0, c, True, 2, f)
    for e, c, f in ((1.0, HEAD, FRONT_ONLY), (-1.0, TAIL, REAR_ONLY))
    for s in (-1.0, 1.0)
]
CAR = Template.of(
    [
        (0.0, 0.0, (0.0, 1.0), (0.0, 1.0), 0.0, (0.0, 0.6), 1.0, (0, 0, 0), False, 0, ALL),
        ((0.0, -0.06), 0.0, (0.0, 0.55), (0.0, 0.9), (0.0, 0.6), (0.0, 1.0), 0.3, GLASS, False, 1, ALL),
        *_LAMPS,
    ]
)
TRUCK = Template.of([(0.0, 0.0, (0.0, 1.0), (0.0, 1.0), 0.0, (0.0, 1.0), 1.0, (0, 0, 0), False, 0, ALL), *_LAMPS])
PEDESTRIAN = Template.of(
    [
        (0.0, 0.0, (0.0, 0.7), (0.0, 0.8), 0.0, (0.0, 0.47), 0.0, (50, 52, 70), False, 0, ALL),
        (0.0, 0.0, (0.0, 1.0), (0.0, 1.0), (0.0, 0.47), (0.0, 0.86), 1.0, (0, 0, 0), False, 1, ALL),
        (0.0, 0.0, (0.0, 0.45), (0.0, 0.45), (0.0, 0.86), (0.0, 1.0), 0.0, (205, 160, 130), False, 2, ALL),
    ]
)
OBSTACLE = Template.of([(0.0, 0.0, (0.0, 1.0), (0.0, 1.0), 0.0, (0.0, 1.0), 1.0, (0, 0, 0), False, 0, ALL)])
_TOP = LIGHT_POLE_HEIGHT + 1.0
# A light's frame: x along the approach's driving direction, its lamps face the oncoming traffic (-x).
# Lamp colour: the lit colour when on; ``mix`` 1 takes the per-light colour (dark or lit) instead.
LIGHT = Template.of(
    [
        (0.0, 0.0, 0.14, 0.14, 0.0, LIGHT_POLE_HEIGHT, 0.0, (96, 98, 100), False, 0, ALL),
        (0.0, 0.0, 0.32, 0.42, LIGHT_POLE_HEIGHT, _TOP, 0.0, (32, 34, 30), False, 1, ALL),
        *[
            (-0.18, 0.0, 0.0, 0.26, _TOP - 0.31 - 0.32 * k, _TOP - 0.05 - 0.32 * k, 1.0, (0, 0, 0), True, 2, REAR_ONLY)
            for k in range(3)
        ],  # fmt: skip
    ]
)


def _stack(templates: list[Template]) -> Template:
    """Templates padded to the same number of boxes (padding keeps no face) and stacked: (T, K, ...)."""
    k = max(len(t.mix) for t in templates)

    def pad(v: np.ndarray) -> np.ndarray:
        return np.concatenate([v, np.zeros((k - len(v), *v.shape[1:]), v.dtype)])

    return Template(*(np.stack([pad(getattr(t, f)) for t in templates]) for f in Template.__dataclass_fields__))


AGENT_TEMPLATES = _stack([CAR, TRUCK, PEDESTRIAN, OBSTACLE])  # 0 car, 1 truck, 2 pedestrian, 3 obstacle
LAMP_COLOURS = {
    SIGNAL_RED: (255.0, 40.0, 30.0),
    SIGNAL_YELLOW: (255.0, 190.0, 20.0),
    SIGNAL_GREEN: (40.0, 255.0, 110.0),
}


@dataclass
class Quads:
    """Flat quads in the world frame, lit but not yet fogged."""

    points: np.ndarray  # (M, 4, 3) [m]
    normal: np.ndarray  # (M, 3) outward unit normal
    colour: np.ndarray  # (M, 3) RGB after lighting
    emissive: np.ndarray  # (M,) bool, lamps glowing (at night)
    group: np.ndarray  # (M,) int, index into ``centre``
    order: np.ndarray  # (M,) int, painting order within a group
    centre: np.ndarray  # (G, 3) group centres [m]
    radius: np.ndarray  # (G,) radius of a sphere about the centre holding the group [m]

    def __len__(self) -> int:
        return len(self.points)


def agent_colours(kind: np.ndarray) -> np.ndarray:
    """Distinct albedos (A, 3) per agent, from its index and kind (golden-ratio hues)."""
    i = np.arange(len(kind))
    hue = (0.13 + 0.618034 * i) % 1.0
    sat = np.where(kind == AGENT_VEHICLE, 0.35 + 0.2 * ((i * 7) % 3), 0.7)
    val = np.where(kind == AGENT_VEHICLE, 0.55 + 0.4 * ((i * 5) % 4) / 3, 0.8)
    obstacle = (kind != AGENT_VEHICLE) & (kind != AGENT_PEDESTRIAN)  # cone orange to warning yellow
    hue = np.where(obstacle, 0.05 + 0.08 * ((i * 3) % 4) / 3, hue)
    sat, val = np.where(obstacle, 0.85, sat), np.where(obstacle, 0.95, val)
    hsv = np.stack([hue * 360.0, sat, val], axis=-1).astype(np.float32)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0].astype(float) * 255.0


def _expand(t: Template, which: np.ndarray | None, xy, heading, length, width, height, albedo, group) -> tuple:
    """Boxes (centre xy, heading, length, width, z0, z1, colour, emissive, order, faces, group) of
    every parent, parent-major: from template ``t`` (K boxes), or from the stacked templates
    ``t`` (T, K) with ``which`` (N,) picking one per parent."""
    if which is not None:
        t = Template(*(np.take(getattr(t, f), which, axis=0) for f in Template.__dataclass_fields__))
        per = lambda v: v  # noqa: E731  already (N, K, ...)
    else:
        per = lambda v: np.broadcast_to(v, (len(xy), *v.shape))  # noqa: E731
    k = t.mix.shape[-1]

    def lin(c: np.ndarray, d: np.ndarray) -> np.ndarray:
        c = per(c)
        return (c[..., 0] + c[..., 1] * d[:, None]).ravel()

    dx, dy = lin(t.dx, length), lin(t.dy, width)
    c, s = np.repeat(np.cos(heading), k), np.repeat(np.sin(heading), k)
    cxy = np.repeat(xy, k, axis=0) + np.stack([c * dx - s * dy, s * dx + c * dy], axis=-1)
    mix = per(t.mix)[..., None]
    colour = (mix * albedo[:, None, :] + (1 - mix) * per(t.colour)).reshape(-1, 3)
    return (cxy, np.repeat(heading, k), lin(t.length, length), lin(t.width, width), lin(t.z0, height),
            lin(t.z1, height), colour, per(t.emissive).ravel(), per(t.order).ravel(), per(t.faces).ravel(),
            np.repeat(group, k))  # fmt: skip


@lru_cache(maxsize=64)
def _agent_colours(kind: bytes) -> np.ndarray:
    return agent_colours(np.frombuffer(kind, np.int8))


def _box_quads(xy, heading, length, width, z0, z1, faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kept faces of boxes as quads (M, 4, 3), their normals (M, 3) and box indices (M,)."""
    n = len(xy)
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    lx = length[:, None] * np.array([0.5, -0.5, -0.5, 0.5])
    ly = width[:, None] * np.array([0.5, 0.5, -0.5, -0.5])
    corners = np.empty((n, 8, 3))
    corners[:, :4, 0] = corners[:, 4:, 0] = xy[:, :1] + c * lx - s * ly
    corners[:, :4, 1] = corners[:, 4:, 1] = xy[:, 1:] + s * lx + c * ly
    corners[:, :4, 2], corners[:, 4:, 2] = z0[:, None], z1[:, None]
    c, s = c[:, 0], s[:, 0]
    normal = np.zeros((n, 6, 3))
    normal[:, 0, 2], normal[:, 1, 2] = 1.0, -1.0
    normal[:, 2, 0], normal[:, 2, 1], normal[:, 3, 0], normal[:, 3, 1] = c, s, -c, -s
    normal[:, 4, 0], normal[:, 4, 1], normal[:, 5, 0], normal[:, 5, 1] = -s, c, s, -c
    kept = ((faces[:, None] >> np.arange(6)) & 1).astype(bool).ravel()
    quads = np.take(corners, FACES, axis=1).reshape(-1, 4, 3)
    return (np.compress(kept, quads, axis=0), np.compress(kept, normal.reshape(-1, 3), axis=0),
            np.compress(kept, np.repeat(np.arange(n), 6)))  # fmt: skip


def scene_quads(scene: SceneState, weather: Weather, config: RenderConfig) -> Quads:
    """All agents and traffic lights within ``config.max_distance`` of the ego as lit quads."""
    ego = np.asarray(scene.ego_pose, dtype=float)
    parts = []
    agents = scene.agents
    if len(agents):
        rel = agents.xy - ego[:2]
        idx = np.flatnonzero(rel[:, 0] ** 2 + rel[:, 1] ** 2 < config.max_distance**2)
        if len(idx):
            parts.append(_agent_quads(agents, idx))
    if len(scene.lights):
        part = _light_quads(scene.lights, ego, config.max_distance)
        if part is not None:
            parts.append(part)
    if not parts:
        z = np.zeros(0, np.int64)
        return Quads(np.zeros((0, 4, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, bool), z, z, np.zeros((0, 3)),
                     np.zeros(0))  # fmt: skip
    first = np.cumsum([0] + [len(p[5]) for p in parts[:-1]])  # renumber each part's groups after the previous
    pts, normal, albedo, emissive, group, centre, radius, order = (
        np.concatenate(v) for v in zip(*[(*p[:4], p[4] + f, *p[5:]) for p, f in zip(parts, first, strict=True)],
                                       strict=True)
    )  # fmt: skip
    return Quads(pts, normal, _light(pts, normal, albedo, emissive, weather, ego), emissive & weather.night, group,
                 order, centre, radius)  # fmt: skip


def _agent_quads(agents, idx: np.ndarray) -> tuple:
    """(points, normal, albedo, emissive, group, centre, radius, order) of the agents ``idx``."""
    take = lambda v: np.take(v, idx, axis=0).astype(float)  # noqa: E731
    kind = np.take(agents.kind, idx)
    xy, h, ln, wd, ht = (take(v) for v in (agents.xy, agents.heading, agents.length, agents.width, agents.height))
    albedo = np.take(_agent_colours(np.ascontiguousarray(agents.kind, np.int8).tobytes()), idx, axis=0)
    template = np.select([(kind == AGENT_VEHICLE) & (ln <= TRUCK_LENGTH), kind == AGENT_VEHICLE,
                          kind == AGENT_PEDESTRIAN], [0, 1, 2], 3)  # fmt: skip
    boxes = _expand(AGENT_TEMPLATES, template, xy, h, ln, wd, ht, albedo, np.arange(len(idx)))
    pts, normal, box = _box_quads(*boxes[:6], boxes[9])
    centre = np.column_stack([xy, ht / 2])
    radius = np.sqrt((ln / 2 + 0.05) ** 2 + (wd / 2) ** 2 + (ht / 2) ** 2)  # a box about its centre, lamps proud
    return (pts, normal, np.take(boxes[6], box, axis=0), np.take(boxes[7], box), np.take(boxes[10], box), centre,
            radius, np.take(boxes[8], box))  # fmt: skip


_LIGHT_GEOMETRY: dict[bytes, tuple] = {}  # light set geometry -> its quads, all but the lamp colours


def light_heads(lights) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the signal heads stand: (K, 2) pole foot [m], (K,) facing heading [rad], (K,) index of their light.

    Every approach has a head right of its stop line and, where the junction has an
    opposite approach, a second one on the far side, right of the exit lanes (a far-side
    signal, as many countries put up): once a car stands at the line, the near head is
    beside it, out of every camera's view, and the far head is what it reads.
    """
    h = lights.heading.astype(float)
    fwd = np.stack([np.cos(h), np.sin(h)], axis=-1)
    right = np.stack([np.sin(h), -np.cos(h)], axis=-1)
    xy = lights.xy.astype(float)
    side = (lights.width.astype(float)[:, None] / 2 + 0.8) * right
    # The opposite approach of light i: facing the other way, ahead of it, on the same road.
    rel = xy[None, :, :] - xy[:, None, :]  # (i, j, 2)
    ahead = np.einsum("ijk,ik->ij", rel, fwd)
    across = np.abs(np.einsum("ijk,ik->ij", rel, -right))
    opposite = (fwd @ fwd.T < -0.9) & (ahead > 3.0) & (ahead < FAR_HEAD_RANGE) & (across < lights.width[:, None] + 6.0)
    far = np.where(opposite, ahead, np.inf).min(1)
    has_far = np.isfinite(far)
    far_base = xy[has_far] + far[has_far, None] * fwd[has_far] + side[has_far]
    base = np.concatenate([xy + side, far_base])
    return base, np.concatenate([h, h[has_far]]), np.concatenate([np.arange(len(h)), np.flatnonzero(has_far)])


def _light_quads(lights, ego: np.ndarray, max_distance: float) -> tuple | None:
    """The traffic lights within ``max_distance`` as quads, lamps coloured by their state."""
    base, h, owner = light_heads(lights)
    rel = base - ego[:2]
    sel = np.flatnonzero(rel[:, 0] ** 2 + rel[:, 1] ** 2 < max_distance**2)
    if not len(sel):
        return None
    base, h, owner = np.take(base, sel, axis=0), np.take(h, sel), np.take(owner, sel)
    key = base.tobytes() + h.tobytes()
    geometry = _LIGHT_GEOMETRY.get(key)
    if geometry is None:
        ones = np.ones(len(base))
        boxes = _expand(LIGHT, None, base, h, ones, ones, ones, np.zeros((len(base), 3)), np.arange(len(base)))
        pts, normal, box = _box_quads(*boxes[:6], boxes[9])
        slot = np.tile(np.arange(len(LIGHT.mix)), len(base))  # template row of each box
        geometry = (pts, normal, np.take(boxes[6], box, axis=0), np.take(boxes[10], box), np.take(slot, box),
                    np.take(boxes[8], box), np.column_stack([base, np.full(len(base), _TOP / 2)]))  # fmt: skip
        if len(_LIGHT_GEOMETRY) > 256:
            _LIGHT_GEOMETRY.clear()
        _LIGHT_GEOMETRY[key] = geometry
    pts, normal, albedo, group, slot, order, centre = geometry
    # Lamp rows 2, 3, 4 (red, yellow, green): the lit one bright, the others dark glass tinted by their colour.
    state = np.take(lights.state, owner)
    lamp = slot - 2
    signal = np.array([SIGNAL_RED, SIGNAL_YELLOW, SIGNAL_GREEN])[np.clip(lamp, 0, 2)]
    on = (lamp >= 0) & (np.take(state, group) == signal)
    rgb = np.array([LAMP_COLOURS[SIGNAL_RED], LAMP_COLOURS[SIGNAL_YELLOW], LAMP_COLOURS[SIGNAL_GREEN]])
    rgb = np.take(rgb, np.clip(lamp, 0, 2), axis=0)
    colour = albedo + np.where((lamp >= 0)[:, None], np.where(on[:, None], 1.6 * rgb, 0.22 * rgb + 10.0), 0.0)
    radius = np.full(len(centre), 2.1)  # the housing's top corners, 2 m above the centre
    return pts, normal, colour, on, group, centre, radius, order


def _light(pts, normal, albedo, emissive, weather: Weather, ego: np.ndarray) -> np.ndarray:
    """Lambertian shading: sky light (mostly from above), the sun, the ego's headlights at night."""
    light = np.asarray(weather.ambient)[None] * (0.75 + 0.25 * normal[:, 2:3])
    light = light + np.asarray(weather.sun)[None] * np.maximum(normal @ weather.sun_direction(), 0.0)[:, None]
    if weather.night:
        to_ego = ego_from_world(ego)
        ego_xy = pts.mean(axis=1) @ to_ego[:3, :3].T + to_ego[:3, 3]
        facing = np.maximum(-(normal[:, :2] @ np.array([np.cos(ego[2]), np.sin(ego[2])])), 0.0)
        light = light + 0.9 * headlight(ego_xy[:, :2], weather) * (0.3 + 0.7 * facing)[:, None]
    colour = albedo * light
    if weather.night:
        colour[emissive] = albedo[emissive]
    return np.clip(colour, 0, 255)


def _clip_near(poly: np.ndarray, near: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of a camera-space polygon (K, 3) with z >= near."""
    out = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        ina, inb = a[2] >= near, b[2] >= near
        if ina:
            out.append(a)
        if ina != inb:
            out.append(a + (near - a[2]) / (b[2] - a[2]) * (b - a))
    return np.array(out)


@lru_cache(maxsize=64)
def _frustum(cam: CameraConfig) -> np.ndarray:
    """Unit normals (4, 3) of the side planes through the camera centre, outward: ``n . p > 0`` is
    outside (right, left, bottom, top), a pixel beyond the image border."""
    f, hw, hh = cam.focal, cam.width / 2 + 1, cam.height / 2 + 1
    planes = np.array([[f, 0, -hw], [-f, 0, -hw], [0, f, -hh], [0, -f, -hh]])
    return planes / np.linalg.norm(planes, axis=1, keepdims=True)


@dataclass
class QuadDraws:
    """One camera's quads to paint, far to near."""

    fixed: np.ndarray  # (N, 4, 2) int32 corner pixels in fixed point (``SHIFT`` bits); for ``inside`` quads
    camera: np.ndarray  # (N, 4, 3) corners in the camera frame, to clip those crossing the near plane [m]
    inside: np.ndarray  # (N,) bool: wholly in front of the near plane
    colour: np.ndarray  # (N, 3) RGB, fogged
    emissive: np.ndarray  # (N,) bool


@dataclass(frozen=True)
class _RigArrays:
    """A camera tuple's constants stacked for :func:`project_quads`."""

    extrinsics: np.ndarray  # (C, 4, 4) ego -> camera
    planes: np.ndarray  # (C, 4, 3) frustum side planes (see _frustum)
    focal: np.ndarray  # (C,) [px]
    principal: np.ndarray  # (C, 2) principal point [px]


@lru_cache(maxsize=16)
def _rig_arrays(cams: tuple[CameraConfig, ...]) -> _RigArrays:
    return _RigArrays(np.stack([cam.extrinsics() for cam in cams]), np.stack([_frustum(cam) for cam in cams]),
                      np.array([cam.focal for cam in cams]), np.stack([camera_matrix(cam)[:2, 2] for cam in cams]))  # fmt: skip


def project_quads(quads: Quads, ego_pose: np.ndarray, cams: tuple[CameraConfig, ...], weather: Weather,
                  config: RenderConfig) -> list[QuadDraws | None]:  # fmt: skip
    """What each camera paints of the quads, far to near (None: nothing), all cameras at once.

    Groups whose bounding sphere lies outside a view frustum go first, then back faces;
    quads smaller than half a pixel are skipped, lamps aside, as are the quads wholly
    outside the view after projection (OpenCV clips them for free). Every camera's
    arithmetic runs in the same numpy calls: per-call overhead, not arithmetic, is what
    a few hundred quads cost.
    """
    n_cams = len(cams)
    if not len(quads):
        return [None] * n_cams
    rig = _rig_arrays(cams)
    m = rig.extrinsics @ ego_from_world(ego_pose)  # (C, 4, 4) world -> each camera
    rot, trans = m[:, :3, :3], m[:, :3, 3]  # (C, 3, 3), (C, 3)
    cam_pos = -np.einsum("cji,cj->ci", rot, trans)  # -R^T t: each camera's centre in the world [m]
    planes = rig.planes
    gc = np.einsum("gk,cjk->cgj", quads.centre, rot) + trans[:, None, :]  # group centres, camera frames
    out = (np.einsum("cgj,cpj->cgp", gc, planes) > quads.radius[None, :, None]).any(axis=2)
    out |= gc[..., 2] < config.near - quads.radius
    first = quads.points[:, 0]
    facing = np.einsum("mj,cmj->cm", quads.normal, cam_pos[:, None, :] - first[None]) > 1e-6
    ci, mi = np.nonzero(facing & ~np.take(out, quads.group, axis=1))  # candidates, camera-major
    if not len(ci):
        return [None] * n_cams
    pc = np.einsum("nkj,nij->nki", np.take(quads.points, mi, axis=0), np.take(rot, ci, axis=0))
    pc += np.take(trans, ci, axis=0)[:, None, :]  # (N, 4, 3) camera frame
    z = pc[..., 2]
    inside = z.min(axis=1) >= config.near
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = pc[..., :2] / np.where(inside[:, None], z, 1.0)[..., None] * np.take(rig.focal, ci)[:, None, None]
    uv += np.take(rig.principal, ci, axis=0)[:, None, :]
    # Shoelace area [px^2]; quads crossing the near plane always count as large.
    u, v = uv[..., 0], uv[..., 1]
    area = 0.5 * np.abs((u[:, 0] - u[:, 2]) * (v[:, 1] - v[:, 3]) - (u[:, 1] - u[:, 3]) * (v[:, 0] - v[:, 2]))
    emissive = np.take(quads.emissive, mi)
    keep = np.flatnonzero((area >= 0.5) | ~inside | emissive)
    ci, mi, pc, uv, inside, emissive = (np.take(a, keep, axis=0) for a in (ci, mi, pc, uv, inside, emissive))
    gap = quads.centre[None] - cam_pos[:, None, :]
    gdist = np.einsum("cgj,cgj->cg", gap, gap)  # squared distance of each group from each camera
    # Per camera, far to near, and each group's quads in template order.
    order = np.lexsort((np.take(quads.order, mi), -gdist[ci, np.take(quads.group, mi)], ci))
    ci, mi, pc, uv, inside, emissive = (np.take(a, order, axis=0) for a in (ci, mi, pc, uv, inside, emissive))
    # Fog by each quad's own distance; lamps shine through it more.
    mid = pc.mean(axis=1)
    fog = haze(np.sqrt(np.einsum("ij,ij->i", mid, mid)), weather, config)
    fog[emissive] *= 0.5
    colour = np.take(quads.colour, mi, axis=0) * (1 - fog[:, None]) + fog[:, None] * np.asarray(weather.fog_colour)
    fixed = np.round(np.clip(uv, -1e6, 1e6) * ONE).astype(np.int32)
    ends = np.searchsorted(ci, np.arange(n_cams + 1))
    return [QuadDraws(fixed[a:b], pc[a:b], inside[a:b], colour[a:b], emissive[a:b]) if b > a else None
            for a, b in zip(ends[:-1], ends[1:], strict=True)]  # fmt: skip


def paint_quads(image: np.ndarray, draws: QuadDraws, cam: CameraConfig, weather: Weather,
                config: RenderConfig) -> None:  # fmt: skip
    """Paint one camera's quads in order, clipping those that cross the near plane; lamps glow at night."""
    k = camera_matrix(cam)
    aa = cv2.LINE_AA if config.antialias else cv2.LINE_8
    glow = weather.night and bool(draws.emissive.any())
    halo = np.zeros_like(image) if glow else None
    if glow:  # each lamp's halo: a disc about its centre, a little wider than the lamp [px]
        centre_px = (draws.fixed.mean(axis=1) / ONE).astype(np.int64).tolist()
        radius_px = (1.0 + 1.2 * np.ptp(draws.fixed[..., 0], axis=1) / ONE).astype(np.int64).tolist()
    rows = zip(draws.colour.tolist(), draws.inside.tolist(), draws.emissive.tolist(), strict=True)
    for j, (col, ok, lamp) in enumerate(rows):
        if ok:
            poly = draws.fixed[j]
        else:
            clipped = _clip_near(draws.camera[j], config.near)
            if len(clipped) < 3:
                continue
            proj = clipped @ k.T
            poly = np.round(np.clip(proj[:, :2] / proj[:, 2:], -1e6, 1e6) * ONE).astype(np.int32)
        cv2.fillConvexPoly(image, poly, col, aa, SHIFT)
        if glow and lamp:
            if ok:
                at, r = tuple(centre_px[j]), radius_px[j]
            else:
                at, r = tuple((poly.mean(axis=0) / ONE).astype(int).tolist()), int(1.0 + 1.2 * np.ptp(poly[:, 0]) / ONE)
            cv2.circle(halo, at, r, [0.25 * c for c in col], -1, cv2.LINE_AA)
    if glow:
        cv2.add(image, halo, dst=image)
