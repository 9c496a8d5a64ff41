"""Each infraction detector on a constructed scene."""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.objects import Obstacle

from php_cli.world.driver import DriverParams, LanePath
from php_cli.world.infractions import REPEAT_WINDOW, InfractionMonitor, Infractions
from php_cli.world.pedestrians import Pedestrian
from php_cli.world.scene import SIGNAL_GREEN, SIGNAL_RED
from php_cli.world.traffic import Car
from tests.world.conftest import empty_episode, place


def straight_lane(town):
    """A long non-junction lane of the town and a point 40 m along it."""
    rec = max((r for r in town.lanes if not r.junction), key=lambda r: r.length)
    return rec, rec.lane.position(40.0, 0.0), rec.lane.heading_at(40.0)


def test_collision_kinds_and_repeat_window(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    car = Car(ep.road, small_grid, LanePath([rec.id], 42.0), speed=0.0, params=DriverParams())
    walker = Pedestrian(ep.road, xy + np.array([0.5, 0.0]), xy + np.array([10.0, 0.0]), 1.0, None)
    post = Obstacle(ep.road, xy + np.array([-1.0, 0.5]))
    assert mon.check_collisions(ep.ego, [car, walker, post], t=0.0) == ["vehicle", "pedestrian", "static"]
    assert mon.inf.collisions == {"vehicle": 1, "pedestrian": 1, "static": 1}
    # The same actors again within the window count once.
    assert mon.check_collisions(ep.ego, [car, walker, post], t=1.0) == []
    # Touching on every step keeps renewing the window: one collision however long it lasts.
    for k in range(1, 80):
        assert mon.check_collisions(ep.ego, [car], t=1.0 + 0.1 * k) == []
    # Apart for longer than the window, then hit again: a second collision.
    assert mon.check_collisions(ep.ego, [car], t=9.0 + REPEAT_WINDOW + 0.1) == ["vehicle"]
    assert mon.inf.collisions["vehicle"] == 2


def test_no_collision_when_apart(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    car = Car(ep.road, small_grid, LanePath([rec.id], 40.0 + 5.0), speed=0.0, params=DriverParams())  # 0.2 m gap
    assert mon.check_collisions(ep.ego, [car], t=0.0) == []


def head_and_approach(town):
    head = town.signal_heads[0]
    lane = town.lane(head.lanes[0])
    return head, lane


def cross_stop_line(town, state: int) -> int:
    ep = empty_episode(town)
    head, lane = head_and_approach(town)
    ep.lights.state[:] = SIGNAL_GREEN
    ep.lights.state[head.id] = state
    s0 = lane.length - 4.0
    place(ep.ego, lane.lane.position(s0, 0.0), lane.lane.heading_at(s0), speed=5.0)
    mon = InfractionMonitor(town, ep.route, ep.ego)
    for k in range(1, 8):  # front bumper moves from 1.6 m before the line to beyond it
        s = s0 + k
        place(ep.ego, lane.lane.position(s, 0.0), lane.lane.heading_at(s), speed=5.0)
        mon.check_red_light(ep.ego, ep.lights, t=0.1 * k)
    return mon.inf.red_light


def test_red_light_detected_only_at_red(small_grid):
    assert cross_stop_line(small_grid, SIGNAL_RED) == 1
    assert cross_stop_line(small_grid, SIGNAL_GREEN) == 0


def test_off_lane_and_wrong_way(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    # Drive 10 m along the lane: fine.
    for k in range(1, 11):
        place(ep.ego, rec.lane.position(40.0 + k, 0.0), h)
        assert mon.check_lane(ep.ego) == "ok"
    # The same lane, driven against its direction: wrong way (one-lane-each-way road, so the
    # lane to the left runs the other way, but the ego is on this lane's surface only).
    for k in range(1, 6):
        place(ep.ego, rec.lane.position(50.0 - k, 0.0), h + np.pi)
        assert mon.check_lane(ep.ego) == "wrong_way"
    # Far from every lane: off-lane.
    far = np.array(small_grid.network.bounds[1]) + 200.0
    place(ep.ego, far, h)
    assert mon.check_lane(ep.ego) == "off_lane"
    assert np.isclose(mon.inf.wrong_way_m, 5.0, atol=0.05)
    assert mon.inf.off_lane_m > 100.0
    score = mon.inf.score()
    expected = 1.0 - (mon.inf.off_lane_m + mon.inf.wrong_way_m) / mon.inf.driven_m
    assert np.isclose(score, expected)


def test_route_progress_and_deviation(small_grid):
    ep = empty_episode(small_grid, seed=3)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    poly = ep.route.polyline
    for k in range(0, min(80, len(poly)), 5):
        place(ep.ego, poly[k], 0.0)
        mon.update_progress(ep.ego)
    assert 70.0 <= mon.progress <= 80.5
    assert not mon.deviated
    # Jumping back along the route never lowers progress.
    place(ep.ego, poly[10], 0.0)
    mon.update_progress(ep.ego)
    assert mon.progress >= 70.0
    place(ep.ego, poly[80] + np.array([0.0, 45.0]), 0.0)
    mon.update_progress(ep.ego)
    assert mon.deviated


def test_infraction_score_penalties():
    inf = Infractions()
    inf.collisions["vehicle"] = 1
    inf.collisions["pedestrian"] = 1
    inf.red_light = 1
    assert np.isclose(inf.score(), 0.6 * 0.5 * 0.7)


def test_lanes_within_matches_a_scan_of_every_segment(small_grid):
    """The grid look-up finds exactly the lanes a scan of all segments finds."""
    net = small_grid.network
    rng = np.random.default_rng(0)
    lo, hi = net.bounds
    for _ in range(100):
        p = rng.uniform(lo - 30.0, hi + 30.0)
        r = float(rng.uniform(1.0, 150.0))
        scan = np.unique(net.seg_lane[np.linalg.norm(net.seg_a - p[None], axis=1) < r])
        assert np.array_equal(net.lanes_within(p, r), scan)


def test_collision_kind_of_each_body(small_grid):
    from php_cli.world.infractions import collision_kind

    ep = empty_episode(small_grid)
    rec, xy, _h = straight_lane(small_grid)
    car = Car(ep.road, small_grid, LanePath([rec.id], 42.0), speed=0.0, params=DriverParams())
    walker = Pedestrian(ep.road, xy, xy + np.array([5.0, 0.0]), 1.0, None)
    assert [collision_kind(o) for o in (car, ep.ego, walker, Obstacle(ep.road, xy))] == [
        "vehicle", "vehicle", "pedestrian", "static"
    ]
