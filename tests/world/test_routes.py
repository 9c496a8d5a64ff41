"""The route planner: metre-weighted, explicit lane ids, seeded sampling, continuous polylines."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from php_cli.world.builder import TownBuilder
from php_cli.world.routes import RoutePlanner
from php_cli.world.towns import get_town
from php_cli.world.towns.kit import chain, rounded


def _two_ways_town():
    """A start and a goal lane joined by one long detour lane or by three short straight lanes."""
    b = TownBuilder("two_ways")
    start = b.road("s0", "s1", np.array([[-50.0, 0.0], [0.0, 0.0]])).fwd[0]
    goal = b.road("g0", "g1", np.array([[200.0, 0.0], [250.0, 0.0]])).fwd[0]
    detour = np.concatenate(rounded([(0.0, 0.0), (0.0, 150.0), (200.0, 150.0), (200.0, 0.0)], 40.0))
    long_way = b.road("d0", "d1", detour).fwd[0]
    xs = np.linspace(0.0, 200.0, 4)
    short = [
        h.fwd[0]
        for h in chain(
            b,
            [np.array([[x0, 0.0], [x1, 0.0]]) for x0, x1 in zip(xs, xs[1:], strict=False)],
            ["p0", "p1", "p2", "p3"],
            1,
            0,
            13.9,
        )
    ]
    b.link(start, long_way)
    b.link(long_way, goal)
    b.link(start, short[0])
    b.link(short[-1], goal)
    return b.build(route_length=(100.0, 300.0)), start, goal, long_way, short


def test_planner_counts_metres_not_edges():
    town, start, goal, long_way, short = _two_ways_town()
    assert town.lane(long_way).length > 400.0
    route = RoutePlanner(town).plan(start, goal, start_s=10.0, end_s=20.0)
    assert route.lanes == [start, *short, goal]
    assert route.length == pytest.approx(40.0 + 200.0 + 20.0, abs=1.0)


def test_unreachable_goal():
    town, start, goal, _, _ = _two_ways_town()
    assert RoutePlanner(town).plan(goal, start) is None


@pytest.fixture(scope="module")
def city_routes():
    town = get_town("city")
    planner = RoutePlanner(town)
    rng = np.random.default_rng(7)
    return town, [planner.sample(rng) for _ in range(8)]


def test_route_lanes_are_successors_or_neighbours(city_routes):
    town, routes = city_routes
    for route in routes:
        assert all(isinstance(i, int) for i in route.lanes)
        for a, b in zip(route.lanes, route.lanes[1:], strict=False):
            rec = town.lane(a)
            assert b in rec.successors or b in (rec.left_neighbour, rec.right_neighbour)


def test_sampling_is_seeded_and_in_range(city_routes):
    town, routes = city_routes
    again = RoutePlanner(town)
    rng = np.random.default_rng(7)
    lo, hi = town.route_length
    for route in routes:
        twin = again.sample(rng)
        assert twin.lanes == route.lanes and twin.start_s == route.start_s and twin.end_s == route.end_s
        np.testing.assert_array_equal(twin.polyline, route.polyline)
        assert lo <= route.length <= hi + town.lane(route.lanes[-1]).length
    other = RoutePlanner(town).sample(np.random.default_rng(8))
    assert other.lanes != routes[0].lanes


def test_polyline_is_continuous_and_on_the_route(city_routes):
    town, routes = city_routes
    for route in routes:
        step = np.linalg.norm(np.diff(route.polyline, axis=0), axis=1)
        assert step.max() < 1.5
        assert np.sum(step) == pytest.approx(route.length)
        lanes = shapely.MultiLineString([town.lane(i).centre for i in route.lanes])
        far = max(lanes.distance(shapely.Point(p)) for p in route.polyline[::5])
        assert far < 2.0, "the polyline follows the route's lane centres"
        start = town.lane(route.lanes[0]).lane.position(route.start_s, 0.0)
        assert np.linalg.norm(route.polyline[0] - start) < 0.6


def test_waypoints_end_at_the_destination(city_routes):
    _, routes = city_routes
    wp = routes[0].waypoints(50.0)
    np.testing.assert_allclose(wp[-1], routes[0].polyline[-1])
    assert len(wp) == int(np.ceil(routes[0].length / 50.0))


def bow(p0, p1, length: float, n: int = 80) -> np.ndarray:
    """A circular arc from ``p0`` to ``p1`` bulging to the right, ``length`` metres long (> the chord)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    chord = np.linalg.norm(p1 - p0)
    lo, hi = 1e-9, np.pi - 1e-9  # half the arc's angle, x: sin(x) / x = chord / length
    for _ in range(100):
        x = (lo + hi) / 2
        lo, hi = (x, hi) if np.sin(x) / x > chord / length else (lo, x)
    radius = chord / (2 * np.sin(x))
    u = (p1 - p0) / chord
    right = np.array([u[1], -u[0]])
    centre = (p0 + p1) / 2 - right * radius * np.cos(x)
    a0 = np.arctan2(*(p0 - centre)[::-1])
    a = a0 + np.linspace(0.0, 2 * x, n)  # counter-clockwise around a centre left of the chord
    return centre + radius * np.stack([np.cos(a), np.sin(a)], -1)


def test_bow_has_the_length_asked_for():
    pts = bow((0.0, 0.0), (60.0, 5.0), 70.0)
    np.testing.assert_allclose(pts[[0, -1]], [[0.0, 0.0], [60.0, 5.0]], atol=1e-9)
    assert np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() == pytest.approx(70.0, abs=0.02)
    assert pts[:, 1].min() < -5.0  # bulging right of the way from p0 to p1


def test_planner_weighs_each_lane_by_its_metres_alone():
    """One 99 m lane against five lanes of 19.4 m (97 m): the five, because routes are metres, not
    metres plus something per lane (1 m per lane more would make the five cost 102 m against 100 m)."""
    b = TownBuilder("many_short")
    start = b.road("s0", "s1", np.array([[-50.0, 0.0], [0.0, 0.0]])).fwd[0]
    goal = b.road("g0", "g1", np.array([[97.0, 0.0], [147.0, 0.0]])).fwd[0]
    one = b.road("o0", "o1", bow((0.0, 0.0), (97.0, 0.0), 99.0)).fwd[0]
    xs = np.linspace(0.0, 97.0, 6)
    five = [h.fwd[0] for h in chain(b, [np.array([[x0, 0.0], [x1, 0.0]]) for x0, x1 in zip(xs, xs[1:], strict=False)],
                                    ["f0", "f1", "f2", "f3", "f4", "f5"], 1, 0, 13.9)]  # fmt: skip
    b.link(start, one)
    b.link(one, goal)
    b.link(start, five[0])
    b.link(five[-1], goal)
    town = b.build(route_length=(50.0, 300.0))
    assert town.lane(one).length == pytest.approx(99.0, abs=0.05)
    assert sum(town.lane(i).length for i in five) == pytest.approx(97.0, abs=1e-6)
    assert RoutePlanner(town).plan(start, goal).lanes == [start, *five, goal]


def _fork(extra: float):
    """A straight two-lane road (right lane 0, left lane 1, 100 m) and a goal lane 60 m ahead.

    From the right lane's end a lane ``extra`` metres longer than the left lane's way leads to the goal.
    """
    b = TownBuilder("fork")
    road = b.road("a", "b", np.array([[0.0, 0.0], [100.0, 0.0]]), lanes=2)
    right, left = road.fwd
    goal = b.road("g0", "g1", np.array([[160.0, 0.0], [210.0, 0.0]])).fwd[0]
    short = b.road("l0", "l1", bow((100.0, 1.75), (160.0, 0.0), 65.0)).fwd[0]
    long = b.road("r0", "r1", bow((100.0, -1.75), (160.0, 0.0), 65.0 + extra)).fwd[0]
    b.link(right, long)
    b.link(long, goal)
    b.link(left, short)
    b.link(short, goal)
    town = b.build(route_length=(50.0, 300.0))
    assert town.lane(right).left_neighbour == left
    assert town.lane(long).length - town.lane(short).length == pytest.approx(extra, abs=0.1)
    return town, right, left, short, long, goal


@pytest.mark.parametrize(("extra", "change"), [(10.0, False), (20.0, True)])
def test_a_lane_change_costs_15_metres(extra, change):
    """From the right lane: keep right and drive ``extra`` metres more, or change lanes (15 m) first."""
    town, right, left, short, long, goal = _fork(extra)
    route = RoutePlanner(town).plan(right, goal)
    assert route.lanes == ([right, left, short, goal] if change else [right, long, goal])


def test_a_lane_costs_its_own_length_not_its_successors():
    """A left bend of 150 degrees on a two-lane road: the outer (right) lane is 3.5 m x 2.618 rad = 9.2 m
    longer than the inner one. From the outer lane, a way 10.5 m longer than the inner lane's way
    costs 9.2 + 10.5 = 19.7 m more, against 15 m for changing to the inner lane: change lanes. (Costing
    each lane by its successor's length would not count the bend's lanes and keep right: 10.5 < 15.)"""
    b = TownBuilder("bend")
    theta, radius = np.radians(150.0), 40.0
    a = np.linspace(-np.pi / 2, -np.pi / 2 + theta, 120)
    ref = np.array([0.0, radius]) + radius * np.stack([np.cos(a), np.sin(a)], -1)  # from (0, 0) heading +x
    outer, inner = b.road("a", "b", ref, lanes=2).fwd
    heading = np.array([np.cos(theta), np.sin(theta)])
    side = np.array([heading[1], -heading[0]])  # the right of the road's end
    meet = ref[-1] + 60.0 * heading
    goal = b.road("g0", "g1", np.array([meet, meet + 50.0 * heading])).fwd[0]
    inner_way = b.road("i0", "i1", bow(ref[-1] - 1.75 * side, meet, 64.0)).fwd[0]
    outer_way = b.road("o0", "o1", bow(ref[-1] + 1.75 * side, meet, 74.5)).fwd[0]
    b.link(outer, outer_way)
    b.link(outer_way, goal)
    b.link(inner, inner_way)
    b.link(inner_way, goal)
    town = b.build(route_length=(50.0, 400.0))
    length = {i: town.lane(i).length for i in (outer, inner, outer_way, inner_way)}
    assert length[outer] - length[inner] == pytest.approx(3.5 * theta, abs=0.1)
    assert length[outer_way] - length[inner_way] == pytest.approx(10.5, abs=0.1)
    route = RoutePlanner(town).plan(outer, goal)
    assert route.lanes == [outer, inner, inner_way, goal]


def test_longest_route_runs_from_the_first_lanes_start_to_the_last_lanes_start():
    """Lanes of 10, 20 and 40 m end to end: the farthest a route reaches is 10 + 20 = 30 m."""
    b = TownBuilder("three")
    xs = [0.0, 10.0, 30.0, 70.0]
    chain(b, [np.array([[x0, 0.0], [x1, 0.0]]) for x0, x1 in zip(xs, xs[1:], strict=False)], ["a", "b", "c", "d"],
          1, 0, 13.9)  # fmt: skip
    town = b.build(route_length=(10.0, 50.0))
    assert RoutePlanner(town).longest_route_length() == pytest.approx(30.0)


def test_sampled_routes_keep_the_sampling_rules():
    """A sampled route starts on a non-junction lane over 20 m long, from 5 m into it to 15 m short of
    its end (5 m on a lane under 20 m of room), and ends on another non-junction lane, 30 to 80 % along
    it; its length lies in the town's range, plus at most the goal lane. (Sampled here, not in a
    fixture, so that mutmut's per-test selection sees this test reach ``sample``.)"""
    town = get_town("city")
    planner, rng = RoutePlanner(town), np.random.default_rng(11)
    lo, hi = town.route_length
    for route in (planner.sample(rng) for _ in range(8)):
        start, goal = town.lane(route.lanes[0]), town.lane(route.lanes[-1])
        assert not start.junction and start.length > 20.0
        assert 5.0 <= route.start_s <= max(5.0, start.length - 15.0)
        assert not goal.junction and route.lanes[-1] != route.lanes[0]
        assert 0.3 * goal.length <= route.end_s <= 0.8 * goal.length
        assert lo <= route.length <= hi + goal.length


def test_sampling_with_no_route_in_range_raises():
    """Lanes of 10, 20 and 40 m end to end: only the 40 m lane can start a route, and nothing follows it."""
    b = TownBuilder("three")
    xs = [0.0, 10.0, 30.0, 70.0]
    chain(b, [np.array([[x0, 0.0], [x1, 0.0]]) for x0, x1 in zip(xs, xs[1:], strict=False)], ["a", "b", "c", "d"],
          1, 0, 13.9)  # fmt: skip
    town = b.build(route_length=(10.0, 50.0))
    with pytest.raises(RuntimeError, match="town three: no route of 500-600 m found"):
        RoutePlanner(town).sample(np.random.default_rng(0), (500.0, 600.0), tries=5)
