"""Traffic around the ego: spawning, removal, safe spawn speeds and places, crash clearing."""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.world import geometry as geo
from php_cli.world.grid import grid_town
from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.towns import get_town
from php_cli.world.traffic import TrafficConfig, boxes_overlap, build_claims, build_occupancy

from .conftest import add_car, empty_episode


def test_cars_live_in_a_radius_around_the_ego():
    cfg = EpisodeConfig(traffic=TrafficConfig(density=1.0 / 20.0))
    ep = Episode(get_town("city"), 3, cfg)
    assert ep.traffic.cars, "the radius is filled at the start"
    start = {c.serial for c in ep.traffic.cars}
    origin = ep.ego.position.copy()
    for _ in range(600):
        ep.step()
        for c in ep.traffic.cars:
            assert np.linalg.norm(c.position - ep.ego.position) <= cfg.traffic.despawn + 1.0
    assert np.linalg.norm(ep.ego.position - origin) > 100.0, "the ego moved on"
    now = {c.serial for c in ep.traffic.cars}
    assert start - now, "cars left behind were removed"
    assert now - start, "new cars appeared ahead"


def test_new_cars_appear_away_from_the_ego_and_can_stop_in_time():
    cfg = EpisodeConfig(traffic=TrafficConfig(density=1.0 / 15.0))
    ep = Episode(get_town("suburb"), 4, cfg)
    town = ep.town
    seen = {c.serial for c in ep.traffic.cars}
    for _ in range(400):
        ep.step()
        for c in ep.traffic.cars:
            if c.serial in seen:
                continue
            seen.add(c.serial)
            assert np.linalg.norm(c.position - ep.ego.position) >= cfg.traffic.spawn_min - 1.0
            # Whatever lies ahead on its first lane (a stop line, another car), it can stop for it.
            rec = town.lane(c.path.lanes[0])
            room = rec.length - c.path.s if rec.signal is not None else np.inf
            for o in [*ep.traffic.cars, ep.ego]:
                if o is not c and o.path.lanes[0] == c.path.lanes[0] and o.path.s > c.path.s:
                    room = min(room, o.path.s - c.path.s - o.LENGTH)
            if np.isfinite(room):
                assert c.speed <= np.sqrt(max(0.0, 5.0 * (room - 6.0))) + 0.3
    assert len(seen) > len(ep.traffic.cars), "cars came and went"


def test_crashed_cars_are_cleared():
    ep = Episode(get_town("suburb"), 5)
    a, b = ep.traffic.cars[:2]
    b.position = a.position.copy()
    b.heading = a.heading
    assert boxes_overlap(a, b)
    ep.traffic.detect_crashes(ep.t)
    assert a.crashed_at is not None and b.crashed_at is not None
    assert ep.traffic.crash_events == 1
    for _ in range(int(ep.traffic.cfg.clear_after / ep.cfg.dt) + 2):
        ep.step()
    assert a not in ep.traffic.cars and b not in ep.traffic.cars


def test_no_car_spawns_inside_the_stopping_distance_of_a_vehicle_behind_it():
    # A fast two-lane road: the ego at 25 m/s needs about (25^2 - v^2) / (2 * 2.5) m to brake down
    # to a new car's speed v (the issue's `highway` collision 1.5 s after the start).
    town = grid_town(
        "fast_pair", nx=2, ny=1, block=600.0, lanes=2, signalised=False, crosswalks=False, speed_limit=30.0
    )
    brake, margin = 2.5, 6.0  # [m/s^2], [m]: TrafficConfig's spawn_decel and spawn_margin
    checked = 0
    for seed in range(6):
        ep = Episode(town, seed, EpisodeConfig(traffic=TrafficConfig(density=1.0 / 12.0), pedestrians=False))
        ep.ego.speed = 25.0
        old = list(ep.traffic.cars)
        ep.traffic.cars = old[: len(old) // 2]  # room for new cars, some of them near the ego's route
        kept = set(map(id, ep.traffic.cars))
        ep.traffic.populate(ep.ego, ep.route.polyline, initial=False)
        new = [c for c in ep.traffic.cars if id(c) not in kept]
        followers = [(ep.ego, ep.route.polyline)] + [(c, c.path.polyline(town)[0]) for c in ep.traffic.cars]
        for car in new:
            for other, line in followers:
                if other is car:
                    continue
                s_o, _ = geo.project(line, other.position[None])
                s_c, lat = geo.project(line, car.position[None])
                if abs(lat[0]) > 1.0 or s_c[0] <= s_o[0]:
                    continue  # not ahead on that vehicle's way
                gap = s_c[0] - s_o[0] - (other.LENGTH + car.LENGTH) / 2
                need = max(0.0, other.speed**2 - car.speed**2) / (2 * brake) + margin
                assert gap >= need - 0.5, (seed, gap, need)
                checked += 1
    assert checked >= 3, "some new cars were ahead of a vehicle on its way"


@pytest.mark.parametrize(("behind", "ramp_s", "ramp_speed"), [(25.0, 12.0, 2.0), (40.0, 12.0, 0.5)])
def test_a_car_on_a_diverging_ramp_stays_a_leader_until_it_is_beside_the_main_lane(behind, ramp_s, ramp_speed):
    # `highway`'s off-ramp lane 66 leaves main lane 36 at the same point, (-3.5, 430), and bends
    # away gently: its centre is 2 m to the side only after 29 m. A slow ramp car there is in the
    # way of a main-lane car closing from behind (the NPC crash found on seed 2, episode 200000).
    town = get_town("highway")
    main, ramp = 36, 66
    assert np.allclose(town.lane(ramp).centre[0], town.lane(main).centre[0])
    before = next(r.id for r in town.lanes if main in r.successors)
    assert ramp in town.lane(before).successors
    ep = empty_episode(town)
    # Both crashed before ramp cars counted beyond 10 m: closing at 14-15.5 m/s from 30-50 m
    # back needs 2.4-3.1 m/s^2 of braking, within IDM's reach.
    add_car(ep, [ramp, *town.lane(ramp).successors], ramp_s, ramp_speed)
    fast = add_car(ep, [before, main, *town.lane(main).successors], town.lane(before).length - behind, 16.0)
    slowest = 16.0
    for step in range(100):  # 10 s: the ramp car is well beside the main lane by then
        cars = ep.traffic.cars
        occ = build_occupancy(town, cars, [], [], ep.lights.state, ep.reservations)
        ep.traffic.act(occ, build_claims(town, cars), step * 0.1, fast.position, step)
        ep.traffic.step(0.1)
        ep.traffic.detect_crashes(step * 0.1)
        slowest = min(slowest, fast.speed)
    assert ep.traffic.crash_events == 0
    assert slowest < 10.0, "the main-lane car slowed down behind the ramp car"
    assert fast.path.s > 50.0 or fast.path.lanes[0] != main, "and went on once it was beside"


class _Box:
    def __init__(self, x: float, y: float, heading: float, length: float = 4.6, width: float = 1.9) -> None:
        self.position, self.heading, self.LENGTH, self.WIDTH = np.array([x, y]), heading, length, width


def test_bodies_overlap_is_the_separating_axis_test_of_the_two_footprints():
    # By hand, 4.6 x 1.9 m cars: side by side they touch at 1.9 m between centres and are apart
    # at 1.95; nose to tail at 4.6 and 4.65; a car turned 90 degrees in front touches at
    # 2.3 + 0.95 = 3.25 m and is apart at 3.3 m.
    a = _Box(0.0, 0.0, 0.0)
    assert geo.bodies_overlap(a, _Box(0.0, 1.9, 0.0)) and not geo.bodies_overlap(a, _Box(0.0, 1.95, 0.0))
    assert geo.bodies_overlap(a, _Box(4.6, 0.0, 0.0)) and not geo.bodies_overlap(a, _Box(4.65, 0.0, 0.0))
    assert geo.bodies_overlap(a, _Box(3.25, 0.0, np.pi / 2)) and not geo.bodies_overlap(a, _Box(3.3, 0.0, np.pi / 2))
    # Corner first: turned by -atan(0.95 / 2.3), a car's rear-right corner points straight at the
    # first car along -x, the half diagonal hypot(2.3, 0.95) from its centre; 0.1 m inside the
    # first car's front (x = 2.3) they overlap, 0.1 m short of it they do not.
    diag, turn = float(np.hypot(2.3, 0.95)), -float(np.arctan2(0.95, 2.3))
    assert geo.bodies_overlap(a, _Box(2.3 + diag - 0.1, 0.0, turn))
    assert not geo.bodies_overlap(a, _Box(2.3 + diag + 0.1, 0.0, turn))
    rng = np.random.default_rng(3)
    for _ in range(2000):
        b = _Box(*rng.uniform(-5, 5, 2), rng.uniform(-4, 4), rng.uniform(0.4, 5), rng.uniform(0.4, 2.5))
        c = _Box(0.0, 0.0, rng.uniform(-4, 4), rng.uniform(0.4, 5), rng.uniform(0.4, 2.5))
        assert geo.bodies_overlap(b, c) == geo.polygons_overlap(geo.footprint(b), geo.footprint(c))


def test_a_driver_far_behind_its_path_start_still_drives(small_grid):
    """An agent can take the ego far from the lanes its expert tracks (``php eval`` on routes42-034
    with the php agent): the path's first lane then starts beyond every horizon, and the driver
    sees nothing on it, rather than failing. With the road clear it accelerates."""
    ep = empty_episode(small_grid)
    rec = next(r for r in small_grid.lanes if not r.junction and r.length > 50.0)
    car = add_car(ep, [rec.id], s=-200.0, speed=5.0)
    vehicles = [*ep.traffic.cars, ep.ego]
    occ = build_occupancy(small_grid, vehicles, [], [], ep.lights.state, ep.reservations)
    claims = build_claims(small_grid, vehicles)
    assert car.path.ahead(small_grid, 100.0) == []
    steer, acc = car.driver.controls(car, car.path, occ, claims)
    assert np.isfinite(steer) and acc > 0.0
