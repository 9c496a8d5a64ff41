"""Episodes: determinism, the expert reaching its destination, the ego's actuator limits."""

from __future__ import annotations

import numpy as np

from php_cli.world.sim import Episode
from php_cli.world.towns import get_town


def trace(town, seed: int, steps: int) -> np.ndarray:
    ep = Episode(town, seed)
    rows = []
    for _ in range(steps):
        ep.step()
        cars = sorted((float(c.position[0]), float(c.position[1]), float(c.speed)) for c in ep.traffic.cars)
        rows.append(
            [ep.ego.position[0], ep.ego.position[1], ep.ego.heading, ep.ego.speed, len(cars), *np.ravel(cars)[:30]]
        )
    width = max(len(r) for r in rows)
    return np.array([r + [np.nan] * (width - len(r)) for r in rows])


def test_same_town_and_seed_reproduce_the_episode_exactly(walk_grid):
    a = trace(walk_grid, 7, 200)
    b = trace(walk_grid, 7, 200)
    assert np.array_equal(a, b, equal_nan=True)
    c = trace(walk_grid, 8, 200)
    assert a.shape != c.shape or not np.array_equal(a, c, equal_nan=True)


def test_determinism_in_a_real_town_across_processes():
    """A fresh process (new towns, new caches) gives the same episode bit for bit."""
    import subprocess
    import sys

    code = (
        "import numpy as np;from php_cli.world.sim import Episode;from php_cli.world.towns import get_town;"
        "ep=Episode(get_town('suburb'),11);[ep.step() for _ in range(150)];"
        "print(repr(ep.ego.position.tolist()), len(ep.traffic.cars), repr(ep.route.lanes))"
    )
    out = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        for _ in range(2)
    ]
    assert out[0] == out[1] and out[0].strip()


def test_expert_completes_a_route_cleanly(walk_grid):
    ep = Episode(walk_grid, 2)
    out = ep.run(max_steps=6000)
    assert out["completed"], out
    assert sum(out["collisions"].values()) == 0
    assert out["red_light"] == 0 and out["wrong_way_m"] == 0.0 and out["off_lane_m"] == 0.0
    assert out["RC"] > 99.0


def test_ego_actuator_limits():
    ep = Episode(get_town("suburb"), 0)
    ep.ego.speed = 1.0
    ep.step({"steering": 3.0, "acceleration": 50.0})
    assert ep.last_action["steering"] == np.pi / 4
    assert ep.last_action["acceleration"] == 3.0
    for _ in range(20):
        ep.step({"steering": -3.0, "acceleration": -50.0})
        assert ep.last_action["steering"] == -np.pi / 4
        assert ep.last_action["acceleration"] >= -6.0
        assert ep.ego.speed >= 0.0
    assert ep.ego.speed == 0.0
