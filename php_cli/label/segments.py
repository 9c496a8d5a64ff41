"""Batched segment clipping (Liang-Barsky) against axis-aligned and oriented boxes.

A segment is ``p0 + t (p1 - p0)`` for ``t`` in [0, 1]; its part inside a box is one
interval ``[t0, t1]`` (empty when ``t0 > t1``) because boxes are convex. Boxes are
closed: a segment touching a box's boundary intersects it.
"""

from __future__ import annotations

import numpy as np


def _clip(a: tuple, b: tuple, lo: tuple, hi: tuple) -> tuple[np.ndarray, np.ndarray]:
    """:func:`clip_to_box` on coordinate components ``(x, y)`` (numpy reductions over a last axis of 2 are slow)."""
    t0 = t1 = None
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        for axis in (0, 1):
            d = b[axis] - a[axis]
            # A segment parallel to a slab: a vanishing d sends both slab crossings to
            # -inf/+inf when it starts inside the slab, and to the same infinity outside.
            d = np.where(d == 0, 1e-300, d)
            ta = (lo[axis] - a[axis]) / d
            tb = (hi[axis] - a[axis]) / d
            enter, leave = np.minimum(ta, tb), np.maximum(ta, tb)
            t0 = np.maximum(enter, 0.0) if t0 is None else np.maximum(t0, enter)
            t1 = np.minimum(leave, 1.0) if t1 is None else np.minimum(t1, leave)
    return t0, t1


def clip_to_box(p0: np.ndarray, p1: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parameter interval of each segment inside the box ``lo <= p <= hi``.

    :param p0: segment starts (..., 2) [m]
    :param p1: segment ends (..., 2) [m]
    :param lo: box minimum corner (2,) or broadcastable to (..., 2) [m]
    :param hi: box maximum corner, likewise [m]
    :return: ``t0``, ``t1`` (...,); the segment misses the box where ``t0 > t1``
    """
    lo, hi = np.asarray(lo), np.asarray(hi)
    return _clip((p0[..., 0], p0[..., 1]), (p1[..., 0], p1[..., 1]), (lo[..., 0], lo[..., 1]), (hi[..., 0], hi[..., 1]))


def _hit(
    p0: np.ndarray, p1: np.ndarray, centre: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray
) -> np.ndarray:
    """Whether segments ``p0``-``p1`` (..., 2) intersect oriented boxes; all arguments broadcast together."""
    c, s = np.cos(heading), np.sin(heading)

    def local(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rx = p[..., 0] - centre[..., 0]
        ry = p[..., 1] - centre[..., 1]
        return c * rx + s * ry, c * ry - s * rx

    hl, hw = length / 2, width / 2
    t0, t1 = _clip(local(p0), local(p1), (-hl, -hw), (hl, hw))
    return t0 <= t1


def segments_hit_boxes(
    p0: np.ndarray,
    p1: np.ndarray,
    centre: np.ndarray,
    heading: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
) -> np.ndarray:
    """Which segments intersect which oriented boxes.

    :param p0: segment starts (M, 2) [m]
    :param p1: segment ends (M, 2) [m]
    :param centre: box centres (A, 2) [m]
    :param heading: box headings (A,) [rad], in the segments' frame
    :param length: box lengths along the heading (A,) [m]
    :param width: box widths (A,) [m]
    :return: (M, A) bool
    """
    return _hit(p0[:, None], p1[:, None], centre[None], heading, length, width)


def segment_box_pairs_hit(
    p0: np.ndarray,
    p1: np.ndarray,
    centre: np.ndarray,
    heading: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
) -> np.ndarray:
    """Whether segment ``k`` intersects box ``k``, for each pair ``k`` (arguments as in
    :func:`segments_hit_boxes`, one row per pair: (K, 2) and (K,)); (K,) bool."""
    return _hit(p0, p1, centre, heading, length, width)


def quad_box_pairs_hit(
    quads: np.ndarray,
    centre: np.ndarray,
    heading: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
) -> np.ndarray:
    """Whether convex quadrilateral ``k`` meets oriented box ``k``, for each pair ``k``; (K,) bool.

    Two convex shapes meet when an edge of one crosses the other (an edge of the quad
    intersects the box, which covers a quad inside the box too) or when one holds the other
    whole: a box inside the quad holds its centre. Closed shapes, as the segment tests.

    :param quads: (K, 4, 2) [m], corners in order around the quad (either sense)
    :param centre: box centres (K, 2) [m]; ``heading``, ``length``, ``width`` (K,) as in
        :func:`segments_hit_boxes`
    """
    hit = np.zeros(len(quads), bool)
    side = []  # per edge: which side of it the box's centre lies on (the sign of a cross product)
    for i in range(4):
        a, b = quads[:, i], quads[:, (i + 1) % 4]
        hit |= _hit(a, b, centre, heading, length, width)
        side.append((b[:, 0] - a[:, 0]) * (centre[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (centre[:, 0] - a[:, 0]))
    side = np.stack(side)  # the centre is inside the quad when it is on one side of all four edges
    x, y = quads[..., 0], quads[..., 1]
    area2 = (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)  # shoelace, twice the area
    inside = ((side >= 0).all(axis=0) | (side <= 0).all(axis=0)) & (area2 != 0)  # a flat quad holds no box
    return hit | inside
