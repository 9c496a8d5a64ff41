"""Small constructed towns, episodes and cars for the world tests."""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.world.builder import TownBuilder
from php_cli.world.driver import DriverParams, LanePath
from php_cli.world.grid import grid_town
from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.towns.kit import Layout
from php_cli.world.traffic import Car, TrafficConfig, build_claims, build_occupancy


@pytest.fixture(scope="session")
def small_grid():
    """Two signalised junctions 150 m apart on 1+1 roads, joined by loops (no crosswalks)."""
    return grid_town("small_grid", nx=2, ny=1, block=150.0, lanes=1, signalised=True, crosswalks=False)


@pytest.fixture(scope="session")
def walk_grid():
    """A 2x2 signalised grid with crosswalks and a pedestrian phase."""
    return grid_town("walk_grid", nx=2, ny=2, block=120.0, lanes=2, signalised=True, crosswalks=True)


def empty_episode(town, seed: int = 0, route=None) -> Episode:
    """An episode with no traffic and no walkers, for scenes built by hand."""
    cfg = EpisodeConfig(traffic=TrafficConfig(density=0.0), pedestrians=False)
    return Episode(town, seed, cfg, route=route)


def place(vehicle, xy, heading: float, speed: float = 0.0) -> None:
    vehicle.position = np.asarray(xy, dtype=float).copy()
    vehicle.heading = float(heading)
    vehicle.speed = float(speed)


@pytest.fixture(scope="session")
def t_junction():
    """One priority T-junction (1+1 roads; the east-west road has way), each arm ending in a U-turn."""
    b = TownBuilder("t_junction")
    lay = Layout(b)
    lay.node("T", (0.0, 0.0), "priority", 12.0, major=(0.0, 180.0))
    for name, xy in (("UW", (-120.0, 0.0)), ("UE", (120.0, 0.0)), ("US", (0.0, -120.0))):
        lay.node(name, xy, "uturn")
    lay.edge("UW", "T", lanes=1, back=1)
    lay.edge("T", "UE", lanes=1, back=1)
    lay.edge("T", "US", lanes=1, back=1)
    lay.build()
    return b.build(route_length=(100.0, 200.0))


@pytest.fixture(scope="session")
def small_roundabout():
    """A one-lane roundabout (ring radius 14 m) with three arms, each ending in a U-turn."""
    b = TownBuilder("small_roundabout")
    lay = Layout(b)
    lay.node("R", (0.0, 0.0), "roundabout", 26.0, ring=14.0)
    for name, xy in (("UE", (130.0, 0.0)), ("UN", (0.0, 130.0)), ("UW", (-130.0, 0.0))):
        lay.node(name, xy, "uturn")
        lay.edge("R", name, lanes=1, back=1)
    lay.build()
    return b.build(route_length=(100.0, 200.0))


def connector(town, start, end) -> int:
    """The junction lane whose centre line starts nearest ``start`` and ends nearest ``end`` [m]."""
    lanes = [r for r in town.lanes if r.junction]
    best = min(lanes, key=lambda r: np.linalg.norm(r.centre[0] - start) + np.linalg.norm(r.centre[-1] - end))
    return best.id


def add_car(ep: Episode, lanes: list[int], s: float, speed: float) -> Car:
    """A traffic car on ``lanes`` at ``s`` [m] on the first one, driving at ``speed`` [m/s]."""
    car = Car(ep.road, ep.town, LanePath(list(lanes), s), speed=speed, params=DriverParams())
    car.driver = ep.driver_for(car.params)
    car.serial = len(ep.traffic.cars)
    ep.traffic.cars.append(car)
    return car


def decide(ep: Episode, car: Car) -> float:
    """Run ``car``'s junction decision as in a step: inf once it has reserved or may go on."""
    vehicles = [*ep.traffic.cars, ep.ego]
    ep.reservations.update(vehicles, ep.t)
    occ = build_occupancy(ep.town, vehicles, [], [], ep.lights.state, ep.reservations)
    claims = build_claims(ep.town, vehicles)
    d = car.driver
    return d.junction_stop(car, car.path, occ, claims, d.next_passage(car, car.path, occ))
