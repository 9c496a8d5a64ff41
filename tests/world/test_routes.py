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
