"""Traffic around the ego: spawning, removal, safe spawn speeds, crash clearing."""

from __future__ import annotations

import numpy as np

from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.towns import get_town
from php_cli.world.traffic import TrafficConfig, boxes_overlap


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
