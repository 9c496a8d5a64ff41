"""Light phases, stopping at red and going at green, and pedestrian phases."""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.world.lights import PED_CLEAR, PED_WALK, LightController, phase_state, walk_state
from php_cli.world.routes import RoutePlanner
from php_cli.world.scene import SIGNAL_GREEN, SIGNAL_RED, SIGNAL_YELLOW
from php_cli.world.town import SignalPlan
from tests.world.conftest import empty_episode


def test_phase_cycle_order():
    plan = SignalPlan(junction=0, groups=2, green=10.0, yellow=3.0, all_red=2.0)
    lamps = [phase_state(plan, 0, t, ped_phase=False) for t in np.arange(0.0, 30.0, 0.5)]
    # Group 0: 10 s green, 3 s yellow, then red for the rest of the 30 s cycle.
    assert lamps[:20] == [SIGNAL_GREEN] * 20
    assert lamps[20:26] == [SIGNAL_YELLOW] * 6
    assert lamps[26:] == [SIGNAL_RED] * 34
    other = [phase_state(plan, 1, t, ped_phase=False) for t in np.arange(0.0, 30.0, 0.5)]
    # The two groups are never green or yellow together.
    assert all(a == SIGNAL_RED or b == SIGNAL_RED for a, b in zip(lamps, other, strict=True))
    assert other[30:50] == [SIGNAL_GREEN] * 20


def test_pedestrian_phase_holds_all_vehicles_red():
    plan = SignalPlan(junction=0, groups=2, green=10.0, yellow=3.0, all_red=2.0)
    for t in np.arange(30.0, 30.0 + PED_WALK + PED_CLEAR, 0.5):
        assert phase_state(plan, 0, t, True) == SIGNAL_RED
        assert phase_state(plan, 1, t, True) == SIGNAL_RED
    assert walk_state(plan, 31.0)[0] and not walk_state(plan, 5.0)[0]


def test_vectorised_lights_match_phase_state(walk_grid):
    ep = empty_episode(walk_grid)
    lc: LightController = ep.lights
    # At the simulator's 0.1 s steps, as an episode asks: the lamps are recomputed only where
    # one changes, and a change missed or seen late fails here.
    for t in np.arange(0.0, 200.0, 0.1):
        lc.update(float(t))
        ref = [phase_state(lc._plan(h.junction), h.group, float(t), lc.ped[h.junction]) for h in lc.heads]
        assert np.array_equal(lc.state, np.array(ref, np.int8))


def route_through_light(town):
    """A route from 60 m before a signalised stop line through the junction."""
    head = town.signal_heads[0]
    approach = town.lane(head.lanes[0])
    nxt = approach.successors[0]
    after = town.lane(nxt).successors[0]
    return RoutePlanner(town).build([approach.id, nxt, after], approach.length - 60.0, 30.0), head


def test_ego_stops_at_red_and_goes_at_green(small_grid):
    route, head = route_through_light(small_grid)
    ep = empty_episode(small_grid, route=route)
    lights = ep.lights
    lights.update = lambda t: None  # hold the lamps by hand
    lights.state[:] = SIGNAL_RED
    line = head.position
    direction = np.array([np.cos(head.heading), np.sin(head.heading)])
    for _ in range(250):  # 25 s at red
        ep.step()
        front = ep.ego.position + direction * ep.ego.LENGTH / 2
        assert np.dot(front - line, direction) < 0.0, "crossed the stop line at red"
    assert ep.ego.speed < 0.1
    gap = -np.dot(ep.ego.position + direction * ep.ego.LENGTH / 2 - line, direction)
    assert 0.0 < gap < 4.0  # waiting right at the line
    assert ep.monitor.inf.red_light == 0
    lights.state[:] = SIGNAL_GREEN
    for _ in range(150):
        ep.step()
        if ep.done:
            break
    assert np.dot(ep.ego.position - line, direction) > 5.0, "did not go at green"
    assert ep.monitor.inf.red_light == 0


def test_traffic_never_runs_red(walk_grid):
    """Over a busy minute, no traffic car's front crosses a stop line while it is red."""
    ep = empty_episode(walk_grid, seed=5)
    ep.traffic.density = 1.0 / 25.0
    ep.traffic.populate(ep.ego, ep.route.polyline[:60], initial=True)
    heads = walk_grid.signal_heads
    prev = {}
    crossings = 0
    for _ in range(600):
        red = ep.lights.state.copy()
        ep.step()
        for c in ep.traffic.cars:
            front = c.position + np.array([np.cos(c.heading), np.sin(c.heading)]) * c.LENGTH / 2
            for h in heads:
                d = np.array([np.cos(h.heading), np.sin(h.heading)])
                side = float(np.dot(front - h.position, d))
                rel = front - h.position
                lateral = abs(float(d[0] * rel[1] - d[1] * rel[0]))
                key = (c.serial, h.id)  # not id(c): ids of removed cars are reused
                if key in prev and prev[key] < 0.0 <= side and lateral < h.width / 2 and red[h.id] == SIGNAL_RED:
                    crossings += 1
                prev[key] = side
    assert crossings == 0


def test_conflict_maps_belong_to_their_town():
    """A town built after another was garbage collected gets its own conflicts (ids are reused)."""
    import gc

    from php_cli.world.conflicts import conflicts_of
    from php_cli.world.grid import grid_town

    for _ in range(3):
        a = grid_town("a", nx=2, ny=1, lanes=1, crosswalks=False)
        assert conflicts_of(a).town is a
        del a
        gc.collect()
        b = grid_town("b", nx=2, ny=2, lanes=2, crosswalks=False)
        assert conflicts_of(b).town is b
        del b
        gc.collect()


class _Car:
    LENGTH, WIDTH = 4.6, 1.9

    def __init__(self, xy, heading: float = 0.0) -> None:
        self.position, self.heading = np.asarray(xy, float), heading


def test_a_walker_holds_rather_than_step_into_a_passing_car():
    # A car at the origin heading +x covers x in [-2.3, 2.3], y in [-0.95, 0.95]. A walker heading
    # +y looks 0.5 m ahead: from y = -1.6 that spot is 0.15 m from the car's side (under the 0.5 m
    # clearance), so it holds; from y = -2.2 the spot is 0.75 m away, so it walks on, as it does
    # beside a car turned 90 degrees (its side then at x = 0.95, the spot 1.05 m from it).
    from php_cli.world.pedestrians import Pedestrian

    def walk(start, cars):
        w = Pedestrian(None, np.array(start, float), np.array([start[0], 10.0]), 1.5, None)
        w.step(0.1, cars)
        return float(w.position[1] - start[1])

    car = _Car((0.0, 0.0))
    assert walk((0.0, -1.6), [car]) == 0.0
    assert walk((0.0, -2.2), [car]) == pytest.approx(0.15)
    assert walk((0.0, -1.6), []) == pytest.approx(0.15)
    assert walk((2.0, -1.6), [_Car((0.0, 0.0), np.pi / 2)]) == pytest.approx(0.15)
