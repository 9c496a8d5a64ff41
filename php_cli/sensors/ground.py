"""The ground plane: what lies on z = 0 around the ego, rasterised into top-down textures.

Per frame the ground's shapes (road surface, pavement, lane markings, zebra crossings,
stop lines, the agents' shadows) are built once in world coordinates
(:class:`GroundShapes`), then rasterised into two world-aligned albedo textures: a
coarse one out to the fog and a fine one for the few metres around the ego, which the
nearest image rows magnify most. :mod:`php_cli.sensors.background` warps them into the
cameras.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from highway_env.road.lane import LineType

from php_cli.sensors.config import RenderConfig
from php_cli.sensors.weather import Weather
from php_cli.world.geometry import box_corners
from php_cli.world.scene import SceneState

SHIFT = 4  # fractional bits of the fixed-point coordinates handed to OpenCV's drawing
ONE = 1 << SHIFT

# Albedos, RGB 0-255, before lighting.
GRASS = (92.0, 106.0, 70.0)
SIDEWALK = (138.0, 135.0, 128.0)
ROAD = (86.0, 86.0, 90.0)
WHITE = (228.0, 228.0, 222.0)
YELLOW = (222.0, 178.0, 58.0)
SOLID = (LineType.CONTINUOUS, LineType.CONTINUOUS_LINE)
TILE_PERIOD = 64.0  # the ground's blotches repeat every this many metres [m]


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
    def of(points: np.ndarray, offsets: np.ndarray) -> _Pieces:
        starts = offsets[:-1]
        box = np.concatenate(
            [np.minimum.reduceat(points, starts, axis=0), np.maximum.reduceat(points, starts, axis=0)], axis=1
        ) if len(starts) else np.zeros((0, 4))  # fmt: skip
        return _Pieces(points, np.stack([starts, offsets[1:]], axis=1), box)

    def visible(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        b = self.box
        return np.flatnonzero((b[:, 0] < hi[0]) & (b[:, 2] > lo[0]) & (b[:, 1] < hi[1]) & (b[:, 3] > lo[1]))


@dataclass
class GroundShapes:
    """Everything a frame has on the ground, in world coordinates, ready to rasterise at any scale."""

    pavement: _Pieces  # rings
    road: _Pieces  # rings, one per lane
    white: _Pieces  # solid right edges (polylines)
    yellow: _Pieces  # solid left edges (polylines)
    dashes: np.ndarray  # (D, 2, 2) segments
    paint: np.ndarray  # (Q, 4, 2) zebra bars and stop lines
    shadows: np.ndarray  # (A, V, 2) point sets whose hulls are the agents' shadows
    shadow_xy: np.ndarray  # (A, 2) where to sample the ground colour a shadow darkens
    shade: np.ndarray  # (3,) shadow darkening factor


def _ragged_select(points: np.ndarray, offsets: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pieces ``keep`` of a ragged array, concatenated, and their new offsets."""
    n = np.diff(offsets)
    return points[np.repeat(keep, n)], np.concatenate([[0], np.cumsum(n[keep])]).astype(np.int64)


def _rings(a: np.ndarray, b: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed rings ``a[i] + reversed(b[i])`` of the ragged pieces; returns ring points and offsets."""
    n = np.diff(offsets)
    total = int(n.sum())
    piece_start = np.repeat(offsets[:-1], n)
    pos = np.arange(total) - piece_start  # index within each piece
    ring_start = 2 * piece_start
    rep_n = np.repeat(n, n)
    out = np.empty((2 * total, 2))
    out[ring_start + pos] = a
    out[ring_start + rep_n + pos] = b[piece_start + rep_n - 1 - pos]
    return out, 2 * offsets


def _dashes(edge: np.ndarray, offsets: np.ndarray, on: float, off: float) -> np.ndarray:
    """(K, 2, 2) dash segments along ragged polylines, ``on`` painted then ``off`` blank from each start [m]."""
    n = np.diff(offsets)
    seg = np.linalg.norm(np.diff(edge, axis=0), axis=1)
    seg[offsets[1:-1] - 1] = 0.0  # no length across a piece boundary
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    base = cum[offsets[:-1]]
    length = cum[offsets[1:] - 1] - base
    # Each piece lives on its own stretch of one monotonic axis so a single np.interp serves all.
    gap = 1e6
    axis = cum - np.repeat(base, n) + np.repeat(np.arange(len(n)) * gap, n)
    count = np.floor(length / (on + off)).astype(np.int64) + 1
    piece = np.repeat(np.arange(len(n)), count)
    s0 = (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)) * (on + off)
    s1 = np.minimum(s0 + on, length[piece])
    keep = s1 > s0 + 0.2
    q = np.concatenate([s0[keep], s1[keep]]) + np.tile(piece[keep] * gap, 2)
    pts = np.stack([np.interp(q, axis, edge[:, 0]), np.interp(q, axis, edge[:, 1])], axis=-1)
    m = int(keep.sum())
    return np.stack([pts[:m], pts[m:]], axis=1)


_NO_PIECES = _Pieces(np.zeros((0, 2)), np.zeros((0, 2), np.int64), np.zeros((0, 4)))


def ground_shapes(scene: SceneState, weather: Weather, config: RenderConfig) -> GroundShapes:
    """Build the frame's ground shapes within ``config.ground_range`` of the ego."""
    ego = np.asarray(scene.ego_pose[:2], dtype=float)
    lanes = scene.lanes
    pavement = road = white = yellow = _NO_PIECES
    dashes = np.zeros((0, 2, 2))
    if len(lanes.centre):
        offsets = lanes.offsets.astype(np.int64)
        n = np.diff(offsets)
        reach = config.ground_range + float(np.max(lanes.width)) + config.sidewalk_width
        inside = np.max(np.abs(lanes.centre - ego), axis=1) < reach
        keep = (n > 1) & np.logical_or.reduceat(inside, np.minimum(offsets[:-1], len(inside) - 1))
        if keep.any():
            pavement, road, white, yellow, dashes = _lane_shapes(lanes, offsets, keep, config)
    paint = _paint(scene, config)
    shadows, shadow_xy, shade = _shadows(scene, weather, config)
    return GroundShapes(pavement, road, white, yellow, dashes, paint, shadows, shadow_xy, shade)


def _lane_shapes(lanes, offsets: np.ndarray, keep: np.ndarray, config: RenderConfig) -> tuple:
    pts = np.repeat(keep, np.diff(offsets))
    left, right = lanes.left[pts].astype(float), lanes.right[pts].astype(float)
    off = np.concatenate([[0], np.cumsum(np.diff(offsets)[keep])]).astype(np.int64)
    n = np.diff(off)
    width = lanes.width[keep].astype(float)
    lr, ll, junction = lanes.line_right[keep], lanes.line_left[keep], lanes.junction[keep]
    road = _Pieces.of(*_rings(left, right, off))

    # Pavement strips outside the road's solid edges; the road drawn next covers those on medians.
    out = (left - right) * (config.sidewalk_width / np.maximum(np.repeat(width, n), 1e-3))[:, None]
    strips, strip_off = [], [np.zeros(1, np.int64)]
    for edge, outward, types in ((right, -out, lr), (left, out, ll)):
        sel = np.isin(types, SOLID) & ~junction
        if sel.any():
            pe, po = _ragged_select(edge, off, sel)
            ps, _ = _ragged_select(edge + outward, off, sel)
            ring, ro = _rings(pe, ps, po)
            strips.append(ring)
            strip_off.append(ro[1:] + sum(len(s) for s in strips[:-1]))
    pavement = _Pieces.of(np.concatenate(strips), np.concatenate(strip_off)) if strips else _NO_PIECES

    # A lane's left solid edge borders oncoming traffic or the road's left side: yellow, as in the US.
    white = _Pieces.of(*_ragged_select(right, off, np.isin(lr, SOLID)))
    yellow = _Pieces.of(*_ragged_select(left, off, np.isin(ll, SOLID)))
    pr, por = _ragged_select(right, off, lr == LineType.STRIPED)
    pl, pol = _ragged_select(left, off, ll == LineType.STRIPED)
    dashes = np.zeros((0, 2, 2))
    if len(por) + len(pol) > 2:
        dashes = _dashes(np.concatenate([pr, pl]), np.concatenate([por, pol[1:] + por[-1]]),
                         config.dash_length, config.dash_gap)  # fmt: skip
    return pavement, road, white, yellow, dashes


def _paint(scene: SceneState, config: RenderConfig) -> np.ndarray:
    """Zebra bars and stop lines as (Q, 4, 2) quads of white paint, none overlapping."""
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
    near = np.max(np.abs(agents.xy - scene.ego_pose[:2]), axis=1) < config.ground_range + 10.0
    xy, heading = agents.xy[near].astype(float), agents.heading[near].astype(float)
    grow = 0.0 if direct else 0.3  # a contact shade a little wider than the agent
    base = box_corners(xy, heading, agents.length[near] + grow, agents.width[near] + grow).reshape(-1, 4, 2)
    if direct:
        # Top corners projected along the sun ray onto the ground; the shadow is the hull of both.
        drift = -agents.height[near, None].astype(float) * sun[None, :2] / max(sun[2], 0.2)
        base = np.concatenate([base, base + drift[:, None, :]], axis=1)
    return base, xy, shade


@lru_cache(maxsize=1)
def _blotches() -> np.ndarray:
    """Periodic (256, 256) unit-variance noise of blotches ~12, 3 and 0.75 m across (one tile period)."""
    rng = np.random.default_rng(1234)  # fixed: the ground looks the same in every run
    n = 256
    freq = np.fft.fftfreq(n)
    f2 = freq[:, None] ** 2 + freq[None, :] ** 2
    noise = np.zeros((n, n))
    for scale, amp in ((0.02, 1.0), (0.08, 0.5), (0.3, 0.35)):
        spectrum = np.fft.fft2(rng.standard_normal((n, n))) * np.exp(-f2 / (2 * scale**2))
        layer = np.real(np.fft.ifft2(spectrum))
        noise += amp * layer / layer.std()
    return (noise / noise.std()).astype(np.float32)


@lru_cache(maxsize=8)
def _tiled_background(size: int, resolution: float, colour: tuple[float, float, float]) -> np.ndarray:
    """A ground albedo (size + tile)^2 with faint world-anchored blotches, periodic in ``tile`` texels."""
    tile = round(TILE_PERIOD / resolution)
    noise = cv2.resize(_blotches(), (tile, tile), interpolation=cv2.INTER_CUBIC)
    reps = (size + tile) // tile + 1
    big = np.tile(noise, (reps, reps))[: size + tile, : size + tile]
    tint = np.array([1.0, 0.9, 1.3], np.float32)  # drier patches go yellow-brown, damper ones darker green
    out = np.asarray(colour, np.float32)[None, None, :] * (1.0 + 0.07 * big[..., None] * tint)
    return np.clip(out, 0, 255).astype(np.uint8)


def rasterise_ground(scene: SceneState, weather: Weather, config: RenderConfig) -> Ground:
    """The frame's two ground textures."""
    shapes = ground_shapes(scene, weather, config)
    ego = scene.ego_pose[:2]
    return Ground(
        far=rasterise(shapes, ego, weather, config, config.ground_range, config.ground_resolution),
        near=rasterise(shapes, ego, weather, config, config.near_range, config.near_resolution),
    )


def rasterise(shapes: GroundShapes, ego: np.ndarray, weather: Weather, config: RenderConfig, half: float,
              res: float) -> GroundTexture:  # fmt: skip
    """One texture of half-size ``half`` [m] at ``res`` [m/px] around ``ego``, texels on the world grid."""
    size = 2 * int(math.ceil(half / res))
    corner = np.floor(np.asarray(ego, dtype=float) / res).astype(np.int64) - size // 2  # corner texel index
    origin = corner * res
    lo, hi = origin, origin + size * res
    tile = round(TILE_PERIOD / res)
    ox, oy = (int(c) % tile for c in corner)
    image = _tiled_background(size, res, wet(GRASS, weather, 0.3))[oy : oy + size, ox : ox + size].copy()

    def fixed(points: np.ndarray) -> np.ndarray:
        return np.round(((points - origin) / res - 0.5) * ONE).astype(np.int32)

    def pieces(p: _Pieces) -> list[np.ndarray]:
        idx = p.visible(lo, hi)
        if not len(idx):
            return []
        fx = fixed(p.points)
        return [fx[a:b] for a, b in p.spans[idx].tolist()]

    rings = pieces(shapes.pavement)
    if rings:  # strips seldom overlap, so one call (which fills overlaps even-odd) is fine
        cv2.fillPoly(image, rings, wet(SIDEWALK, weather, 0.35), cv2.LINE_8, SHIFT)
    road = wet(ROAD, weather, 0.45)
    for ring in pieces(shapes.road):  # lanes overlap in junctions: one call each
        cv2.fillPoly(image, [ring], road, cv2.LINE_8, SHIFT)

    # Shadows, opaque in the darkened colour of the ground under each agent, below the paint.
    if len(shapes.shadows):
        cell = np.floor((shapes.shadow_xy - origin) / res).astype(np.int64)
        inside = ((cell >= 0) & (cell < size)).all(axis=1)
        if inside.any():
            under = image[cell[inside, 1], cell[inside, 0]].astype(float) * shapes.shade
            for poly, colour in zip(fixed(shapes.shadows[inside]), under.tolist(), strict=True):
                cv2.fillConvexPoly(image, cv2.convexHull(poly), colour, cv2.LINE_8, SHIFT)

    thick = max(1, round(config.marking_width / res))
    aa = cv2.LINE_AA if config.antialias and thick == 1 else cv2.LINE_8
    for p, colour in ((shapes.white, WHITE), (shapes.yellow, YELLOW)):
        lines = pieces(p)
        if lines:
            cv2.polylines(image, lines, False, wet(colour, weather, 0.15), thick, aa, SHIFT)
    if len(shapes.dashes):
        d = shapes.dashes
        vis = (d[..., 0].max(1) > lo[0]) & (d[..., 0].min(1) < hi[0]) & (d[..., 1].max(1) > lo[1]) & (
            d[..., 1].min(1) < hi[1]
        )
        if vis.any():
            cv2.polylines(image, fixed(d[vis]), False, wet(WHITE, weather, 0.15), thick, aa, SHIFT)
    if len(shapes.paint):
        cv2.fillPoly(image, fixed(shapes.paint), wet(WHITE, weather, 0.15), cv2.LINE_8, SHIFT)
    return GroundTexture(image, origin, res)
