"""Segment clipping against boxes, checked on cases by hand and against shapely."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from php_cli.label.segments import clip_to_box, segments_hit_boxes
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
