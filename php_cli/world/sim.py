"""One episode of the world: a town, a seeded route, the ego, lights, traffic and walkers.

``Episode(town, seed)`` reproduces the same episode bit for bit: every random choice
comes from one ``numpy.random.Generator`` seeded by ``(seed, town name)``. Each
:meth:`Episode.step` advances ``dt`` seconds: lights, walkers, traffic decisions, the
ego's action (the expert's unless one is given), dynamics, then the infraction checks.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np
from highway_env.road.road import Road

from php_cli.world import geometry as geo
from php_cli.world.conflicts import conflicts_of
from php_cli.world.driver import Driver, DriverParams
from php_cli.world.expert import EgoVehicle, Expert
from php_cli.world.infractions import InfractionMonitor
from php_cli.world.lights import LightController
from php_cli.world.pedestrians import Pedestrians, body_kind
from php_cli.world.reservations import Reservations
from php_cli.world.routes import Route, RoutePlanner
from php_cli.world.scene import (
    SIGNAL_NONE,
    AgentSet,
    CrosswalkSet,
    LaneSet,
    SceneState,
)
from php_cli.world.town import Town
from php_cli.world.traffic import Traffic, TrafficConfig, build_claims, build_occupancy

SCENE_RADIUS = 80.0  # lanes and agents within this of the ego go into a scene state [m]
SIGNAL_DISTANCE = 30.0  # a light governs the route when its stop line is this close [m]


@dataclass
class EpisodeConfig:
    dt: float = 0.1  # physics step [s]
    route_length: tuple[float, float] | None = None  # [m]; None: the town's default
    traffic: TrafficConfig = field(default_factory=TrafficConfig)
    pedestrians: bool = True
    timeout_per_m: float = 0.8  # leaderboard timeout: 0.8 s/m of route + 5 s
    end_on_collision: bool = False


def episode_rng(town: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(town.encode())])


class Episode:
    def __init__(self, town: Town, seed: int, config: EpisodeConfig | None = None, route: Route | None = None) -> None:
        self.town = town
        self.seed = seed
        self.cfg = config or EpisodeConfig()
        self.rng = episode_rng(town.name, seed)
        # highway-env's Road falls back to an unseeded generator without np_random.
        self.road = Road(network=town.network, np_random=np.random.RandomState(int(self.rng.integers(2**31))))
        self.planner = RoutePlanner(town)
        self.route = route or self.planner.sample(self.rng, self.cfg.route_length)
        first = town.lane(self.route.lanes[0])
        self.ego = EgoVehicle(
            self.road,
            first.lane.position(self.route.start_s, 0.0),
            first.lane.heading_at(self.route.start_s),
            speed=0.0,
        )
        self.conflicts = conflicts_of(town)
        self.reservations = Reservations(town, self.conflicts)
        self.expert = Expert(town, self.route, self.driver_for(DriverParams(speed_factor=0.9)))
        self.ego.path = self.expert.path
        self.ego.expert = self.expert
        self.lights = LightController(town, self.road, self.rng)
        self.traffic = Traffic(town, self.road, self.driver_for, self.rng, self.cfg.traffic)
        self.walkers = Pedestrians(town, self.road, self.rng) if self.cfg.pedestrians else None
        self.monitor = InfractionMonitor(town, self.route, self.ego)
        self.t = 0.0
        self.steps = 0
        self.driven_m = 0.0  # the ego's odometer: length of the path it drove [m]
        self.done = False
        self.reason = ""
        self.timeout = self.cfg.timeout_per_m * self.route.length + 5.0
        self.traffic.populate(self.ego, self.route.polyline[:60], initial=True)
        self.last_action = {"steering": 0.0, "acceleration": 0.0}
        self.expert_action = dict(self.last_action)

    def driver_for(self, params: DriverParams) -> Driver:
        """A driver with ``params`` (each vehicle keeps its own)."""
        return Driver(self.town, self.conflicts, params)

    @property
    def bodies(self) -> list:
        walkers = self.walkers.walkers if self.walkers else []
        return [*self.traffic.cars, self.ego, *walkers]

    def step(self, action: dict | None = None, steer_offset: float = 0.0) -> dict:
        """Advance one physics step; ``action`` overrides the expert for the ego, ``steer_offset``
        [rad] is added to the steering the ego gets (noise injection); ``expert_action`` keeps the
        expert's own command."""
        dt = self.cfg.dt
        self.lights.update(self.t)
        if self.walkers:
            self.walkers.update(self.lights, self.ego.position, dt, [*self.traffic.cars, self.ego])
        walkers = self.walkers.walkers if self.walkers else []
        vehicles = [*self.traffic.cars, self.ego]
        self.reservations.update(vehicles, self.t)
        occ = build_occupancy(self.town, vehicles, walkers, self.lights.walls, self.lights.state, self.reservations)
        claims = build_claims(self.town, vehicles)
        self.traffic.act(occ, claims, self.t, self.ego.position, self.steps)
        expert_action = self.expert.act(self.ego, occ, claims)
        self.ego.path = self.expert.path
        self.expert_action = dict(expert_action)
        chosen = dict(expert_action if action is None else action)
        if steer_offset:
            chosen["steering"] = float(chosen["steering"]) + steer_offset
        self.ego.act(chosen)
        self.traffic.step(dt)
        before = self.ego.position.copy()
        self.ego.step(dt)
        self.driven_m += float(np.linalg.norm(self.ego.position - before))
        self.last_action = dict(self.ego.action)
        self.t += dt
        self.steps += 1
        self.traffic.detect_crashes(self.t)
        walkers = self.walkers.walkers if self.walkers else []
        hits = self.monitor.check_collisions(self.ego, [*self.traffic.cars, *walkers], self.t)
        for c in self.traffic.cars:
            if (
                hits
                and c.crashed_at is None
                and np.linalg.norm(c.position - self.ego.position) < self.cfg.traffic.ego_hit_radius
            ):
                c.crashed_at = self.t
        self.monitor.check_red_light(self.ego, self.lights, self.t)
        lane_state = self.monitor.check_lane(self.ego)
        self.monitor.update_progress(self.ego)
        self.monitor.check_blocked(self.ego, self.t)
        self.traffic.despawn(self.ego, self.t)
        if self.steps % 10 == 0:
            self.traffic.populate(self.ego, self.route.polyline, initial=False)
        self._check_end(hits)
        return {"t": self.t, "hits": hits, "lane": lane_state, "action": self.last_action}

    def _check_end(self, hits: list[str]) -> None:
        m = self.monitor
        if m.progress >= self.route.length - 3.0:
            self.done, self.reason = True, "completed"
        elif m.deviated:
            self.done, self.reason = True, "deviation"
        elif m.blocked:
            self.done, self.reason = True, "blocked"
        elif self.t >= self.timeout:
            self.done, self.reason = True, "timeout"
        elif hits and self.cfg.end_on_collision:
            self.done, self.reason = True, "collision"

    def run(self, max_steps: int | None = None) -> dict:
        """Drive with the expert until the route ends; the outcome summary."""
        while not self.done and (max_steps is None or self.steps < max_steps):
            self.step()
        return self.outcome()

    def outcome(self) -> dict:
        m = self.monitor
        rc = m.route_completion()
        score = m.inf.score()
        return {
            "town": self.town.name,
            "seed": self.seed,
            "route_m": round(self.route.length, 1),
            "driven_m": round(self.driven_m, 1),
            "reason": self.reason or "running",
            "completed": self.reason == "completed",
            "RC": rc,
            "IS": score,
            "DS": rc * score,
            "collisions": dict(m.inf.collisions),
            "red_light": m.inf.red_light,
            "off_lane_m": m.inf.off_lane_m,
            "wrong_way_m": m.inf.wrong_way_m,
            "seconds": self.t,
            "steps": self.steps,
            "npc_crashes": self.traffic.crash_events,
            "car_seconds": self.traffic.car_seconds,
        }

    # -- scene state -------------------------------------------------------------
    def governing_signal(self) -> int:
        """Lamp of the next stop line on the ego's route within ``SIGNAL_DISTANCE`` m."""
        for lid, off in self.expert.path.ahead(self.town, SIGNAL_DISTANCE + 200.0):
            rec = self.town.lane(lid)
            end = off + rec.length
            if end > SIGNAL_DISTANCE:
                break
            if rec.signal is not None and end >= -1.0:
                return self.lights.lane_state(lid)
        return SIGNAL_NONE

    def route_lanes_ahead(self, horizon: float = 120.0) -> np.ndarray:
        lanes, off = [], -self.expert.path.s
        for lid in self.route.lanes[self.expert.i :]:
            lanes.append(lid)
            off += self.town.lane(lid).length
            if off > horizon:
                break
        return np.array(lanes, dtype=np.int32)

    def route_path_ahead(self, metres: float = 60.0) -> np.ndarray:
        """The dense route from the ego's progress onward (a fallback plan path)."""
        cum = geo.cumulative_length(self.route.polyline)
        s = np.arange(self.monitor.progress, min(self.monitor.progress + metres, cum[-1]) + 1e-6, 1.0)
        return geo.interpolate(self.route.polyline, s).astype(np.float32)

    def scene_state(self, radius: float = SCENE_RADIUS) -> SceneState:
        town = self.town
        ego = self.ego
        near = lanes_near(town, ego.position, radius)
        lanes = lane_set(town, near)
        walkers = self.walkers.walkers if self.walkers else []
        agents = agent_set([*self.traffic.cars, *walkers], ego.position, radius)
        cws = [cw for cw in town.crosswalks if np.linalg.norm((cw.start + cw.end) / 2 - ego.position) < radius]
        corners = np.array([crosswalk_corners(cw) for cw in cws], np.float32).reshape(-1, 4, 2)
        target = target_point(self.route, self.monitor.progress, ego)
        return SceneState(
            ego_pose=np.array([ego.position[0], ego.position[1], ego.heading], np.float64),
            ego_speed=float(ego.speed),
            ego_size=np.array([ego.LENGTH, ego.WIDTH], np.float32),
            ego_lane=int(self.expert.path.lanes[0]),
            lanes=lanes,
            agents=agents,
            lights=self.lights.light_set(ego.position, radius),
            crosswalks=CrosswalkSet(corners),
            route_lanes=self.route_lanes_ahead(),
            plan_path=self.route_path_ahead(),
            signal=self.governing_signal(),
            target_point=target,
        )


def lanes_near(town: Town, xy: np.ndarray, radius: float) -> np.ndarray:
    """Ids of lanes with a centre point within ``radius`` m of ``xy``."""
    return town.network.lanes_within(xy, radius)


def lane_set(town: Town, ids: np.ndarray) -> LaneSet:
    recs = [town.lane(int(i)) for i in ids]
    if not recs:
        return LaneSet.empty()
    counts = np.array([len(r.centre) for r in recs])
    return LaneSet(
        ids=np.asarray(ids, np.int32),
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int32),
        centre=np.concatenate([r.centre for r in recs]).astype(np.float32),
        left=np.concatenate([r.left for r in recs]).astype(np.float32),
        right=np.concatenate([r.right for r in recs]).astype(np.float32),
        width=np.array([r.width for r in recs], np.float32),
        junction=np.array([r.junction for r in recs], bool),
        speed_limit=np.array([r.speed_limit for r in recs], np.float32),
        line_right=np.array([r.line_types[0] for r in recs], np.int8),
        line_left=np.array([r.line_types[1] for r in recs], np.int8),
    )


def agent_set(objs: list, centre: np.ndarray, radius: float) -> AgentSet:
    objs = [o for o in objs if np.linalg.norm(o.position - centre) < radius]
    if not objs:
        return AgentSet.empty()
    return AgentSet(
        kind=np.array([body_kind(o) for o in objs], np.int8),
        xy=np.array([o.position for o in objs], np.float32),
        heading=np.array([o.heading for o in objs], np.float32),
        length=np.array([o.LENGTH for o in objs], np.float32),
        width=np.array([o.WIDTH for o in objs], np.float32),
        height=np.array([getattr(o, "HEIGHT", 1.5) for o in objs], np.float32),
        speed=np.array([o.speed for o in objs], np.float32),
    )


def crosswalk_corners(cw) -> np.ndarray:
    d = cw.end - cw.start
    n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-6) * cw.width / 2
    return np.array([cw.start + n, cw.end + n, cw.end - n, cw.start - n])


def target_point(route: Route, progress: float, ego, spacing: float = 50.0, min_ahead: float = 10.0) -> np.ndarray:
    """The next sparse route waypoint at least ``min_ahead`` m ahead of the progress, in the ego frame."""
    wps = route.waypoints(spacing)
    cum = np.append(np.arange(spacing, route.length, spacing), route.length)
    k = int(np.searchsorted(cum, progress + min_ahead))
    wp = wps[min(k, len(wps) - 1)]
    pose = np.array([ego.position[0], ego.position[1], ego.heading])
    return geo.to_frame(wp, pose).astype(np.float32)
