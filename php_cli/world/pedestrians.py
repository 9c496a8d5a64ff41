"""Pedestrians crossing at the crosswalks of signalised junctions while their walk signal is on.

A walker starts at one kerb in the first seconds of the junction's pedestrian phase
(every vehicle approach is red then) and walks straight to the other kerb; vehicles
see walkers on their path as leaders and wait for them, and a walker holds rather than
step into a vehicle (a car still clearing the junction when the phase starts).
"""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import RoadObject

from php_cli.world.lights import PED_WALK
from php_cli.world.scene import AGENT_OBSTACLE, AGENT_PEDESTRIAN, AGENT_VEHICLE
from php_cli.world.town import Crosswalk, Town

START_WINDOW = 3.0  # walkers only step off the kerb in the first seconds of the walk signal [s]
STEP_LOOK = 0.5  # a walker looks this far ahead of its feet before stepping on [m]
STEP_CLEARANCE = 0.5  # ... and holds while a vehicle's body is this close to that spot [m]
STEP_CANDIDATES = (
    8.0  # only vehicles within this (|dx| + |dy|) of the walker are checked: a car's half diagonal is 2.5 [m]
)


def clearance_to_bodies(point: np.ndarray, vehicles: list) -> float:
    """Distance [m] from ``point`` (2,) to the nearest vehicle footprint (0 inside one; inf with none)."""
    if not vehicles:
        return np.inf
    xy = np.array([v.position for v in vehicles], float)
    h = np.array([v.heading for v in vehicles], float)
    rel = point[None, :] - xy
    along = np.abs(rel[:, 0] * np.cos(h) + rel[:, 1] * np.sin(h))
    across = np.abs(-rel[:, 0] * np.sin(h) + rel[:, 1] * np.cos(h))
    half_l = np.array([v.LENGTH / 2 for v in vehicles])
    half_w = np.array([v.WIDTH / 2 for v in vehicles])
    return float(np.min(np.hypot(np.maximum(along - half_l, 0.0), np.maximum(across - half_w, 0.0))))


class Pedestrian(RoadObject):
    LENGTH = 0.5
    WIDTH = 0.6
    HEIGHT = 1.75

    def __init__(self, road, start: np.ndarray, end: np.ndarray, speed: float, crosswalk: Crosswalk) -> None:
        d = end - start
        super().__init__(road, start, float(np.arctan2(d[1], d[0])), speed)
        self.end = np.asarray(end, float)
        self.crosswalk = crosswalk
        self.done = False

    def step(self, dt: float, vehicles: list = ()) -> None:
        """Walk on toward the far kerb, unless that would be into a vehicle (``vehicles`` near it):
        a walker holds while a car passes, as it would at a kerb, rather than walk into its side."""
        d = self.end - self.position
        dist = float(np.linalg.norm(d))
        if vehicles and clearance_to_bodies(self.position + d / max(dist, 1e-6) * STEP_LOOK, vehicles) < STEP_CLEARANCE:
            return
        if dist <= self.speed * dt:
            self.position = self.end.copy()
            self.done = True
        else:
            self.position = self.position + d / dist * self.speed * dt


def body_kind(obj) -> int:
    """AGENT_* of a body on the road: a walker, a vehicle (anything that drives) or an obstacle."""
    if isinstance(obj, Pedestrian):
        return AGENT_PEDESTRIAN
    return AGENT_VEHICLE if isinstance(obj, Vehicle) else AGENT_OBSTACLE


class Pedestrians:
    """The walkers of one episode, near the ego."""

    def __init__(self, town: Town, road, rng: np.random.Generator, radius: float = 90.0, rate: float = 0.6) -> None:
        self.town = town
        self.road = road
        self.rng = rng
        self.radius = radius
        self.rate = rate  # mean walkers per crosswalk and walk phase
        self.walkers: list[Pedestrian] = []
        self._started: dict[int, bool] = {}
        self._mid = np.array([(cw.start + cw.end) / 2 for cw in town.crosswalks], float).reshape(-1, 2)

    def update(self, lights, ego_xy: np.ndarray, dt: float, vehicles: list = ()) -> None:
        """Start walkers at the crosswalks near the ego whose walk phase begins, and step every
        walker (``vehicles``: every vehicle of the scene, which walkers do not walk into)."""
        near = np.flatnonzero(np.linalg.norm(self._mid - ego_xy[None], axis=1) < self.radius + 40.0)
        for k in near:
            cw = self.town.crosswalks[k]
            mid = self._mid[k]
            if not lights.ped.get(cw.junction):
                continue  # walkers only cross under a pedestrian phase
            walk, left = lights.walk(cw.junction)
            fresh = walk and left > PED_WALK - START_WINDOW
            if walk and fresh and not self._started.get(cw.id) and np.linalg.norm(mid - ego_xy) < self.radius:
                self._started[cw.id] = True
                for _ in range(int(self.rng.poisson(self.rate))):
                    a, b = (cw.start, cw.end) if self.rng.random() < 0.5 else (cw.end, cw.start)
                    across = b - a
                    n = np.array([-across[1], across[0]]) / max(np.linalg.norm(across), 1e-6)
                    shift = n * self.rng.uniform(-cw.width / 3, cw.width / 3)
                    self.walkers.append(
                        Pedestrian(self.road, a + shift, b + shift, float(self.rng.uniform(1.1, 1.6)), cw)
                    )
            if not walk:
                self._started[cw.id] = False
        if self.walkers:
            at = [(float(v.position[0]), float(v.position[1]), v) for v in vehicles]  # once, as plain floats
        for w in self.walkers:
            x, y = float(w.position[0]), float(w.position[1])
            w.step(dt, [v for vx, vy, v in at if abs(vx - x) + abs(vy - y) < STEP_CANDIDATES])
        self.walkers = [w for w in self.walkers if not w.done and np.linalg.norm(w.position - ego_xy) < 200.0]
