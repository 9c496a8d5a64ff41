"""Small constructed towns and episodes for the world tests."""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.world.grid import grid_town
from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.traffic import TrafficConfig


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
