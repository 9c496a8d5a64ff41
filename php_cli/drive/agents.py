"""The agents that drive an :class:`~php_cli.world.sim.Episode`, behind one interface.

Each agent is given exactly what it may see:

- ``php``: a :class:`~php_cli.model.inference.Predictor` (a checkpoint); each plan renders
  the four camera views live from the episode's scene (:mod:`php_cli.drive.live`) and
  gives the network those, the target point (the next sparse route waypoint in the ego
  frame) and the ego's speed; the prediction goes through the interpreter and the MPC;
- ``privileged``: the live ground-truth double-edge, :func:`~php_cli.label.double_edge.label_scene`
  of the episode's scene state, through the same interpreter and MPC (this design's upper
  bound);
- ``e2e``: the end-to-end baseline (a :class:`~php_cli.model.inference.WaypointPredictor`):
  the php agent's live views, the target point and the ego's speed to waypoints, which
  :func:`~php_cli.drive.waypoints.waypoint_trajectory` turns into a trajectory for the same MPC;
- ``autopilot``: the expert; :meth:`Agent.act` returns None and the episode drives itself.

Interface (what :mod:`php_cli.evaluate.closed_loop` calls; ``docs/drive.md``, Agents):
``make_agent(kind, ...)``, ``agent.reset(episode)`` before a route,
``agent.act(episode) -> {'steering' [rad], 'acceleration' [m/s^2]} | None`` before each
``episode.step``, ``agent.timings`` (seconds per call of each stage: ``render``,
``model``, ``label`` (the privileged agent's perception), ``interpreter``, ``mpc``; cleared by
``reset``; the e2e agent's waypoints time as its ``interpreter``) and ``agent.last`` (the last
plan's prediction or label (None for e2e, which has ``waypoints``), trajectory and images).

Planning runs every step (0.1 s) unless ``hz`` says otherwise; between plans the MPC keeps
tracking the last trajectory, held in the world frame and seen from the ego's current pose.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from php_cli.drive.interpreter import InterpreterConfig, Trajectory, interpret
from php_cli.drive.live import LiveCameras
from php_cli.drive.mpc import MPC, MPCConfig
from php_cli.drive.waypoints import WaypointConfig, waypoint_trajectory
from php_cli.gen.config import GenConfig
from php_cli.gen.episode import camera_rig, render_rng
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel, label_scene
from php_cli.model.layout import rig_for
from php_cli.sensors.camera import CameraRig
from php_cli.sensors.weather import get_weather
from php_cli.world import geometry as geo
from php_cli.world.scene import SceneState
from php_cli.world.sim import Episode

AGENT_KINDS = ("php", "e2e", "privileged", "autopilot")
NETWORK_AGENTS = ("php", "e2e")  # the agents that drive a trained network: they need a checkpoint, and torch
DEFAULT_WEATHER = "ClearNoon"  # the weather a route is driven in when none is given
PERCEPTION_STAGES = ("model", "label")  # the stage that reads the world, per agent kind


@dataclass
class AgentConfig:
    hz: float | None = None  # plans per second; None: every simulation step
    dlf: bool = True  # late fusion (Table IV row D); False: the plain Eq. 10 (row C)
    interpreter: InterpreterConfig = field(default_factory=InterpreterConfig)
    mpc: MPCConfig = field(default_factory=MPCConfig)
    waypoints: WaypointConfig = field(default_factory=WaypointConfig)  # the e2e agent's trajectory


class Agent:
    """Base: no planning of its own (the autopilot)."""

    kind = "autopilot"

    def __init__(self, config: AgentConfig | None = None) -> None:
        self.config = config or AgentConfig()
        self.timings: dict[str, list[float]] = defaultdict(list)
        self.last: dict[str, Any] = {}

    def reset(self, episode: Episode, weather: str | None = None) -> None:
        """Start a route: ``episode`` freshly built, ``weather`` its weather name (default ``ClearNoon``)."""
        self.timings = defaultdict(list)
        self.last = {}

    def act(self, episode: Episode) -> dict | None:
        """The ego's controls for the next step; None lets the expert drive."""
        return None


class PlanningAgent(Agent):
    """Plan a trajectory (perceive a double-edge, interpret it), track it with the MPC."""

    def __init__(self, config: AgentConfig | None = None) -> None:
        super().__init__(config)
        self.mpc = MPC(self.config.mpc)
        self._world_path = np.zeros((0, 2))
        self._trajectory: Trajectory | None = None
        self._action = (0.0, 0.0)
        self._plan_every = 1
        self._steps = 0

    def reset(self, episode: Episode, weather: str | None = None) -> None:
        super().reset(episode, weather)
        self.mpc.reset()
        self._trajectory = None
        self._action = (0.0, 0.0)
        self._steps = 0
        hz = self.config.hz
        self._plan_every = 1 if hz is None else max(1, round(1.0 / (hz * episode.cfg.dt)))

    def perceive(self, episode: Episode) -> DoubleEdgeLabel:
        """The double-edge this agent sees now (timed by the subclass)."""
        raise NotImplementedError

    def plan(self, episode: Episode, speed: float) -> Trajectory:
        """This step's trajectory: the perceived double-edge through the interpreter."""
        label = self.perceive(episode)
        t0 = time.perf_counter()
        traj = interpret(label, speed, dlf=self.config.dlf, config=self.config.interpreter)
        self.timings["interpreter"].append(time.perf_counter() - t0)
        self.last["label"] = label
        return traj

    def act(self, episode: Episode) -> dict:
        ego = episode.ego
        pose = np.array([ego.position[0], ego.position[1], ego.heading])
        speed = float(ego.speed)
        fresh = self._trajectory is None or self._steps % self._plan_every == 0
        if fresh:
            traj = self.plan(episode, speed)
            self._trajectory = traj
            self._world_path = geo.from_frame(traj.path, pose)
            self.last.update(trajectory=traj, pose=pose)
        self._steps += 1
        t0 = time.perf_counter()
        action = self._track(pose, speed, fresh)
        self.timings["mpc"].append(time.perf_counter() - t0)
        self._action = (action["steering"], action["acceleration"])
        self.last["action"] = action
        return action

    def _track(self, pose: np.ndarray, speed: float, fresh: bool) -> dict:
        """The MPC on the held trajectory, from the ego's foot on its path onward (``fresh``: planned now, there already)."""
        traj = self._trajectory
        path = geo.to_frame(self._world_path, pose)
        profile = traj.speed_profile
        s0 = 0.0
        if not fresh:
            s0 = float(geo.project(path, np.zeros((1, 2)))[0][0])
            cum = geo.cumulative_length(path)
            s = np.append(np.arange(s0, cum[-1], self.config.interpreter.spacing), cum[-1])
            profile = np.interp(s, cum, profile)
            path = geo.interpolate(path, s)
            if len(path) < 2:  # driven past the end of the held path: straight on to its stop
                path = np.vstack([path[:1], path[:1] + [1.0, 0.0]])
                profile = np.zeros(2)
        stop = traj.stop_distance - s0 if traj.stop else None
        return self.mpc.solve(path, profile, speed, stop, self._action)


class PrivilegedAgent(PlanningAgent):
    """The live ground-truth double-edge through the interpreter and the MPC."""

    kind = "privileged"

    def __init__(self, config: AgentConfig | None = None, label_config: LabelConfig | None = None) -> None:
        super().__init__(config)
        self.label_config = label_config or LabelConfig()

    def perceive(self, episode: Episode) -> DoubleEdgeLabel:
        t0 = time.perf_counter()
        label = label_scene(scene_for_ego(episode), self.label_config)
        self.timings["label"].append(time.perf_counter() - t0)
        return label


ROUTE_LANES_BEHIND = 2  # route lanes before the expert's that may still carry the ego
ROUTE_LANES_AHEAD = 2  # route lanes after the expert's always listed (a lane change's target on a long lane)


def scene_for_ego(episode: Episode) -> SceneState:
    """The episode's scene state with the route lanes widened to those the ego may be on.

    ``Episode.scene_state`` lists the route lanes from the expert's route index on. When an
    agent drives, the expert still runs and may take a lane change of the route before the
    ego does; its index then lies past the lane the ego is on, and that lane would get no
    plan. The lanes a little before the expert's are added; plan still needs the route's
    path ahead of the ego to cross a section, so lanes behind the ego stay unplanned.

    The scene lists the route lanes ahead up to 120 m counted in whole lane lengths, and a
    lane change's target only after the whole lane it leaves: on a lane longer than that (a
    motorway's runs for hundreds of metres) a change a few metres ahead would be missing, the
    plan would end at the change and the car would brake for a path of one point. So the next
    ``ROUTE_LANES_AHEAD`` route lanes after the expert's are added too, after those the scene
    gives (its first route lane in view sets the speed).
    """
    scene = episode.scene_state()
    i = episode.expert.i
    lanes = episode.route.lanes
    before = [int(v) for v in lanes[max(0, i - ROUTE_LANES_BEHIND) : i]]
    given = [int(v) for v in scene.route_lanes]
    ahead = [int(v) for v in lanes[i : i + 1 + ROUTE_LANES_AHEAD] if int(v) not in given]
    return replace(scene, route_lanes=np.array(before + given + ahead, np.int32))


class PhpAgent(PlanningAgent):
    """The network's double-edge from live camera views, through the interpreter and the MPC."""

    kind = "php"

    def __init__(
        self, predictor, config: AgentConfig | None = None, jpeg_quality: int | None = GenConfig.jpeg_quality
    ) -> None:
        super().__init__(config)
        self.predictor = predictor
        self.rig = live_rig(predictor)
        self.jpeg_quality = jpeg_quality
        self.cameras: LiveCameras | None = None

    def reset(self, episode: Episode, weather: str | None = None) -> None:
        super().reset(episode, weather)
        self.cameras = LiveCameras(
            self.rig, get_weather(weather or DEFAULT_WEATHER), render_rng(episode.town.name, episode.seed),
            self.jpeg_quality,
        )  # fmt: skip

    def look(self, episode: Episode) -> tuple[SceneState, dict[str, np.ndarray]]:
        """The scene now and the live camera views of it (timed as ``render``)."""
        assert self.cameras is not None, "reset(episode) before act(episode)"
        t0 = time.perf_counter()
        scene = episode.scene_state()
        images = self.cameras.render(scene)
        self.timings["render"].append(time.perf_counter() - t0)
        self.last["images"] = images
        return scene, images

    def perceive(self, episode: Episode) -> DoubleEdgeLabel:
        scene, images = self.look(episode)
        t0 = time.perf_counter()
        pred = self.predictor.predict(images, scene.target_point)
        self.timings["model"].append(time.perf_counter() - t0)
        return pred


class E2EAgent(PhpAgent):
    """The end-to-end baseline: live views, target point and speed to waypoints, tracked by the same MPC."""

    kind = "e2e"

    def plan(self, episode: Episode, speed: float) -> Trajectory:
        scene, images = self.look(episode)
        t0 = time.perf_counter()
        pred = self.predictor.predict(images, scene.target_point, speed)
        t1 = time.perf_counter()
        traj = waypoint_trajectory(pred.waypoints, pred.dt, self.config.waypoints)
        self.timings["model"].append(t1 - t0)
        self.timings["interpreter"].append(time.perf_counter() - t1)
        self.last.update(label=None, waypoints=pred.waypoints)
        return traj


def live_rig(predictor) -> CameraRig:
    """The rig the php agent renders: the network's cameras of the checkpoint's rig (its training
    dataset's), else of gen-data's default; a ``LayoutError`` (a ValueError) when it lacks one."""
    rig = predictor.camera_rig or camera_rig(GenConfig())
    return rig_for(getattr(predictor, "path", None) or "the network", predictor.camera_names, rig)


def make_agent(
    kind: str,
    *,
    checkpoint: str | Path | None = None,
    checkpoint_state: dict[str, Any] | None = None,
    device: str = "cpu",
    hz: float | None = None,
    dlf: bool = True,
    predictor=None,
    config: AgentConfig | None = None,
    min_score: float | None = None,
    plan_fallback: float = 0.0,
) -> Agent:
    """An agent of ``kind`` (``php`` | ``e2e`` | ``privileged`` | ``autopilot``).

    :param checkpoint: the php or e2e agent's checkpoint (``Predictor.load`` / ``WaypointPredictor.load``;
        raises their ``CheckpointError``, also for a checkpoint of the other kind)
    :param checkpoint_state: that checkpoint's dict when the caller has read it already (``load_checkpoint``)
    :param device: where the network runs
    :param hz: plans per second (at most the simulation's rate); None: every step
    :param dlf: late fusion on (Table IV row D) or off (row C)
    :param predictor: a ready Predictor (php) or WaypointPredictor (e2e) instead of a checkpoint
    :param config: everything else; its ``hz`` and ``dlf`` are replaced by the arguments
    :param min_score: the php agent's lane existence cut-off in place of the checkpoint's, given to
        the Predictor it loads (not with a ready ``predictor``, whose own it is)
    :param plan_fallback: the interpreter's ``plan_fallback`` (0: off, the paper's interpreter)
    """
    if kind not in AGENT_KINDS:
        raise ValueError(f"unknown agent {kind!r}; choose one of {', '.join(AGENT_KINDS)}")
    if hz is not None and not (math.isfinite(hz) and hz > 0):
        raise ValueError(f"hz must be a positive number of plans per second, not {hz!r}")
    base = config or AgentConfig()
    interpreter = replace(base.interpreter, plan_fallback=plan_fallback) if plan_fallback else base.interpreter
    cfg = AgentConfig(hz=hz, dlf=dlf, interpreter=interpreter, mpc=base.mpc, waypoints=base.waypoints)
    if kind == "autopilot":
        return Agent(cfg)
    if kind == "privileged":
        return PrivilegedAgent(cfg)
    if kind == "e2e":
        if min_score is not None or plan_fallback:
            raise ValueError("min_score and plan_fallback are the php agent's interpreter's; the e2e agent has none")
        return E2EAgent(predictor or _waypoint_predictor(checkpoint, checkpoint_state, device), cfg)
    if predictor is None:
        if checkpoint is None:
            raise ValueError("the php agent needs a checkpoint")
        from php_cli.model.inference import Predictor  # torch only for the agent that needs it

        if checkpoint_state is not None:
            predictor = Predictor.from_state(checkpoint_state, checkpoint, device=device, min_score=min_score)
        else:
            predictor = Predictor.load(checkpoint, device=device, min_score=min_score)
    elif min_score is not None:
        raise ValueError("min_score goes to the Predictor a ready predictor was built as (Predictor(..., min_score=))")
    return PhpAgent(predictor, cfg)


def _waypoint_predictor(checkpoint: str | Path | None, state: dict[str, Any] | None, device: str):
    """The e2e agent's network, from its checkpoint (or that checkpoint's dict, read already)."""
    if checkpoint is None:
        raise ValueError("the e2e agent needs a checkpoint")
    from php_cli.model.inference import WaypointPredictor  # torch only for the agents that need it

    if state is not None:
        return WaypointPredictor.from_state(state, checkpoint, device=device)
    return WaypointPredictor.load(checkpoint, device=device)


def latency(timings: dict[str, list[float]]) -> dict[str, float]:
    """Mean milliseconds per call of each stage, and the agent's FPS with rendering aside (Table V).

    The whole agent's latency is perception (``model`` or ``label``) + ``interpreter`` + ``mpc``.
    """
    out = {f"{k}_ms": 1e3 * float(np.mean(v)) for k, v in sorted(timings.items()) if len(v)}
    stages = [s for s in (*PERCEPTION_STAGES, "interpreter", "mpc") if timings.get(s)]
    total = sum(float(np.mean(timings[s])) for s in stages)
    out["agent_ms"] = 1e3 * total
    out["fps"] = 1.0 / total if total > 0 else math.inf
    return out
