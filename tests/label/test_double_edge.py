"""Constructed scenes with labels worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel, label_batch, label_scene, stack_labels, unstack_label
from php_cli.world.scene import AGENT_OBSTACLE, AGENT_PEDESTRIAN, SIGNAL_RED

CFG = LabelConfig()
X10 = np.linspace(-20.0, 40.0, 10)  # cross-sections of a lane spanning the whole BEV range along x


def row(label: DoubleEdgeLabel, lane_id: int) -> int:
    hit = np.flatnonzero(label.valid & (label.lane_id == lane_id))
    assert len(hit) == 1, f"lane {lane_id} not labelled once"
    return int(hit[0])


def half(a: np.ndarray) -> np.ndarray:
    """The left-edge half of a point-level attribute, after checking the right half equals it."""
    n = a.shape[-1] // 2
    np.testing.assert_array_equal(a[..., :n], a[..., n:])
    return a[..., :n]


@pytest.fixture
def two_way(sb):
    """Ego lane 10 and its right neighbour 11 run +x; 20 and 21 (left of the ego) run -x."""
    return [
        sb.lane(10, sb.straight((-50, 0), (100, 0))),
        sb.lane(11, sb.straight((-50, -3.5), (100, -3.5)), speed_limit=11.0),
        sb.lane(20, sb.straight((100, 3.5), (-50, 3.5))),
        sb.lane(21, sb.straight((100, 7.0), (-50, 7.0))),
    ]


def test_two_way_road_points_dir_and_order(sb, two_way):
    lb = label_scene(sb.scene(two_way, ego_lane=10), CFG)
    assert lb.points.shape == (30, 20, 2) and lb.points.dtype == np.float32
    assert lb.valid.tolist() == [True] * 4 + [False] * 26
    assert lb.lane_id[:4].tolist() == [10, 11, 20, 21]  # 11 and 20 tie at 3.5 m: by id
    assert lb.lane_id[4:].tolist() == [-1] * 26
    assert lb.dir[:4].tolist() == [1, 1, 0, 0]
    assert lb.int[:4].tolist() == [0, 0, 0, 0]
    np.testing.assert_allclose(lb.points[0, :10], np.stack([X10, np.full(10, 1.75)], -1), atol=1e-5)
    np.testing.assert_allclose(lb.points[0, 10:], np.stack([X10, np.full(10, -1.75)], -1), atol=1e-5)
    # Lane 20 runs -x: its points go from x = 40 to -20 and its left edge is the one nearer the ego.
    i = row(lb, 20)
    np.testing.assert_allclose(lb.points[i, :10], np.stack([X10[::-1], np.full(10, 1.75)], -1), atol=1e-5)
    np.testing.assert_allclose(lb.points[i, 10:], np.stack([X10[::-1], np.full(10, 5.25)], -1), atol=1e-5)
    assert (lb.occ[:4] == 1).all() and (lb.plan == 0).all()
    assert not lb.points[4:].any() and not lb.occ[4:].any()
    assert lb.speed == 13.0 and lb.signal == 0


def test_rotated_ego_sees_the_same_label(sb, two_way):
    """The label lives in the ego frame: rotating and moving the whole world changes nothing."""
    from php_cli.world import geometry as geo

    pose = np.array([12.0, -7.0, 0.7])
    moved = [dict(ln, centre=geo.from_frame(ln["centre"], pose)) for ln in two_way]
    a = label_scene(sb.scene(two_way, boxes=[(15, 0, 0.1, 5, 2)], ego_lane=10), CFG)
    b = label_scene(
        sb.scene(moved, boxes=[(*geo.from_frame(np.array([15.0, 0.0]), pose), 0.8, 5, 2)], ego=pose, ego_lane=10), CFG
    )
    np.testing.assert_array_equal(a.lane_id, b.lane_id)
    np.testing.assert_allclose(a.points, b.points, atol=1e-4)
    for key in ("valid", "int", "dir", "occ", "plan"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


def test_vehicle_ahead_occupies_exactly_its_cross_sections(sb, two_way):
    # Box covering x in [12.5, 17.5], y in [-1, 1]: of X10 only x = 13.33 lies inside.
    boxes = [(15.0, 0.0, 0.0, 5.0, 2.0)]
    lb = label_scene(sb.scene(two_way, boxes=boxes, ego_lane=10), CFG)
    assert half(lb.occ[0]).tolist() == [1, 1, 1, 1, 1, 0, 1, 1, 1, 1]
    assert (lb.occ[1:4] == 1).all()  # the neighbours' cross-sections miss the box


def test_pedestrian_and_obstacle_occupy(sb, two_way):
    # A pedestrian at x = 26.7 on lane 11 (y in [-5.25, -1.75]); an obstacle across lanes 20 and 21 at x = -6.7.
    boxes = [(26.7, -3.0, 1.2, 0.6, 0.6, AGENT_PEDESTRIAN), (-6.7, 5.0, np.pi / 2, 4.0, 0.5, AGENT_OBSTACLE)]
    lb = label_scene(sb.scene(two_way, boxes=boxes, ego_lane=10), CFG)
    assert half(lb.occ[row(lb, 11)]).tolist() == [1, 1, 1, 1, 1, 1, 1, 0, 1, 1]
    assert half(lb.occ[row(lb, 10)]).tolist() == [1] * 10
    # Lanes 20/21 run -x, so x = -6.67 is their cross-section 7.
    assert half(lb.occ[row(lb, 20)]).tolist() == [1, 1, 1, 1, 1, 1, 1, 0, 1, 1]
    assert half(lb.occ[row(lb, 21)]).tolist() == [1, 1, 1, 1, 1, 1, 1, 0, 1, 1]


STRIP = LabelConfig(occupancy="strip")
# Strips of X10's sections: half-way lines at -16.67, -10, -3.33, 3.33, 10, 16.67, 23.33, 30, 36.67,
# so strip 6 is x in [16.67, 23.33] and strip 7 [23.33, 30].


def test_a_walker_between_two_sections_occupies_its_strip(sb, two_way):
    # A walker 0.6 m square at x = 23.0 on lane 10: between sections 20.0 and 26.67, so no section line meets
    # it, and it lies wholly inside strip 6 (no strip edge meets it either).
    boxes = [(23.0, 0.0, 0.0, 0.6, 0.6, AGENT_PEDESTRIAN)]
    assert half(label_scene(sb.scene(two_way, boxes=boxes, ego_lane=10), CFG).occ[0]).tolist() == [1] * 10
    lb = label_scene(sb.scene(two_way, boxes=boxes, ego_lane=10), STRIP)
    assert half(lb.occ[0]).tolist() == [1, 1, 1, 1, 1, 1, 0, 1, 1, 1]
    assert (lb.occ[1:4] == 1).all()


def test_strips_meet_a_box_across_their_boundary(sb, two_way):
    # x in [23.2, 23.8] straddles the half-way line at 23.33: strips 6 and 7.
    walker = [(23.5, 0.0, 0.0, 0.6, 0.6, AGENT_PEDESTRIAN)]
    assert half(label_scene(sb.scene(two_way, boxes=walker, ego_lane=10), STRIP).occ[0]).tolist() == [
        1, 1, 1, 1, 1, 1, 0, 0, 1, 1
    ]  # fmt: skip
    # The car of the section test, x in [12.5, 17.5]: section 5 (13.33) as a line; strips 5 [10, 16.67] and 6.
    car = [(15.0, 0.0, 0.0, 5.0, 2.0)]
    lb = label_scene(sb.scene(two_way, boxes=car, ego_lane=10), STRIP)
    assert half(lb.occ[0]).tolist() == [1, 1, 1, 1, 1, 0, 0, 1, 1, 1]
    assert (lb.occ[1:4] == 1).all()  # y in [-1, 1] stays off the neighbours' strips (|y| >= 1.75)


@pytest.fixture
def junction(sb):
    """Approach 1 (+x, ends at the stop line x = 18), left-turn connector 2 (radius 10) to exit 3 (+y),
    straight connector 4 across the junction, and a cross street 5 (+y) not in the junction."""
    turn = sb.arc((18, 10), 10.0, -np.pi / 2, 0.0)
    return dict(
        lanes=[
            sb.lane(1, sb.straight((-60, 0), (18, 0))),
            sb.lane(2, turn, junction=True, speed_limit=8.0),
            sb.lane(3, sb.straight((28, 10), (28, 80))),
            sb.lane(4, sb.straight((18, 0), (38, 0)), junction=True),
            sb.lane(5, sb.straight((45, -40), (45, 80))),
        ],
        path=sb.join(sb.straight((1, 0), (18, 0)), turn, sb.straight((28, 10), (28, 60))),
    )


def test_junction_int_and_plan_through_a_turn(sb, junction):
    from php_cli.world import geometry as geo

    sc = sb.scene(junction["lanes"], ego=(1.0, 0.0, 0.0), ego_lane=1, route=[1, 2, 3], plan_path=junction["path"])
    lb = label_scene(sc, CFG)
    assert sorted(lb.lane_id[lb.valid].tolist()) == [1, 2, 3, 4]  # lane 5 is at x = 44 (ego frame): out of range
    assert [int(lb.int[row(lb, i)]) for i in (1, 2, 3, 4)] == [0, 1, 0, 1]
    # Approach clipped to world x in [-19, 18]: cross-sections at -19 + 37 k / 9; the path starts at x = 1.
    i1 = row(lb, 1)
    np.testing.assert_allclose(lb.points[i1, :10, 0], np.linspace(-19, 18, 10) - 1.0, atol=1e-4)
    assert half(lb.plan[i1]).tolist() == [0, 0, 0, 0, 0, 1, 1, 1, 1, 1]
    assert half(lb.plan[row(lb, 2)]).tolist() == [1] * 10
    # The path's first 40 m end on the exit at y_end; the exit's cross-sections are at y = 10 + 20 k / 9.
    y_end = 10.0 + (40.0 - geo.cumulative_length(sc.plan_path[sc.plan_path[:, 1] <= 10.0])[-1])
    assert 16.7 < y_end < 18.8
    assert half(lb.plan[row(lb, 3)]).tolist() == [1, 1, 1, 1, 0, 0, 0, 0, 0, 0]
    assert half(lb.plan[row(lb, 4)]).tolist() == [0] * 10  # overlaps the path's start but is not on the route
    assert lb.speed == 13.0


def test_plan_follows_a_lane_change(sb):
    """The path leaves lane A (y = 0) for its left neighbour B (y = 3.5) between x = 8 and 22."""
    lanes = [
        sb.lane(1, sb.straight((-10, 0), (100, 0))),
        sb.lane(2, sb.straight((-10, 3.5), (100, 3.5))),
        sb.lane(3, sb.straight((-10, -3.5), (100, -3.5))),
    ]
    x = np.arange(0.0, 80.0, 0.25)
    y = np.where(x < 8, 0.0, np.where(x > 22, 3.5, 1.75 * (1 - np.cos(np.pi * (x - 8) / 14))))
    lb = label_scene(sb.scene(lanes, ego_lane=1, route=[1, 2], plan_path=np.stack([x, y], -1)), CFG)
    # Cross-sections at x = -10 + 50 k / 9 = -10, -4.4, 1.1, 6.7, 12.2, 17.8, 23.3, 28.9, 34.4, 40;
    # the path is at y = 0.73 at x = 12.2 and y = 2.77 at x = 17.8, and its 40 m end at x ~ 39.5.
    assert half(lb.plan[row(lb, 1)]).tolist() == [0, 0, 1, 1, 1, 0, 0, 0, 0, 0]
    assert half(lb.plan[row(lb, 2)]).tolist() == [0, 0, 0, 0, 0, 1, 1, 1, 1, 0]
    assert half(lb.plan[row(lb, 3)]).tolist() == [0] * 10


def test_waiting_at_a_red_light_still_plans(sb):
    lanes = [
        sb.lane(1, sb.straight((-60, 0), (10, 0)), speed_limit=12.5),
        sb.lane(2, sb.straight((10, 0), (30, 0)), junction=True),
        sb.lane(3, sb.straight((30, 0), (100, 0))),
    ]
    stop = [(10.0, 0.0, 0.0, 0.2, 3.5, AGENT_OBSTACLE)]  # the red light's obstacle on the stop line
    sc = sb.scene(
        lanes,
        boxes=stop,
        ego_lane=1,
        route=[1, 2, 3],
        plan_path=sb.straight((0, 0), (60, 0)),
        signal=SIGNAL_RED,
        ego_speed=0.0,
        target=(55.0, 0.0),
    )
    lb = label_scene(sc, CFG)
    assert lb.signal == 3 and lb.speed == 12.5
    np.testing.assert_array_equal(lb.target_point, np.array([55.0, 0.0], np.float32))
    for lane_id in (1, 2, 3):
        assert half(lb.plan[row(lb, lane_id)]).any()
    # The stop-line obstacle sits at the approach's last cross-section and the connector's first.
    assert half(lb.occ[row(lb, 1)])[-1] == 0 and half(lb.occ[row(lb, 2)])[0] == 0


def test_speed_falls_back_to_the_route_then_zero(sb, two_way):
    assert label_scene(sb.scene(two_way, ego_lane=99, route=[99, 11, 10]), CFG).speed == 11.0
    assert label_scene(sb.scene(two_way, ego_lane=-1), CFG).speed == 0.0


def test_more_lanes_than_nd_keeps_the_nearest(sb):
    offsets = [(-1) ** k * 3.5 * ((k + 1) // 2) for k in range(15)]  # 0, -3.5, 3.5, -7, 7, ...
    lanes = [sb.lane(100 + k, sb.straight((-50, y), (100, y))) for k, y in enumerate(offsets)]
    cfg = LabelConfig(nd=5)
    lb = label_scene(sb.scene(lanes[::-1]), cfg)
    assert lb.valid.all()
    assert lb.lane_id.tolist() == [100, 101, 102, 103, 104]


def test_the_piece_nearest_the_ego_is_kept(sb):
    """A U-shaped lane crosses the box twice: at y = -10 near x = 40, and back along y = 20."""
    centre = sb.join(
        sb.straight((35, -10), (60, -10)),
        sb.arc((60, 5), 15.0, -np.pi / 2, np.pi / 2),
        sb.straight((60, 20), (-10, 20)),
    )
    lb = label_scene(sb.scene([sb.lane(7, centre)]), CFG)
    assert lb.num_valid == 1 and lb.dir[0] == 0
    np.testing.assert_allclose(lb.points[0, :10, 1], 18.25, atol=1e-4)
    np.testing.assert_allclose(lb.points[0, 10:, 1], 21.75, atol=1e-4)
    np.testing.assert_allclose(lb.points[0, :10, 0], np.linspace(40, -10, 10), atol=1e-4)


@pytest.mark.parametrize("ego_heading", [0.0, 0.7, -2.5])
def test_dir_is_a_heading_within_90_degrees_of_the_egos(sb, ego_heading):
    """Straight 20 m lanes at 0, +-85, +-95, 105 and 175 degrees to the ego's heading: dir = 1 up to 90."""
    angles = [0.0, 85.0, -85.0, 95.0, -95.0, 105.0, 175.0]
    c, s = np.cos(ego_heading), np.sin(ego_heading)
    ego_xy = np.array([3.0, -4.0])
    lanes = []
    for k, deg in enumerate(angles):
        centre = np.array([15.0, -24.0 + 8.0 * k])  # ego frame, inside the BEV box
        u = np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg))])
        ends = [centre - 10.0 * u, centre + 10.0 * u]
        world = [ego_xy + np.array([c * x - s * y, s * x + c * y]) for x, y in ends]
        lanes.append(sb.lane(k, sb.straight(*world)))
    lb = label_scene(sb.scene(lanes, ego=(*ego_xy, ego_heading)), CFG)
    dirs = {int(i): int(d) for i, d, v in zip(lb.lane_id, lb.dir, lb.valid, strict=True) if v}
    assert dirs == {0: 1, 1: 1, 2: 1, 3: 0, 4: 0, 5: 0, 6: 0}


def test_dir_of_a_lane_at_exactly_90_degrees_is_0(sb):
    # The labeller's rule (label/double_edge.py): dir = 1 for a heading difference *under* 90 degrees. In an
    # axis-aligned town an ego heading +x meets lanes along +y and -y whose heading has an x component of exactly 0.
    lanes = [sb.lane(0, sb.straight((15.0, -10.0), (15.0, 10.0))), sb.lane(1, sb.straight((25.0, 10.0), (25.0, -10.0)))]
    lb = label_scene(sb.scene(lanes, ego=(0.0, 0.0, 0.0)), CFG)
    assert lb.num_valid == 2 and not lb.dir[lb.valid].any()


def test_tiny_and_absent_lanes(sb):
    lanes = [sb.lane(1, sb.straight((39.6, 0), (50, 0))), sb.lane(2, np.array([[0.0, 0.0]]))]
    lb = label_scene(sb.scene(lanes), CFG)  # 0.4 m in view is under min_length; one point is no lane
    assert lb.num_valid == 0 and lb.equals(DoubleEdgeLabel.empty(CFG))
    assert label_scene(sb.scene([]), CFG).num_valid == 0


def test_batch_stacks_frames_first(sb, two_way):
    scenes = [sb.scene(two_way, ego_lane=10), sb.scene(two_way, boxes=[(15, 0, 0, 5, 2)], signal=2)]
    batch = label_batch(scenes, CFG)
    shapes = {k: (v.shape, v.dtype.name) for k, v in batch.items()}
    assert shapes == {
        "points": ((2, 30, 20, 2), "float32"),
        "valid": ((2, 30), "bool"),
        "lane_id": ((2, 30), "int32"),
        "int": ((2, 30), "uint8"),
        "dir": ((2, 30), "uint8"),
        "occ": ((2, 30, 20), "uint8"),
        "plan": ((2, 30, 20), "uint8"),
        "speed": ((2,), "float32"),
        "signal": ((2,), "int8"),
        "target_point": ((2, 2), "float32"),
    }
    for i, sc in enumerate(scenes):
        assert unstack_label(batch, i).equals(label_scene(sc, CFG))
    assert stack_labels([], CFG)["points"].shape == (0, 30, 20, 2)
