"""Background traffic: cars that live in a radius around the ego, their steps and crashes.

Cars are highway-env kinematic ``Vehicle`` s driven by :class:`~php_cli.world.driver.Driver`
(IDM along the lane path, yielding at conflicts). They are spawned on free lane
points between ``spawn_min`` and ``radius`` from the ego and removed beyond
``despawn``, so the number of cars stepped does not grow with the town's size. Each
car picks a random successor (seeded) whenever its path runs short. Crashed cars are
counted and cleared after a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from php_cli.world import geometry as geo
from php_cli.world.driver import DriverParams, LanePath, Occupancy
from php_cli.world.geometry import bodies_overlap
from php_cli.world.reservations import Reservations
from php_cli.world.scene import SIGNAL_RED, SIGNAL_YELLOW
from php_cli.world.town import Town

FOLLOW_HORIZON = 150.0  # spawns look this far along the paths for vehicles to stop for [m]


@dataclass
class TrafficConfig:
    density: float | None = None  # cars per lane metre near the ego (None: the town's default)
    radius: float = 80.0  # cars are kept within this distance of the ego (cameras see ~80 m) [m]
    spawn_min: float = 50.0  # no car appears closer than this to the ego after the start [m]
    initial_spawn_min: float = 25.0  # ... and at the start, when the ego stands [m]
    spawn_spacing: float = 16.0  # no car appears closer than this to another body [m]
    path_guard: float = 50.0  # within this of the ego, no car appears on the ego's route [m]
    spawn_decel: float = 2.5  # a new car can stop for what is ahead, and be stopped for, braking this hard [m/s^2]
    spawn_margin: float = 6.0  # ... with this much room to spare [m]
    despawn: float = 100.0  # cars beyond this are removed [m]
    max_cars: int = 40
    clear_after: float = 1.0  # crashed cars disappear after this [s]
    ego_hit_radius: float = 6.0  # cars this close to the ego when it hits a car are marked crashed [m]
    lod_distance: float = 45.0  # cars farther than this from the ego re-decide only every ``lod_period`` steps [m]
    lod_period: int = 3


def route_offsets(town: Town, ego, horizon: float) -> dict[int, float]:
    """Lanes of the ego's route ahead (lane changes included) -> metres from the ego to their start."""
    expert = ego.expert
    lanes = expert.route.lanes[expert.i :]
    out = {lanes[0]: -expert.path.s}
    off = -expert.path.s
    for prev, lid in zip(lanes, lanes[1:], strict=False):
        rec = town.lane(prev)
        if lid not in (rec.left_neighbour, rec.right_neighbour):
            off += rec.length  # a lane change keeps the offset: the lanes run side by side
        if off > horizon:
            break
        out[lid] = off
    return out


class Car(Vehicle):
    """A traffic car: kinematic bicycle, its own lane path, no closest-lane search per step."""

    LENGTH = 4.6
    WIDTH = 1.9
    HEIGHT = 1.5

    def __init__(self, road, town: Town, path: LanePath, speed: float, params: DriverParams) -> None:
        rec = town.lane(path.lanes[0])
        pos = rec.lane.position(path.s, 0.0)
        # No road at first: highway-env would search the closest lane, which the path already gives.
        super().__init__(None, pos, rec.lane.heading_at(path.s), speed)
        self.road = road
        self.town = town
        self.path = path
        self.params = params
        self.crashed_at: float | None = None
        self.lane_index = rec.index
        self.lane = rec.lane

    def on_state_update(self) -> None:
        # The lane comes from the car's own path, not from highway-env's closest-lane scan.
        self.path.update(self.town, self.position)
        rec = self.town.lane(self.path.lanes[0])
        self.lane_index, self.lane = rec.index, rec.lane

    def step(self, dt: float) -> None:
        """highway-env's ``Vehicle.step`` bicycle model (same equations), in scalar math.

        No impacts (crashes are detected and cleared by :class:`Traffic`), and the speed
        never goes below zero (highway-env's ``Vehicle`` would reverse).
        """
        delta = float(self.action["steering"])
        acc = max(float(self.action["acceleration"]), -self.speed / dt)
        beta = math.atan(0.5 * math.tan(delta))
        h = self.heading + beta
        self.position[0] += self.speed * math.cos(h) * dt
        self.position[1] += self.speed * math.sin(h) * dt
        self.heading += self.speed * math.sin(beta) / (self.LENGTH / 2) * dt
        self.speed = max(self.speed + acc * dt, 0.0)
        self.on_state_update()


def _extend(path: LanePath, town: Town, rng: np.random.Generator, metres: float = 150.0) -> None:
    """Random successors until the path runs ``metres`` ahead and does not end inside a junction
    (so a passage is whole when it is reserved); never round a junction's lanes twice."""
    while path.remaining(town) < metres or town.lane(path.lanes[-1]).junction:
        succ = town.lane(path.lanes[-1]).successors
        run: list[int] = []
        for lid in reversed(path.lanes):
            if not town.lane(lid).junction:
                break
            run.append(lid)
        succ = [s for s in succ if s not in run]
        if not succ:
            break
        path.lanes.append(int(succ[rng.integers(len(succ))]))


class Traffic:
    """The cars of one episode."""

    def __init__(self, town: Town, road, driver_for, rng: np.random.Generator, config: TrafficConfig) -> None:
        self.town = town
        self.road = road
        self.driver_for = driver_for
        self.rng = rng
        self.cfg = config
        self.density = config.density if config.density is not None else town.traffic_density
        self.cars: list[Car] = []
        self._serial = 0
        self.crash_events = 0  # car-car crashes not involving the ego
        self.car_seconds = 0.0
        net = town.network
        self._pts = np.concatenate([r.centre for r in town.lanes])
        self._pt_lane = np.concatenate([np.full(len(r.centre), r.id) for r in town.lanes])
        self._pt_s = np.concatenate([geo.cumulative_length(r.centre) for r in town.lanes])
        spawnable = np.array([not r.junction and r.length > 12.0 for r in town.lanes])
        ok = spawnable[self._pt_lane] & (self._pt_s > 3.0) & (self._pt_s < net.lane_length[self._pt_lane] - 5.0)
        self._pts, self._pt_lane, self._pt_s = self._pts[ok], self._pt_lane[ok], self._pt_s[ok]
        # Spawn points binned in a grid, so a spawn search looks at the ego's surroundings only.
        self._cell = 2.0 * config.radius
        keys = np.floor(self._pts / self._cell).astype(np.int64)
        self._bins: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}  # cell -> (indices, points)
        for key in np.unique(keys, axis=0):
            idx = np.flatnonzero(np.all(keys == key, axis=1))
            self._bins[(int(key[0]), int(key[1]))] = (idx, self._pts[idx])

    def _points_near(self, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of spawn points within ``radius`` of ``centre`` and their distances [m]."""
        cell, r = self._cell, self.cfg.radius
        x, y = float(centre[0]), float(centre[1])
        ci, cj = math.floor(x / cell), math.floor(y / cell)
        parts = []
        for a in (-1, 0, 1):
            for b in (-1, 0, 1):
                part = self._bins.get((ci + a, cj + b))
                if part is None:
                    continue
                # A cell whose nearest point is a radius away or more holds no point within it.
                dx = max((ci + a) * cell - x, 0.0, x - (ci + a + 1) * cell)
                dy = max((cj + b) * cell - y, 0.0, y - (cj + b + 1) * cell)
                if dx * dx + dy * dy < r * r:
                    parts.append(part)
        if not parts:
            return np.zeros(0, np.int64), np.zeros(0)
        if len(parts) == 1:
            idx, pts = parts[0]
        else:
            idx, pts = np.concatenate([i for i, _ in parts]), np.concatenate([q for _, q in parts])
        d = np.linalg.norm(pts - centre[None], axis=1)
        keep = d < self.cfg.radius
        return idx[keep], d[keep]

    def new_params(self) -> DriverParams:
        r = self.rng
        return DriverParams(
            speed_factor=float(r.uniform(0.8, 1.0)),
            headway=float(r.uniform(1.2, 1.8)),
            accel=float(r.uniform(1.6, 2.4)),
        )

    def populate(self, ego, ego_path_xy: np.ndarray, initial: bool) -> None:
        """Spawn cars until the radius holds its share; ``initial`` fills from close to the ego.

        A new car can stop, braking at ``spawn_decel``, short of whatever is ahead on its path (a
        junction's entry, another car, the ego) with ``spawn_margin`` to spare; and it never
        appears where a vehicle behind it on its way (the ego on its route included) could not
        stop, braking as hard, ``spawn_margin`` behind it.
        """
        cfg = self.cfg
        centre = ego.position
        idx, d = self._points_near(centre)
        want = int(min(cfg.max_cars, round(len(idx) * self.density)))
        lo = cfg.initial_spawn_min if initial else cfg.spawn_min
        cand = idx[d > lo]
        if len(cand) == 0:
            return
        if len(self.cars) >= want:
            return
        tries = 0
        # Each candidate's distance to the nearest body [m], kept up to date as cars are added:
        # a try then costs a look-up, not a distance to every body (most tries fail in a busy town).
        bodies = np.array([c.position for c in self.cars] + [ego.position], float)
        pts = self._pts[cand]
        nearest = np.linalg.norm(pts[:, None, :] - bodies[None, :, :], axis=2).min(axis=1)
        followers = [(c, dict(c.path.ahead(self.town, FOLLOW_HORIZON))) for c in self.cars]
        followers.append((ego, route_offsets(self.town, ego, FOLLOW_HORIZON)))
        while len(self.cars) < want and tries < 3 * want + 10:
            tries += 1
            j = int(self.rng.integers(len(cand)))
            k = int(cand[j])
            pos = self._pts[k]
            if nearest[j] < cfg.spawn_spacing:
                continue
            if len(ego_path_xy) and np.linalg.norm(pos - centre) < cfg.path_guard:
                if np.min(np.linalg.norm(ego_path_xy - pos[None], axis=1)) < 3.0:
                    continue  # never drop a car onto the ego's path right in front of it
            lane = int(self._pt_lane[k])
            rec = self.town.lane(lane)
            s0 = float(self._pt_s[k])
            path = LanePath([lane], s0)
            _extend(path, self.town, self.rng)
            speed = float(self.rng.uniform(0.5, 0.8)) * rec.speed_limit
            ahead = path.ahead(self.town, FOLLOW_HORIZON)
            room = next((off for lid, off in ahead if self.town.lane(lid).junction), np.inf)
            offsets = dict(ahead)
            for other, _ in followers:
                if other.path.lanes[0] in offsets:
                    ahead_m = offsets[other.path.lanes[0]] + other.path.s
                    if ahead_m > 0.0:
                        room = min(room, ahead_m - (other.LENGTH + Car.LENGTH) / 2)
            if np.isfinite(room):
                speed = min(speed, float(np.sqrt(max(0.0, 2.0 * cfg.spawn_decel * (room - cfg.spawn_margin)))))
            if any(self._too_close_ahead(other, offs, lane, s0, speed) for other, offs in followers):
                continue
            car = Car(self.road, self.town, path, speed=speed, params=self.new_params())
            car.driver = self.driver_for(car.params)
            car.serial = self._serial
            self._serial += 1
            self.cars.append(car)
            nearest = np.minimum(nearest, np.linalg.norm(pts - pos[None], axis=1))

    def _too_close_ahead(self, other, offsets: dict[int, float], lane: int, s: float, speed: float) -> bool:
        """Whether a car put at ``s`` [m] on ``lane`` at ``speed`` [m/s] would be ahead of ``other`` (whose
        path has ``offsets``, lane -> metres from it to the lane's start) closer than it can stop."""
        if lane not in offsets:
            return False
        ahead_m = offsets[lane] + s
        if ahead_m <= 0.0:
            return False
        gap = ahead_m - (other.LENGTH + Car.LENGTH) / 2
        u = max(other.speed, 0.0)
        return gap < max(0.0, u * u - speed * speed) / (2.0 * self.cfg.spawn_decel) + self.cfg.spawn_margin

    def despawn(self, ego, t: float) -> None:
        keep = []
        for c in self.cars:
            far = math.hypot(c.position[0] - ego.position[0], c.position[1] - ego.position[1]) > self.cfg.despawn
            cleared = c.crashed_at is not None and t - c.crashed_at >= self.cfg.clear_after
            if not (far or cleared):
                keep.append(c)
        self.cars = keep

    def act(self, occ: Occupancy, claims, t: float, ego_xy: np.ndarray, step: int) -> None:
        """Each car's controls for this step.

        Cars farther than ``lod_distance`` from the ego re-decide every ``lod_period`` steps
        (staggered over the fleet) and hold their last action in between: a decision delay
        of a few tenths of a second, like a driver's reaction time, where the labels do not
        look (the BEV range ends 40 m ahead), at a fraction of the cost.
        """
        for c in self.cars:
            _extend(c.path, self.town, self.rng)
            if c.crashed_at is not None:
                c.action = {"steering": 0.0, "acceleration": -6.0}
                continue
            far = math.hypot(c.position[0] - ego_xy[0], c.position[1] - ego_xy[1]) > self.cfg.lod_distance
            if far and (step + c.serial) % self.cfg.lod_period:
                continue
            steer, acc = c.driver.controls(c, c.path, occ, claims)
            c.action = {"steering": steer, "acceleration": acc}

    def step(self, dt: float) -> None:
        for c in self.cars:
            c.step(dt)
            c.speed = max(c.speed, 0.0)
        self.car_seconds += dt * len(self.cars)

    def detect_crashes(self, t: float) -> None:
        """Mark car-car overlaps (each pair once) as crashes."""
        cars = [c for c in self.cars]
        if len(cars) < 2:
            return
        xy = np.array([c.position for c in cars])
        dx = xy[:, 0, None] - xy[None, :, 0]
        dy = xy[:, 1, None] - xy[None, :, 1]
        d = np.sqrt(dx * dx + dy * dy)  # np.linalg.norm(xy[:, None] - xy[None], axis=-1), cheaper
        ii, jj = np.nonzero(d < 5.5)
        for i, j in zip(ii.tolist(), jj.tolist(), strict=True):
            if i >= j:
                continue  # each pair once, in np.triu's row-major order
            a, b = cars[i], cars[j]
            if boxes_overlap(a, b):
                if a.crashed_at is None and b.crashed_at is None:
                    self.crash_events += 1
                for c in (a, b):
                    if c.crashed_at is None:
                        c.crashed_at = t


def boxes_overlap(a, b) -> bool:
    """Whether two bodies' footprints overlap."""
    return bodies_overlap(a, b)


def build_occupancy(
    town: Town, vehicles: list, walkers: list, walls: list, light_state: np.ndarray, reservations: Reservations
) -> Occupancy:
    """Index this step's vehicles by lane, the closed stop lines (the red/yellow walls) by the lanes they end."""
    on_lane: dict[int, list] = {}
    lengths = town.network.lengths
    for v in vehicles:
        path = getattr(v, "path", None)
        if path is None:
            continue
        on_lane.setdefault(path.lanes[0], []).append((path.s, v.LENGTH / 2, max(v.speed, 0.0), v))
        # A car near the end of its lane already overlaps the next one.
        length = lengths[path.lanes[0]]
        if len(path.lanes) > 1 and path.s > length - v.LENGTH:
            nxt = path.s - length
            on_lane.setdefault(path.lanes[1], []).append((nxt, v.LENGTH / 2, max(v.speed, 0.0), v))
        expert = getattr(v, "expert", None)  # only the ego changes lanes
        if expert is None:
            continue
        # A driver signalling a lane change is a leader for the target lane's followers,
        # which then open the gap it needs (courtesy; see Driver.leader_gap).
        request = getattr(expert, "merge_request", None)
        if request is not None:
            on_lane.setdefault(request[0], []).append((request[1], v.LENGTH / 2, max(v.speed, 0.0), v))
        # Mid lane change, the body still covers the lane it leaves.
        for leaving in getattr(expert, "changing_from", ()):
            s_old = float(town.lane(leaving).lane.local_coordinates(v.position)[0])
            on_lane.setdefault(leaving, []).append((s_old, v.LENGTH / 2, max(v.speed, 0.0), v))
    wall: dict[int, str] = {}
    states = light_state.tolist()  # plain ints: one look-up per head
    for w in walls:
        state = states[w.head.id]
        if state in (SIGNAL_RED, SIGNAL_YELLOW):
            for lane in w.head.lanes:
                wall[lane] = "red" if state == SIGNAL_RED else "yellow"
    xy = np.array([w.position for w in walkers], float).reshape(-1, 2)
    return Occupancy(town, on_lane, wall, xy, list(vehicles), reservations)


def build_claims(town: Town, movers: list, horizon: float = 150.0) -> dict[int, list]:
    """For every lane, the vehicles whose paths run through it within ``horizon`` m."""
    claims: dict[int, list] = {}
    for m in movers:
        path = getattr(m, "path", None)
        if path is None:
            continue
        speed = max(m.speed, 0.0)
        for lid, off in path.ahead(town, horizon):
            claims.setdefault(lid, []).append((m, off, speed))
    return claims
