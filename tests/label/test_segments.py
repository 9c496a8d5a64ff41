"""Segment clipping against boxes, checked on cases by hand and against shapely."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from php_cli.label.segments import clip_to_box, quad_box_pairs_hit, segments_hit_boxes
from php_cli.world import geometry as geo

LO, HI = np.array([0.0, 0.0]), np.array([10.0, 5.0])


def test_clip_cases():
    p0 = np.array([[-5.0, 2.0], [2.0, 1.0], [2.0, -1.0], [12.0, 2.0], [0.0, 0.0], [5.0, 5.0], [-1.0, 6.0]])
    p1 = np.array([[15.0, 2.0], [8.0, 1.0], [2.0, 10.0], [20.0, 2.0], [0.0, 0.0], [5.0, 9.0], [11.0, -6.0]])
    t0, t1 = clip_to_box(p0, p1, LO, HI)
    np.testing.assert_allclose(t0[:3], [0.25, 0.0, 1 / 11])
    np.testing.assert_allclose(t1[:3], [0.75, 1.0, 6 / 11])
    assert t0[3] > t1[3]  # parallel, outside
    assert t0[4] <= t1[4]  # a point on the corner touches
    assert t0[5] == t1[5] == 0.0  # starts on the boundary, leaves at once
    assert t0[6] <= t1[6]  # a diagonal crossing


boxes = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-np.pi, np.pi), st.floats(0.2, 6), st.floats(0.2, 3))


@settings(max_examples=50, deadline=None)
@given(
    segs=st.lists(st.tuples(*[st.floats(-8, 8)] * 4), min_size=1, max_size=20),
    bxs=st.lists(boxes, min_size=1, max_size=5),
)
def test_hits_agree_with_shapely(segs, bxs):
    s = np.array(segs)
    b = np.array(bxs)
    hit = segments_hit_boxes(s[:, :2], s[:, 2:], b[:, :2], b[:, 2], b[:, 3], b[:, 4])
    lines = shapely.linestrings(s.reshape(-1, 2, 2))
    for grow, implies in ((1e-7, lambda ref: ~hit | ref), (-1e-7, lambda ref: hit | ~ref)):
        polys = shapely.polygons(geo.box_corners(b[:, :2], b[:, 2], b[:, 3] + grow, b[:, 4] + grow))
        ref = shapely.intersects(lines[:, None], polys[None, :])
        assert implies(ref).all()


def trapezoid(cx: float, cy: float, heading: float, length: float, back: float, front: float) -> np.ndarray:
    """A strip-like convex quad (4, 2): half-widths ``back`` and ``front`` across a ``length`` along ``heading``."""
    d = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-d[1], d[0]])
    c = np.array([cx, cy])
    return np.array([c + back * n, c + length * d + front * n, c + length * d - front * n, c - back * n])


quads = st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(-np.pi, np.pi), st.floats(0.1, 8), st.floats(0.1, 3),
                  st.floats(0.1, 3))  # fmt: skip


@settings(max_examples=50, deadline=None)
@given(pairs=st.lists(st.tuples(quads, boxes), min_size=1, max_size=20))
def test_quad_hits_agree_with_shapely(pairs):
    q = np.array([trapezoid(*a) for a, _ in pairs])
    b = np.array([bx for _, bx in pairs])
    hit = quad_box_pairs_hit(q, b[:, :2], b[:, 2], b[:, 3], b[:, 4])
    shapes = shapely.polygons(q)
    for grow, implies in ((1e-7, lambda ref: ~hit | ref), (-1e-7, lambda ref: hit | ~ref)):
        polys = shapely.polygons(geo.box_corners(b[:, :2], b[:, 2], b[:, 3] + grow, b[:, 4] + grow))
        assert implies(shapely.intersects(shapes, polys)).all()


def test_quad_hits_by_hand():
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    flat = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 0.0], [0.0, 0.0]])  # no area: a segment on y = 0
    point = np.zeros((4, 2))
    q = np.stack([square, square[::-1], square, flat, flat, point])
    centre = np.array([[2.0, 2.0], [2.0, 2.0], [6.0, 2.0], [2.0, 2.0], [2.0, 0.5], [2.0, 2.0]])
    # boxes 1 x 1 (0.5 x 0.5 for the last two flat cases), unrotated
    size = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    hit = quad_box_pairs_hit(q, centre, np.zeros(6), size, size)
    # inside (either corner order), beside, above a flat quad, touching it (y in [0, 1]), far from a point
    assert hit.tolist() == [True, True, False, False, True, False]
