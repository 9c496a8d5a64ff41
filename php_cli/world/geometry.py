"""Vectorised planar polyline geometry shared by the world, the labeller and the renderer.

World frame: x east, y north, headings counter-clockwise from +x [rad], lengths [m].
A polyline is an ``(N, 2)`` float array of vertices.
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

Polyline = np.ndarray  # (N, 2) float, [m]


def wrap_to_pi(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [-pi, pi) [rad]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def cumulative_length(points: Polyline) -> np.ndarray:
    """Arc length at each vertex [m], starting at 0."""
    points = np.asarray(points)
    d = points[1:] - points[:-1]  # np.diff(points, axis=0)
    if not np.issubdtype(d.dtype, np.inexact):
        d = d.astype(float)  # as np.linalg.norm does
    seg = np.sqrt((d * d).sum(axis=1))  # np.linalg.norm(d, axis=1), without its per-call overhead
    return np.concatenate([[0.0], seg.cumsum()])


def piece_cumsum(steps: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Running sums along ragged pieces, from 0 at each piece's first point: (P,).

    ``steps`` (P-1,) joins point ``k`` to ``k+1`` (those across piece boundaries are unused);
    piece ``i`` has points ``offsets[i]:offsets[i+1]``. One ``cumsum`` per piece, so a
    piece's numbers are the same whatever other pieces share the arrays (a ``cumsum``
    across pieces would round differently).
    """
    out = np.zeros(int(offsets[-1]))
    for a, b in zip(offsets[:-1].tolist(), offsets[1:].tolist(), strict=True):
        if b - a > 1:
            np.cumsum(steps[a : b - 1], out=out[a + 1 : b])
    return out


def interpolate(points: Polyline, s: np.ndarray) -> Polyline:
    """Points at arc lengths ``s`` [m] along ``points`` (clamped to the ends)."""
    cum = cumulative_length(points)
    s = np.clip(np.asarray(s, dtype=float), 0.0, cum[-1])
    return np.stack([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])], axis=-1)


def interp_xy(cum: list[float], xs: list[float], ys: list[float], s: float) -> tuple[float, float]:
    """The point at arc length ``s`` [m] of a polyline given as plain lists: ``cum`` the arc length
    at each vertex [m] (non-decreasing), ``xs``/``ys`` the vertices' coordinates [m].

    Gives exactly ``(np.interp(s, cum, xs), np.interp(s, cum, ys))`` (the same segment, the same
    arithmetic, clamped to the ends) for one scalar ``s``, with one bisection and no numpy
    call: the drivers ask for one point per car and step.
    """
    j = bisect_right(cum, s) - 1  # the segment cum[j] <= s < cum[j+1], as numpy finds it
    if j < 0:
        return xs[0], ys[0]
    if j == len(cum) - 1 or cum[j] == s:
        return xs[j], ys[j]
    dx = cum[j + 1] - cum[j]
    u = s - cum[j]
    return (xs[j + 1] - xs[j]) / dx * u + xs[j], (ys[j + 1] - ys[j]) / dx * u + ys[j]


def resample(points: Polyline, n: int) -> Polyline:
    """``n`` points evenly spaced by arc length from the first vertex to the last."""
    cum = cumulative_length(points)
    return interpolate(points, np.linspace(0.0, cum[-1], n))


def resample_step(points: Polyline, step: float) -> Polyline:
    """Points every ``step`` metres (the last vertex always included)."""
    total = cumulative_length(points)[-1]
    n = max(2, int(np.ceil(total / step)) + 1)
    return resample(points, n)


def headings(points: Polyline) -> np.ndarray:
    """Heading at each vertex [rad], from the neighbouring segments."""
    d = np.gradient(points, axis=0)
    return np.arctan2(d[:, 1], d[:, 0])


def project(points: Polyline, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project query points onto a polyline.

    :param points: polyline vertices (N, 2) [m]
    :param query: (M, 2) points [m]
    :return: arc length of the projection (M,) [m] and signed lateral offset (M,) [m],
        positive to the left of the driving direction.
    """
    query = np.atleast_2d(query)
    a = points[:-1]  # (S, 2)
    d = points[1:] - a
    seg_len2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-12)
    rel = query[:, None, :] - a[None, :, :]  # (M, S, 2)
    # .clip(0, 1) and .sum(axis=-1) written out: the same numbers, at a fraction of the call cost.
    t = np.minimum(np.maximum(np.einsum("msj,sj->ms", rel, d) / seg_len2, 0.0), 1.0)
    foot = a[None] + t[..., None] * d[None]
    sq = (query[:, None, :] - foot) ** 2
    dist2 = sq[..., 0] + sq[..., 1]
    best = dist2.argmin(axis=1)
    rows = np.arange(len(query))
    cum = cumulative_length(points)
    seg_len = np.sqrt(seg_len2)
    s = cum[best] + t[rows, best] * seg_len[best]
    cross = d[best, 0] * rel[rows, best, 1] - d[best, 1] * rel[rows, best, 0]
    lateral = np.sign(cross) * np.sqrt(dist2[rows, best])
    # Beyond the ends the lateral offset is measured along the end segment's normal.
    return s, lateral


def offset_polyline(points: Polyline, offset: float | np.ndarray) -> Polyline:
    """Offset a polyline sideways, positive to the left [m]."""
    h = headings(points)
    normal = np.stack([-np.sin(h), np.cos(h)], axis=-1)
    return points + np.asarray(offset, dtype=float).reshape(-1, 1) * normal


def to_frame(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World points into the frame of ``pose = (x, y, heading)``: x forward, y left."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    rel = np.asarray(points, dtype=float) - pose[:2]
    return np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], axis=-1)


def from_frame(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Points in the frame of ``pose`` back into the world frame."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    p = np.asarray(points, dtype=float)
    return np.stack([pose[0] + c * p[..., 0] - s * p[..., 1], pose[1] + s * p[..., 0] + c * p[..., 1]], axis=-1)


def box_corners(xy: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Corners (K, 4, 2) of oriented boxes, counter-clockwise from front-left."""
    xy = np.atleast_2d(xy)
    heading = np.atleast_1d(heading)
    hl = np.atleast_1d(length)[:, None] / 2
    hw = np.atleast_1d(width)[:, None] / 2
    lx = np.stack([hl, -hl, -hl, hl], axis=1)[..., 0]
    ly = np.stack([hw, hw, -hw, -hw], axis=1)[..., 0]
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    return np.stack([xy[:, None, 0] + c * lx - s * ly, xy[:, None, 1] + s * lx + c * ly], axis=-1)


def footprint(body) -> np.ndarray:
    """Corners (4, 2) of a body's footprint (``position`` [m], ``heading`` [rad], ``LENGTH`` and
    ``WIDTH`` [m]), counter-clockwise from front-left, as :func:`box_corners` gives them."""
    return box_corners(body.position, body.heading, body.LENGTH, body.WIDTH)[0]


def bodies_overlap(a, b) -> bool:
    """Whether two bodies' footprints (see :func:`footprint`) overlap, touching included.

    The separating-axis test of :func:`polygons_overlap` written out for two rectangles in
    scalar math (the four axes are the bodies' own), for the pair checks run every step.
    """
    dx, dy = float(b.position[0] - a.position[0]), float(b.position[1] - a.position[1])
    ca, sa, cb, sb = math.cos(a.heading), math.sin(a.heading), math.cos(b.heading), math.sin(b.heading)
    la, wa, lb, wb = a.LENGTH / 2, a.WIDTH / 2, b.LENGTH / 2, b.WIDTH / 2
    for ux, uy in ((ca, sa), (-sa, ca), (cb, sb), (-sb, cb)):
        ra = la * abs(ca * ux + sa * uy) + wa * abs(-sa * ux + ca * uy)
        rb = lb * abs(cb * ux + sb * uy) + wb * abs(-sb * ux + cb * uy)
        if abs(dx * ux + dy * uy) > ra + rb:
            return False
    return True


def polygons_overlap(pa: np.ndarray, pb: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (vertices (N, 2) in order)."""
    for poly in (pa, pb):
        edges = np.concatenate([poly[1:], poly[:1]]) - poly
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        a = pa @ normals.T
        b = pb @ normals.T
        if np.any((a.max(axis=0) < b.min(axis=0)) | (b.max(axis=0) < a.min(axis=0))):
            return False
    return True


def hermite(p0: np.ndarray, h0: float, p1: np.ndarray, h1: float, step: float = 0.5) -> Polyline:
    """A cubic Hermite curve from pose (p0, h0) to pose (p1, h1), sampled about every ``step`` m."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    chord = float(np.linalg.norm(p1 - p0))
    k = chord * 1.0
    t0 = k * np.array([np.cos(h0), np.sin(h0)])
    t1 = k * np.array([np.cos(h1), np.sin(h1)])
    n = max(8, int(np.ceil(chord * 1.6 / step)))
    u = np.linspace(0.0, 1.0, n)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    curve = h00 * p0 + h10 * t0 + h01 * p1 + h11 * t1
    return resample_step(curve, step)


def interpolate_heading(points: Polyline, s: np.ndarray) -> np.ndarray:
    """Heading [rad] of the polyline segment at arc lengths ``s`` [m]."""
    cum = cumulative_length(points)
    i = np.clip(np.searchsorted(cum, np.asarray(s, dtype=float)) - 1, 0, len(points) - 2)
    d = points[i + 1] - points[i]
    return np.arctan2(d[..., 1], d[..., 0])
