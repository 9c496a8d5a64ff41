"""The world's shortcuts give the answers of the plain computations they stand in for.

Each test does the plain computation by brute force (every lane, every spawn point, every
walker) and checks that the shortcut (a grid, a bounding box, a distance cut) loses nothing.
"""

from __future__ import annotations

import numpy as np

from php_cli.world import geometry as geo
from php_cli.world.sim import Episode
from php_cli.world.traffic import build_occupancy


def random_points_on_roads(town, n: int, seed: int) -> np.ndarray:
    """Points within 3 m of random lane centre vertices: on, beside and between lanes."""
    rng = np.random.default_rng(seed)
    centres = np.concatenate([r.centre for r in town.lanes])
    pick = centres[rng.integers(len(centres), size=n)]
    return pick + rng.uniform(-3.0, 3.0, size=(n, 2))


def test_lanes_under_is_every_lane_whose_surface_holds_the_point(walk_grid):
    """Against every lane's own centre line: the lanes within half their width (plus the margin)
    of the point, and not before their start or past their end."""
    net = walk_grid.network
    margin = 0.3
    seen = 0
    for p in random_points_on_roads(walk_grid, 400, seed=1):
        expected = set()
        for rec in walk_grid.lanes:
            s, lat = geo.project(rec.centre, p[None])
            if abs(lat[0]) <= rec.width / 2 + margin and -margin <= s[0] <= rec.length + margin:
                expected.add(rec.id)
        ids, _, _ = net.lanes_under(p, margin=margin)
        assert set(ids.tolist()) == expected, p
        seen += len(expected) > 1
    assert seen > 20  # junctions, where connectors overlap, were among the points


def test_locate_within_keeps_the_entries_of_the_lanes_that_close(walk_grid):
    net = walk_grid.network
    for p in random_points_on_roads(walk_grid, 300, seed=2):
        ids, s, lat, h = net.locate(p)
        near = np.abs(lat) <= 2.0
        ids2, s2, lat2, h2 = net.locate(p, within=2.0)
        assert ids2.tolist() == ids[near].tolist()
        assert np.array_equal(s2, s[near]) and np.array_equal(lat2, lat[near]) and np.array_equal(h2, h[near])


def test_spawn_points_near_are_every_point_within_the_radius(walk_grid):
    ep = Episode(walk_grid, 3)
    tr = ep.traffic
    for centre in random_points_on_roads(walk_grid, 100, seed=3):
        idx, d = tr._points_near(centre)
        full = np.linalg.norm(tr._pts - centre[None], axis=1)
        want = np.flatnonzero(full < tr.cfg.radius)
        assert sorted(idx.tolist()) == want.tolist()
        assert np.allclose(d, full[idx])


def test_window_bounds_hold_the_window(walk_grid):
    ep = Episode(walk_grid, 4)
    checked = 0
    for _ in range(200):
        ep.step()
        for car in ep.traffic.cars:
            path = car.path
            for s0, s1 in ((path.s - 2.0, path.s + 40.0), (path.s + 5.0, path.s + 6.0), (-3.0, 500.0)):
                win, _ = path.window(walk_grid, s0, s1)
                (lx, ly), (hx, hy) = path.window_bounds(walk_grid, s0, s1)
                assert (win[:, 0] >= lx).all() and (win[:, 0] <= hx).all()
                assert (win[:, 1] >= ly).all() and (win[:, 1] <= hy).all()
                checked += 1
    assert checked > 500


def test_walker_gap_is_the_nearest_walker_on_the_path(walk_grid):
    """Against projecting every walker on the path's window: the first one within the car's half
    width plus a metre, more than a car's half length plus 2 m ahead."""
    ep = Episode(walk_grid, 5)
    found = 0
    for _ in range(600):
        ep.step()
        if not ep.walkers.walkers:
            continue
        vehicles = [*ep.traffic.cars, ep.ego]
        occ = build_occupancy(
            walk_grid, vehicles, ep.walkers.walkers, ep.lights.walls, ep.lights.state, ep.reservations
        )
        for car in ep.traffic.cars:
            horizon = 40.0
            poly, _ = car.path.window(walk_grid, car.path.s - 2.0, car.path.s + horizon)
            s_c, lat = geo.project(poly, occ.walker_xy)
            hit = (np.abs(lat) < car.WIDTH / 2 + 1.0) & (s_c > 2.0 + car.LENGTH / 2)
            far = np.linalg.norm(occ.walker_xy - car.position[None], axis=1) >= horizon + 5.0
            hit &= ~far
            want = float(s_c[hit].min() - 2.0 - car.LENGTH / 2 - 1.0) if hit.any() else np.inf
            assert car.driver._walker_gap(car, car.path, occ, horizon) == want
            found += want < np.inf
    assert found > 0  # some car had a walker in its way
