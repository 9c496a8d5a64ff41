"""Property tests of the labeller on random lanes, agents and ego poses."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import event, given, settings
from hypothesis import strategies as st

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import label_scene
from php_cli.world import geometry as geo

CFG = LabelConfig()
finite = dict(allow_nan=False, allow_infinity=False)


def lane_centre(x0: float, y0: float, h0: float, length: float, curvature: float) -> np.ndarray:
    s = np.linspace(0.0, length, max(2, int(np.ceil(length)) + 1))
    if curvature == 0.0:
        return np.stack([x0 + s * np.cos(h0), y0 + s * np.sin(h0)], -1)
    h = h0 + curvature * s
    return np.stack([x0 + (np.sin(h) - np.sin(h0)) / curvature, y0 - (np.cos(h) - np.cos(h0)) / curvature], -1)


lane_params = st.tuples(
    st.floats(-60, 60, **finite),  # start x [m]
    st.floats(-60, 60, **finite),  # start y [m]
    st.floats(-np.pi, np.pi, **finite),  # heading [rad]
    st.floats(3, 120, **finite),  # length [m]
    st.one_of(st.just(0.0), st.floats(1e-3, 0.04, **finite), st.floats(-0.04, -1e-3, **finite)),  # curvature [1/m]
    st.floats(2.5, 4.5, **finite),  # width [m]
    st.booleans(),  # junction
)
box_params = st.tuples(
    st.floats(-30, 50, **finite),  # x in the ego frame [m]
    st.floats(-35, 35, **finite),  # y
    st.floats(-np.pi, np.pi, **finite),  # heading relative to the ego
    st.floats(0.5, 6, **finite),  # length
    st.floats(0.5, 3, **finite),  # width
    st.integers(0, 2),  # kind
)
ego_params = st.tuples(st.floats(-10, 10, **finite), st.floats(-10, 10, **finite), st.floats(-np.pi, np.pi, **finite))


@st.composite
def worlds(draw):
    params = draw(st.lists(lane_params, min_size=1, max_size=12))
    ids = draw(st.lists(st.integers(0, 10_000), min_size=len(params), max_size=len(params), unique=True))
    ego = np.array(draw(ego_params))
    boxes = []
    for x, y, h, length, width, kind in draw(st.lists(box_params, max_size=8)):
        wx, wy = geo.from_frame(np.array([x, y]), ego)
        boxes.append((wx, wy, h + ego[2], length, width, kind))
    lanes = [
        dict(id=i, centre=lane_centre(*p[:5]), width=p[5], junction=p[6], speed_limit=10.0, curvature=p[4])
        for i, p in zip(ids, params, strict=True)
    ]
    n_route = draw(st.integers(0, len(lanes)))
    route = [ln["id"] for ln in lanes[:n_route]]
    path = np.concatenate([ego[None, :2], *(ln["centre"] for ln in lanes[:n_route])]) if n_route else None
    perm_lanes = draw(st.permutations(range(len(lanes))))
    perm_boxes = draw(st.permutations(range(len(boxes))))
    return dict(lanes=lanes, boxes=boxes, ego=ego, route=route, path=path, perm_lanes=perm_lanes, perm_boxes=perm_boxes)


def make(sb, w, lanes=None, boxes=None):
    lanes = w["lanes"] if lanes is None else lanes
    boxes = w["boxes"] if boxes is None else boxes
    clean = [{k: v for k, v in ln.items() if k != "curvature"} for ln in lanes]
    return sb.scene(clean, boxes=boxes, ego=w["ego"], route=w["route"], plan_path=w["path"])


@settings(max_examples=50, deadline=None)
@given(w=worlds())
def test_label_invariants(sb, w):
    sc = make(sb, w)
    lb = label_scene(sc, CFG)
    n, nh = lb.num_valid, CFG.points_per_edge
    event(f"labelled lanes: {min(n, 4)}, occupied: {(lb.occ[:n] == 0).any()}, planned: {lb.plan.any()}")
    x_min, y_min, x_max, y_max = CFG.bev_range
    assert lb.valid.tolist() == [True] * n + [False] * (CFG.nd - n)
    pts = lb.points[:n]
    assert (pts[..., 0] >= x_min).all() and (pts[..., 0] <= x_max).all()
    assert (pts[..., 1] >= y_min).all() and (pts[..., 1] <= y_max).all()
    np.testing.assert_array_equal(lb.occ[:, :nh], lb.occ[:, nh:])
    np.testing.assert_array_equal(lb.plan[:, :nh], lb.plan[:, nh:])
    assert not lb.plan[:n][~np.isin(lb.lane_id[:n], w["route"])].any()

    by_id = {ln["id"]: ln for ln in w["lanes"]}
    for i in range(n):
        ln = by_id[int(lb.lane_id[i])]
        centre = geo.to_frame(ln["centre"].astype(np.float32).astype(float), w["ego"])
        left, right = pts[i, :nh].astype(float), pts[i, nh:].astype(float)
        for edge in (left, right):  # both edges advance along the lane
            s, _ = geo.project(centre, edge)
            assert (np.diff(s) > 0).all(), s
        gap = np.linalg.norm(left - right, axis=1)
        tol = 1e-3 if ln["curvature"] == 0.0 else 0.03 * ln["width"]
        np.testing.assert_allclose(gap, ln["width"], atol=tol)
        _, lateral = geo.project(centre, left)  # the left edge is left of the centre
        assert (lateral > 0).all()
        assert lb.int[i] == ln["junction"]

    # Every lane wholly inside the range with enough length is labelled (there are fewer than nd).
    for ln in w["lanes"]:
        c = geo.to_frame(ln["centre"], w["ego"])
        margin = ln["width"] / 2 + 1e-3
        inside = (c[:, 0] >= x_min + margin).all() and (c[:, 0] <= x_max - margin).all()
        inside &= (c[:, 1] >= y_min + margin).all() and (c[:, 1] <= y_max - margin).all()
        if inside and geo.cumulative_length(c)[-1] >= CFG.min_length + 1e-3:
            assert ln["id"] in lb.lane_id[:n]

    # occ agrees with shapely, up to boxes grown or shrunk by a micrometre.
    if n and w["boxes"]:
        a = sc.agents
        corners = lambda grow: geo.to_frame(  # noqa: E731
            geo.box_corners(a.xy.astype(float), a.heading.astype(float), a.length + grow, a.width + grow), w["ego"]
        )
        lines = shapely.linestrings(np.stack([pts[:, :nh].reshape(-1, 2), pts[:, nh:].reshape(-1, 2)], 1))
        big = shapely.polygons(corners(2e-6))
        small = shapely.polygons(corners(-2e-6))
        occupied = lb.occ[:n, :nh].reshape(-1) == 0
        hit_big = shapely.intersects(lines[:, None], big[None]).any(1)
        hit_small = shapely.intersects(lines[:, None], small[None]).any(1)
        assert not (occupied & ~hit_big).any() and not (hit_small & ~occupied).any()


@settings(max_examples=50, deadline=None)
@given(w=worlds())
def test_label_ignores_listing_order(sb, w):
    lb = label_scene(make(sb, w), CFG)
    lanes = [w["lanes"][i] for i in w["perm_lanes"]]
    boxes = [w["boxes"][i] for i in w["perm_boxes"]]
    assert label_scene(make(sb, w, lanes=lanes), CFG).equals(lb)
    assert label_scene(make(sb, w, boxes=boxes), CFG).equals(lb)
