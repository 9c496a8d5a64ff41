"""The ground plane: what lies on z = 0 around the ego, rasterised into top-down textures.

Per frame the ground's shapes (road surface, pavement, lane markings, puddles, zebra
crossings, stop lines, the agents' shadows) are gathered in world coordinates
(:class:`GroundShapes`), then rasterised into two world-aligned albedo textures: a
coarse one out to the fog and a fine one for the few metres around the ego, which the
nearest image rows magnify most. :mod:`php_cli.sensors.background` warps them into the
cameras.

Towns are static, so what does not move is cached by content, never by position in a
sequence (the output stays a pure function of the scene): each lane's shapes by a key of
its geometry, the crossings and stop lines by their corners, and the coarse texture by
the static content and the grid cell the ego is in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np
from highway_env.road.lane import LineType

from php_cli.sensors.config import RenderConfig
from php_cli.sensors.periodic import periodic_window
from php_cli.sensors.weather import Weather
from php_cli.world.geometry import box_corners, piece_cumsum
from php_cli.world.scene import LaneSet, SceneState

SHIFT = 4  # fractional bits of the fixed-point coordinates handed to OpenCV's drawing
ONE = 1 << SHIFT

# Albedos, RGB 0-255, before lighting.
GRASS = (92.0, 106.0, 70.0)
SIDEWALK = (138.0, 135.0, 128.0)
ROAD = (86.0, 86.0, 90.0)
WHITE = (228.0, 228.0, 222.0)
YELLOW = (222.0, 178.0, 58.0)
SOLID = (LineType.CONTINUOUS, LineType.CONTINUOUS_LINE)
PUDDLE_VERTICES = 10
PUDDLE_SPACING = 14.0  # one puddle per this many metres of lane, on average [m]
TILE_PERIOD = 41.6  # the ground's blotches repeat every this many metres (a whole number of texels) [m]


def wet(colour: tuple[float, float, float], weather: Weather, darken: float) -> tuple[float, float, float]:
    """An albedo darkened by the weather's wetness (``darken`` at full wetness)."""
    k = 1.0 - darken * weather.wetness
    return tuple(c * k for c in colour)


@dataclass
class GroundTexture:
    """World-aligned albedo texture; texel ``(col, row)`` covers ``origin + res * [col, col+1) x [row, row+1)``."""

    image: np.ndarray  # (N, N, 3) uint8, rows along +y, columns along +x
    origin: np.ndarray  # (2,) world xy of the texture's corner [m]
    resolution: float  # [m/px]

    def world_from_texel(self) -> np.ndarray:
        """3x3 map from texel coordinates (pixel centres at integers) to world ground ``(x, y, 1)``."""
        r = self.resolution
        return np.array([[r, 0.0, self.origin[0] + 0.5 * r], [0.0, r, self.origin[1] + 0.5 * r], [0.0, 0.0, 1.0]])


@dataclass
class Ground:
    """A frame's two ground textures: coarse out to the fog, fine under the nearest rows of every view."""

    far: GroundTexture
    near: GroundTexture


@dataclass
class _Pieces:
    """Ragged world polylines or rings: ``points[spans[i, 0]:spans[i, 1]]``, with bounding boxes."""

    points: np.ndarray  # (P, 2) [m]
    spans: np.ndarray  # (K, 2) int
    box: np.ndarray  # (K, 4) xmin, ymin, xmax, ymax [m]

    @staticmethod
    def join(arrays: list[np.ndarray], boxes: list[np.ndarray]) -> _Pieces:
        if not arrays:
            return _Pieces(np.zeros((0, 2)), np.zeros((0, 2), np.int64), np.zeros((0, 4)))
        ends = np.cumsum([len(a) for a in arrays])
        spans = np.column_stack([np.concatenate([[0], ends[:-1]]), ends])
        return _Pieces(np.concatenate(arrays), spans, np.array(boxes))


@dataclass
class GroundShapes:
    """Everything a frame has on the ground, in world coordinates, ready to rasterise at any scale."""

    pavement: _Pieces  # rings
    road: _Pieces  # rings, one per lane
    white: _Pieces  # solid right edges
    yellow: _Pieces  # solid left edges: they border oncoming traffic or the road's left side
    dashes: np.ndarray  # (D, 2, 2) segments
    puddles: np.ndarray  # (U, PUDDLE_VERTICES, 2)
    paint: np.ndarray  # (Q, 4, 2) zebra bars and stop lines
    shadows: np.ndarray  # (A, V, 2) point sets whose hulls are the agents' shadows
    shadow_xy: np.ndarray  # (A, 2) where to sample the ground colour a shadow darkens
    shade: np.ndarray  # (3,) shadow darkening factor
    static_key: tuple  # identifies everything above but the shadows (what a town keeps still)


@dataclass(frozen=True)
class _LaneShape:
    """One lane's ground shapes (world frame), cached across frames: towns are static."""

    road: np.ndarray  # (R, 2) ring
    box: np.ndarray  # (4,) bounds of the road ring
    pavement: tuple[tuple[np.ndarray, np.ndarray], ...]  # (ring, bounds) per paved side
    white: np.ndarray | None  # right edge polyline if solid
    yellow: np.ndarray | None  # left edge polyline if solid
    dashes: np.ndarray  # (K, 2, 2)
    puddles: np.ndarray  # (Q, PUDDLE_VERTICES, 2), shown on wet roads


# Per config, lane key -> shape. Keys (see _lane_keys) carry the lane's id, size, width, line
# types, end points and centre-point sum, so another town's lane or a changed lane never
# matches a stale entry.
_LANE_SHAPES: dict[tuple, dict[tuple, _LaneShape]] = {}
_LANE_CACHE_SIZE = 8000  # lanes (a few kB each); more than a town has near its routes

# Gathers use np.take / np.compress: on this stack they are several times faster than
# fancy or boolean indexing of 2-D arrays.


def _rings(a: np.ndarray, b: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed rings ``a[i] + reversed(b[i])`` of ragged pieces ``offsets[i]:offsets[i+1]`` (none empty):
    their points (ring i at ``2 offsets[i]:2 offsets[i+1]``) and bounds (K, 4)."""
    n = np.diff(offsets)
    total = len(a)
    piece = np.repeat(np.arange(len(n)), 2 * n)
    pos = np.arange(2 * total) - np.repeat(2 * offsets[:-1], 2 * n)  # 0 .. 2 n_i - 1 within each ring
    start, count = np.take(offsets, piece), np.take(n, piece)
    src = np.where(pos < count, start + pos, total + start + 2 * count - 1 - pos)
    ring = np.take(np.concatenate([a, b]), src, axis=0)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    box = np.concatenate([np.minimum.reduceat(lo, offsets[:-1]), np.maximum.reduceat(hi, offsets[:-1])], axis=1)
    return ring, box


def _at_arc(points: np.ndarray, offsets: np.ndarray, cum: np.ndarray, piece: np.ndarray,
            s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Points at arc lengths ``s`` (K,) along pieces ``piece`` (K,) of ragged polylines (``cum`` their
    per-piece arc lengths, :func:`~php_cli.world.geometry.piece_cumsum`), and the segment (K,)
    each falls on. Exact per piece, as ``cum`` is: a lane's shapes must not depend on the lanes
    built with it, or the cached shapes, and so the images, would depend on what came before."""
    n = np.diff(offsets)
    key = np.repeat(np.arange(len(n)), n) + 1j * cum  # sorted: numpy orders complex numbers lexicographically
    j = np.searchsorted(key, piece + 1j * s, side="right") - 1
    j = np.clip(j, np.take(offsets, piece), np.take(offsets, piece + 1) - 2)
    d = np.take(points, j + 1, axis=0) - np.take(points, j, axis=0)
    run = np.take(cum, j + 1) - np.take(cum, j)
    t = np.clip((s - np.take(cum, j)) / np.maximum(run, 1e-12), 0.0, 1.0)
    return np.take(points, j, axis=0) + t[:, None] * d, j


def _dashes(edge: np.ndarray, offsets: np.ndarray, dashed: np.ndarray, on: float, off: float) -> tuple:
    """Dash segments (K, 2, 2) along the ``dashed`` ragged polylines, ``on`` painted then ``off``
    blank from each start [m], and the piece (K,) each belongs to."""
    n = np.diff(offsets)
    d = np.diff(edge, axis=0)
    cum = piece_cumsum(np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]), offsets)
    length = np.take(cum, offsets[1:] - 1)
    count = np.where(dashed, np.floor(length / (on + off)).astype(np.int64) + 1, 0)
    piece = np.repeat(np.arange(len(n)), count)
    s0 = (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)) * (on + off)
    s1 = np.minimum(s0 + on, np.take(length, piece))
    keep = s1 > s0 + 0.2
    piece = np.compress(keep, piece)
    pts, _ = _at_arc(
        edge, offsets, cum, np.tile(piece, 2), np.concatenate([np.compress(keep, s0), np.compress(keep, s1)])
    )
    m = len(piece)
    return np.stack([pts[:m], pts[m:]], axis=1), piece


def _simplify(centre: np.ndarray, offsets: np.ndarray, max_step: float = 8.0, max_turn: float = 0.06) -> np.ndarray:
    """Mask of the vertices of ragged polylines worth drawing: each piece's ends, and one vertex
    whenever the piece has run ``max_step`` m or turned ``max_turn`` rad since the last kept one
    (a chord then strays at most ~2 cm from the curve)."""
    d = np.diff(centre, axis=0).astype(float)
    dx, dy = d[:, 0], d[:, 1]
    seg = np.sqrt(dx * dx + dy * dy) + 1e-9
    # sin of the turn at each inner vertex (lanes never fold back, so it stands for the angle)
    turn = np.abs(dx[:-1] * dy[1:] - dy[:-1] * dx[1:]) / (seg[:-1] * seg[1:])
    cost = seg[1:] * (1.0 / max_step) + turn * (1.0 / max_turn)  # from inner vertex i to i+1
    keep = np.zeros(len(centre), bool)
    for a, b in zip(offsets[:-1].tolist(), offsets[1:].tolist(), strict=True):
        # Per piece, from its own start: a lane's vertices must not depend on the lanes built with it.
        quantum = np.floor(np.cumsum(cost[a : max(b - 2, a)]))
        keep[a + 2 : b - 1] = quantum[1:] != quantum[:-1]
    keep[offsets[:-1]] = True
    keep[offsets[1:] - 1] = True
    return keep


def _lane_keys(lanes, offsets: np.ndarray) -> list[tuple]:
    """Per lane: id, size, width, line types, junction, its first and last edge points and the
    sum of its centre points, which tell a lane from any other (or from itself changed)."""
    first = np.take(lanes.left, offsets[:-1], axis=0, mode="clip")  # empty lanes: any point, never used
    last = np.take(lanes.right, offsets[1:] - 1, axis=0, mode="clip")
    total = np.add.reduceat(lanes.centre.astype(np.float64), np.minimum(offsets[:-1], len(lanes.centre) - 1))
    cols = (lanes.ids, np.diff(offsets), lanes.width, lanes.line_right, lanes.line_left, lanes.junction,
            first[:, 0], first[:, 1], last[:, 0], last[:, 1], total[:, 0], total[:, 1])  # fmt: skip
    return list(zip(*(c.tolist() for c in cols), strict=True))


def lane_shapes(lanes: LaneSet, config: RenderConfig) -> list[_LaneShape]:
    """The ground shapes of every lane of two points or more, from the cache when seen before."""
    if not len(lanes.centre):
        return []
    offsets = lanes.offsets.astype(np.int64)
    valid = np.diff(offsets) > 1
    if not valid.all():  # drop lanes of fewer than two points: nothing to draw, and they break reduceat
        pts = np.repeat(valid, np.diff(offsets))
        lanes = replace(lanes, **{f: np.compress(pts, getattr(lanes, f), axis=0) for f in ("centre", "left", "right")},
                        **{f: getattr(lanes, f)[valid] for f in ("ids", "width", "junction", "speed_limit",
                                                                  "line_right", "line_left")},
                        offsets=np.concatenate([[0], np.cumsum(np.diff(offsets)[valid])]).astype(np.int32))  # fmt: skip
        if not len(lanes.centre):
            return []
        return lane_shapes(lanes, config)
    cache = _LANE_SHAPES.setdefault((config.sidewalk_width, config.dash_length, config.dash_gap), {})
    keys = _lane_keys(lanes, offsets)
    missing = np.array([k not in cache for k in keys], bool)
    if missing.any():
        if len(cache) > _LANE_CACHE_SIZE:
            cache.clear()  # the lanes that were cached are gone too: all of this call's are built
            missing[:] = True
        for i, shape in zip(np.flatnonzero(missing).tolist(), _build_lane_shapes(lanes, offsets, missing, config),
                            strict=True):  # fmt: skip
            cache[keys[i]] = shape
    return [cache[k] for k in keys]


def _build_lane_shapes(lanes, offsets: np.ndarray, keep: np.ndarray, config: RenderConfig) -> list[_LaneShape]:
    """Shapes of the ``keep`` lanes, vectorised over them."""
    pts = np.repeat(keep, np.diff(offsets)) & _simplify(lanes.centre, offsets)
    left = np.compress(pts, lanes.left, axis=0).astype(float)
    right = np.compress(pts, lanes.right, axis=0).astype(float)
    n = np.add.reduceat(pts, offsets[:-1])[keep]
    off = np.concatenate([[0], np.cumsum(n)])
    count, total = len(n), int(off[-1])
    lr, ll, junction = lanes.line_right[keep], lanes.line_left[keep], lanes.junction[keep]
    # Pavement strips outside the road's solid edges; the road drawn next covers those on medians.
    out = (left - right) * (config.sidewalk_width / np.maximum(np.repeat(lanes.width[keep], n), 1e-3))[:, None]
    ring, box = _rings(
        np.concatenate([left, right, left]),
        np.concatenate([right, right - out, left + out]),
        np.concatenate([off, off[1:] + total, off[1:] + 2 * total]),
    )
    solid_r = ((lr == LineType.CONTINUOUS) | (lr == LineType.CONTINUOUS_LINE)).tolist()
    solid_l = ((ll == LineType.CONTINUOUS) | (ll == LineType.CONTINUOUS_LINE)).tolist()
    dashed = np.concatenate([lr == LineType.STRIPED, ll == LineType.STRIPED])
    dashes, piece = np.zeros((0, 2, 2)), np.zeros(0, np.int64)
    if dashed.any():
        edge_points = np.concatenate([right, left])
        dashes, piece = _dashes(edge_points, np.concatenate([off, off[1:] + total]), dashed,
                                config.dash_length, config.dash_gap)  # fmt: skip
    lane_of_dash = piece % count
    dash_split = np.searchsorted(lane_of_dash, np.arange(count + 1)) if len(piece) else np.zeros(count + 1, int)
    order = np.argsort(lane_of_dash, kind="stable")
    dashes = np.take(dashes, order, axis=0)
    o, junction = off.tolist(), junction.tolist()
    puddles = _puddles(left, right, off, lanes.ids[keep])
    shapes = []
    for i in range(count):
        a, b = o[i], o[i + 1]
        paved = []
        for side, solid in ((1, solid_r[i]), (2, solid_l[i])):
            if solid and not junction[i]:
                paved.append((ring[2 * (a + side * total) : 2 * (b + side * total)], box[side * count + i]))
        shapes.append(
            _LaneShape(
                road=ring[2 * a : 2 * b],
                box=box[i],
                pavement=tuple(paved),
                white=right[a:b] if solid_r[i] else None,
                yellow=left[a:b] if solid_l[i] else None,
                dashes=dashes[dash_split[i] : dash_split[i + 1]],
                puddles=puddles[i],
            )
        )
    return shapes


def _puddles(left: np.ndarray, right: np.ndarray, offsets: np.ndarray, ids: np.ndarray) -> list[np.ndarray]:
    """Flat puddle polygons (Q_i, PUDDLE_VERTICES, 2) scattered on each of the ragged lanes
    ``offsets[i]:offsets[i+1]``, the same for a lane every time: its draws come from its own
    generator (one call per lane), the geometry is vectorised over all lanes."""
    n_lanes = len(offsets) - 1
    centre = (left + right) / 2
    d = np.diff(centre, axis=0)
    cum = piece_cumsum(np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2), offsets)
    length = np.take(cum, offsets[1:] - 1)
    count = (length / PUDDLE_SPACING).astype(np.int64)
    if not count.any():
        return [np.zeros((0, PUDDLE_VERTICES, 2))] * n_lanes
    n_points = np.diff(offsets).tolist()
    u = np.concatenate(
        [
            np.random.default_rng([i & 0xFFFFFFFF, p, 90210]).uniform(0.0, 1.0, (5, k))
            for i, p, k in zip(ids.tolist(), n_points, count.tolist(), strict=True)
            if k
        ],  # fmt: skip
        axis=1,
    )
    lane = np.repeat(np.arange(n_lanes), count)
    s = 1.0 + u[0] * (np.take(length, lane) - 2.0)  # arc length along the lane [m]
    at, j = _at_arc(centre, offsets, cum, lane, s)
    step = np.take(d, j, axis=0)
    along = step / np.maximum(np.sqrt(step[:, 0] ** 2 + step[:, 1] ** 2), 1e-9)[:, None]
    across = np.stack([-along[:, 1], along[:, 0]], axis=-1)
    edge = np.take(left, j, axis=0) - np.take(right, j, axis=0)
    half_width = np.sqrt(np.sum(edge**2, axis=1)) / 2
    at = at + across * ((2.0 * u[1] - 1.0) * np.maximum(half_width - 0.8, 0.0))[:, None]
    a, b = 0.5 + 1.3 * u[2], 0.3 + 0.6 * u[3]  # semi-axes [m]
    t = np.linspace(0, 2 * np.pi, PUDDLE_VERTICES, endpoint=False)
    wobble = 1.0 + 0.18 * np.sin(3 * t[None] + 6.3 * u[4][:, None])
    pu, pv = a[:, None] * np.cos(t) * wobble, b[:, None] * np.sin(t) * wobble
    polys = at[:, None, :] + pu[..., None] * along[:, None, :] + pv[..., None] * across[:, None, :]
    return np.split(polys, np.cumsum(count)[:-1])


_ASSEMBLED: dict[tuple, tuple] = {}  # the lane part of GroundShapes for a recent lane set


def ground_shapes(scene: SceneState, weather: Weather, config: RenderConfig) -> GroundShapes:
    """Build the frame's ground shapes (the static part comes from caches keyed by content)."""
    lanes = scene.lanes
    key = (config, _lane_set_key(lanes)) if len(lanes.centre) else None
    part = _ASSEMBLED.get(key)
    if part is None:
        part = _assemble(lane_shapes(lanes, config))
        if len(_ASSEMBLED) > 8:
            _ASSEMBLED.clear()
        _ASSEMBLED[key] = part
    shadows, shadow_xy, shade = _shadows(scene, weather, config)
    paint, paint_key = _paint(scene, config)
    return GroundShapes(*part, paint=paint, shadows=shadows, shadow_xy=shadow_xy, shade=shade,
                        static_key=(key, paint_key))  # fmt: skip


_DRAWN_LANE_FIELDS = ("ids", "offsets", "centre", "left", "right", "width", "junction", "line_right", "line_left")


def _lane_set_key(lanes: LaneSet) -> bytes:
    """The exact content of a lane set as far as drawing goes: equal keys, equal shapes."""
    parts = [np.ascontiguousarray(getattr(lanes, f)) for f in _DRAWN_LANE_FIELDS]
    return repr([(p.dtype.str, p.shape) for p in parts]).encode() + b"".join(p.tobytes() for p in parts)


def _assemble(shapes: list[_LaneShape]) -> tuple:
    pavement = [p for s in shapes for p in s.pavement]
    dashes = [s.dashes for s in shapes if len(s.dashes)]
    puddles = [s.puddles for s in shapes if len(s.puddles)]
    white = [s for s in shapes if s.white is not None]
    yellow = [s for s in shapes if s.yellow is not None]
    return (
        _Pieces.join([p[0] for p in pavement], [p[1] for p in pavement]),
        _Pieces.join([s.road for s in shapes], [s.box for s in shapes]),
        _Pieces.join([s.white for s in white], [s.box for s in white]),
        _Pieces.join([s.yellow for s in yellow], [s.box for s in yellow]),
        np.concatenate(dashes) if dashes else np.zeros((0, 2, 2)),
        np.concatenate(puddles) if puddles else np.zeros((0, PUDDLE_VERTICES, 2)),
    )


_PAINT: dict[bytes, np.ndarray] = {}


def _paint(scene: SceneState, config: RenderConfig) -> tuple[np.ndarray, bytes]:
    """Zebra bars and stop lines as (Q, 4, 2) quads of white paint, none overlapping (cached: static),
    and their cache key."""
    lights = scene.lights
    key = b"".join(np.ascontiguousarray(a).tobytes() for a in (scene.crosswalks.corners, lights.xy, lights.heading,
                                                                lights.width))  # fmt: skip
    key += repr((config.crosswalk_stripe, config.stop_line_width)).encode()
    quads = _PAINT.get(key)
    if quads is None:
        quads = _build_paint(scene, config)
        if len(_PAINT) > 256:
            _PAINT.clear()
        _PAINT[key] = quads
    return quads, key


def _build_paint(scene: SceneState, config: RenderConfig) -> np.ndarray:
    quads = [np.zeros((0, 4, 2))]
    s = config.crosswalk_stripe
    for c in np.asarray(scene.crosswalks.corners, dtype=float):
        a, b = c[1] - c[0], c[3] - c[0]
        if np.linalg.norm(a) < np.linalg.norm(b):
            a, b = b, a
        span = float(np.linalg.norm(a))
        bars = int((span / s + 1) // 2)
        if bars < 1:
            continue
        unit = a / span
        t0 = (span - (2 * bars - 1) * s) / 2 + 2 * s * np.arange(bars)
        p0 = c[0] + t0[:, None] * unit
        p1 = p0 + s * unit
        quads.append(np.stack([p0, p1, p1 + b, p0 + b], axis=1))
    lights = scene.lights
    if len(lights):
        h = lights.heading.astype(float)
        along = np.stack([np.cos(h), np.sin(h)], axis=-1)
        across = np.stack([-np.sin(h), np.cos(h)], axis=-1) * (lights.width[:, None] / 2)
        back = along * config.stop_line_width
        xy = lights.xy.astype(float)
        quads.append(np.stack([xy - across, xy + across, xy + across - back, xy - across - back], axis=1))
    return np.concatenate(quads)


def _shadows(scene: SceneState, weather: Weather, config: RenderConfig) -> tuple:
    """Sun shadows of the agents (a contact shade under them when overcast or at night)."""
    agents = scene.agents
    sun = weather.sun_direction()
    direct = max(weather.sun) > 0.15 and not weather.night and sun[2] > 0.05
    ambient, light = np.asarray(weather.ambient), np.asarray(weather.sun) * max(sun[2], 0.0)
    shade = ambient / (ambient + light) if direct else np.full(3, 0.72)
    rel = agents.xy - scene.ego_pose[:2]
    near = np.flatnonzero(rel[:, 0] ** 2 + rel[:, 1] ** 2 < config.shadow_distance**2)
    take = lambda v: np.take(v, near, axis=0).astype(float)  # noqa: E731
    xy, heading = take(agents.xy), take(agents.heading)
    grow = 0.0 if direct else 0.3  # a contact shade a little wider than the agent
    base = box_corners(xy, heading, take(agents.length) + grow, take(agents.width) + grow).reshape(-1, 4, 2)
    if direct:
        # Top corners projected along the sun ray onto the ground; the shadow is the hull of both.
        drift = -take(agents.height)[:, None] * sun[None, :2] / max(sun[2], 0.2)
        base = np.concatenate([base, base + drift[:, None, :]], axis=1)
    return base, xy, shade


@lru_cache(maxsize=1)
def _blotches() -> np.ndarray:
    """Periodic (256, 256) unit-variance noise of blotches ~12, 3 and 0.75 m across (one tile period):
    white noise blurred at three scales, each blur wrapping around the tile's edges."""
    rng = np.random.default_rng(1234)  # fixed: the ground looks the same in every run
    n = 256
    noise = np.zeros((n, n), np.float32)
    for sigma, amp in ((8.0, 1.0), (2.0, 0.5), (0.53, 0.35)):  # [texels of the 256 tile]
        pad = int(np.ceil(4 * sigma))
        white = cv2.copyMakeBorder(rng.standard_normal((n, n), dtype=np.float32), pad, pad, pad, pad, cv2.BORDER_WRAP)
        layer = cv2.GaussianBlur(white, (0, 0), sigma)[pad:-pad, pad:-pad]
        noise += amp * layer / layer.std()
    return noise / noise.std()


@lru_cache(maxsize=4)
def _blotch_tile(tile: int) -> np.ndarray:
    """The blotches resampled to one tile period of ``tile`` texels (float32)."""
    return cv2.resize(_blotches(), (tile, tile), interpolation=cv2.INTER_CUBIC)


@lru_cache(maxsize=12)  # two textures x the presets' six wetness levels
def _background_tile(resolution: float, colour: tuple[float, float, float], size: int) -> np.ndarray:
    """The ground albedo with its faint world-anchored blotches (uint8), as many whole periods as
    make it at least ``size`` texels square, so a window of ``size`` needs at most four copies."""
    tile = round(TILE_PERIOD / resolution)
    noise = _blotch_tile(tile)
    tint = (1.0, 0.9, 1.3)  # drier patches go yellow-brown, damper ones darker green
    # colour * (1 + 0.07 * noise * tint), rounded and saturated to uint8, one channel at a time
    one = cv2.merge([cv2.convertScaleAbs(noise, alpha=0.07 * c * k, beta=c) for c, k in zip(colour, tint, strict=True)])
    reps = -(-size // tile)
    return np.tile(one, (reps, reps, 1)) if reps > 1 else one


_FAR: dict[tuple, GroundTexture] = {}  # recent coarse textures by static content and cell


def rasterise_ground(scene: SceneState, weather: Weather, config: RenderConfig) -> Ground:
    """The frame's two ground textures.

    The coarse texture shows only what a town keeps still and is anchored to a grid of
    ``config.ground_cell`` cells, so consecutive frames in the same cell share it (a pure
    cache: its content depends on the static scene, the cell and the weather only). The
    fine one, redrawn every frame around the ego, also carries the agents' shadows.
    """
    shapes = ground_shapes(scene, weather, config)
    ego = np.asarray(scene.ego_pose[:2], dtype=float)
    cell = np.floor(ego / config.ground_cell).astype(np.int64)
    key = (shapes.static_key, tuple(cell.tolist()), weather.wetness, weather.sky_horizon, config)
    far = _FAR.get(key)
    if far is None:
        # The cell's texture reaches ground_range beyond every point of the cell.
        lo = cell * config.ground_cell - config.ground_range
        span = 2 * config.ground_range + config.ground_cell
        far = rasterise(shapes, lo, span, weather, config, config.ground_resolution, shadows=False)
        if len(_FAR) >= 4:
            _FAR.pop(next(iter(_FAR)))
        _FAR[key] = far
    near_lo = ego - config.near_range
    near = rasterise(shapes, near_lo, 2 * config.near_range, weather, config, config.near_resolution, shadows=True)
    return Ground(far=far, near=near)


def rasterise(shapes: GroundShapes, lo: np.ndarray, span: float, weather: Weather, config: RenderConfig,
              res: float, shadows: bool) -> GroundTexture:  # fmt: skip
    """A square texture covering at least ``lo .. lo + span`` [m] at ``res`` [m/px], texels on the world grid."""
    corner = np.floor(np.asarray(lo, dtype=float) / res).astype(np.int64)  # corner texel index
    size = int(math.ceil(span / res)) + 1
    origin = corner * res
    lo, hi = origin, origin + size * res
    image = periodic_window(_background_tile(res, wet(GRASS, weather, 0.3), size), (int(corner[1]), int(corner[0])),
                            (size, size))  # fmt: skip
    scale = np.array([ONE / res, ONE / res])
    shift = -(origin / res + 0.5) * ONE

    def fixed(points: np.ndarray) -> np.ndarray:
        return np.round(points * scale + shift).astype(np.int32)

    def pieces(p: _Pieces) -> list[np.ndarray]:
        b = p.box
        if not len(b):
            return []
        vis = (b[:, 0] < hi[0]) & (b[:, 2] > lo[0]) & (b[:, 1] < hi[1]) & (b[:, 3] > lo[1])
        if not vis.any():
            return []
        n = p.spans[:, 1] - p.spans[:, 0]
        fx = fixed(np.compress(np.repeat(vis, n), p.points, axis=0))  # the visible pieces' points only
        ends = np.cumsum(np.compress(vis, n)).tolist()
        return [fx[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]

    aa = cv2.LINE_AA if config.antialias else cv2.LINE_8
    rings = pieces(shapes.pavement)
    if rings:  # strips seldom overlap, so one call (which fills overlaps even-odd) is fine
        cv2.fillPoly(image, rings, wet(SIDEWALK, weather, 0.35), cv2.LINE_8, SHIFT)
    road = wet(ROAD, weather, 0.45)
    for ring in pieces(shapes.road):  # lanes overlap in junctions: one call each
        cv2.fillPoly(image, [ring], road, cv2.LINE_8, SHIFT)

    if weather.wetness > 0.5 and len(shapes.puddles):
        p = shapes.puddles
        x, y = p[..., 0], p[..., 1]
        vis = (x.max(1) > lo[0]) & (x.min(1) < hi[0]) & (y.max(1) > lo[1]) & (y.min(1) < hi[1])
        if vis.any():
            k = 0.4 * (weather.wetness - 0.5) / 0.5  # puddles mirror the sky
            colour = tuple((1 - k) * r + k * h for r, h in zip(road, weather.sky_horizon, strict=True))
            cv2.fillPoly(image, fixed(np.compress(vis, p, axis=0)), colour, aa, SHIFT)

    # Shadows, opaque in the darkened colour of the ground under each agent, below the paint.
    if shadows and len(shapes.shadows):
        cell = np.floor((shapes.shadow_xy - origin) / res).astype(np.int64)
        inside = ((cell >= 0) & (cell < size)).all(axis=1)
        if inside.any():
            under = image[cell[inside, 1], cell[inside, 0]].astype(float) * shapes.shade
            for poly, colour in zip(fixed(shapes.shadows[inside]), under.tolist(), strict=True):
                cv2.fillConvexPoly(image, cv2.convexHull(poly), colour, aa, SHIFT)

    thick = max(1, round(config.marking_width / res))
    for edges, colour in ((shapes.white, WHITE), (shapes.yellow, YELLOW)):
        lines = pieces(edges)
        if lines:
            cv2.polylines(image, lines, False, wet(colour, weather, 0.15), thick, aa, SHIFT)
    d = shapes.dashes
    if len(d):
        x, y = d[..., 0], d[..., 1]
        vis = (x.max(1) > lo[0]) & (x.min(1) < hi[0]) & (y.max(1) > lo[1]) & (y.min(1) < hi[1])
        if vis.any():
            cv2.polylines(image, fixed(np.compress(vis, d, axis=0)), False, wet(WHITE, weather, 0.15), thick, aa,
                          SHIFT)  # fmt: skip
    if len(shapes.paint):
        cv2.fillPoly(image, fixed(shapes.paint), wet(WHITE, weather, 0.15), cv2.LINE_8, SHIFT)
    return GroundTexture(image, origin, res)
