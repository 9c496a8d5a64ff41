"""Closed-loop evaluation: drive an agent over a suite's routes and keep one record per route.

Driving and scoring stay apart (the CARLA leaderboard's statistics manager does the
same): :func:`run_route` drives one :class:`~php_cli.evaluate.suites.RouteEntry` with
an agent and returns its record (the outcome, every infraction with time and place, the
agent's latency per stage); :mod:`~php_cli.evaluate.scoring` turns records into figures.
The detectors are the world's :class:`~php_cli.world.infractions.InfractionMonitor`;
:class:`InfractionLog` only adds where each one happened and which actor was hit.

:func:`evaluate` drives the routes of a run folder (:mod:`~php_cli.evaluate.run_folder`:
``run.json``, a record per route, the summary derived from the records) that have no
record yet, in this process or in ``workers`` spawned processes, and writes each record
atomically when its route ends.

Progress on stderr: one line per finished route (:func:`progress_line`) and, inside a
route, :class:`RouteProgress`: a tqdm bar over the route's metres on a terminal, else
(a log file, or several workers sharing one stream) a plain line every
``PROGRESS_PERIOD_S`` seconds.
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np

from php_cli.dataset.config_io import ConfigError, config_from_dict
from php_cli.evaluate import scoring
from php_cli.evaluate.run_folder import FORMAT_VERSION, ROUTE_FORMAT, clean_temporaries, load_records, write_record
from php_cli.evaluate.suites import RouteEntry, Suite
from php_cli.world.geometry import bodies_overlap
from php_cli.world.infractions import collision_kind
from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.towns import get_town
from php_cli.world.traffic import TrafficConfig

PROGRESS_PERIOD_S = 15.0  # wall seconds between progress lines inside a route when stderr is no terminal [s]


class Agent(Protocol):
    """What :func:`run_route` drives with (``php_cli.drive.agents.make_agent`` builds these)."""

    timings: dict[str, list[float]]  # seconds per stage, one entry per agent step
    last: dict[str, Any]  # the last prediction/label, trajectory and images (for recording)

    def reset(self, episode: Episode, weather: str | None = None) -> None: ...

    def act(self, episode: Episode) -> dict | None: ...


@dataclass
class AgentSpec:
    """Which agent drives: enough to build it again in a worker process."""

    kind: str = "autopilot"  # "php", "e2e", "privileged" or "autopilot"
    checkpoint: str | None = None  # path of the php or e2e agent's checkpoint
    device: str = "cpu"
    hz: float | None = None  # agent steps per simulated second; None: every physics step
    dlf: bool = True  # double-edge late fusion in the interpreter (Table IV row D vs C)
    min_score: float | None = None  # the php agent's lane existence cut-off; None: the checkpoint's
    plan_fallback: float = 0.0  # php agent: plan re-read at plan_prob >= this when it chains to <= 1 point; 0: off

    def make(self, checkpoint_state: dict[str, Any] | None = None) -> Agent:
        """The agent (``php_cli.drive.agents.make_agent``; a bad checkpoint raises its CheckpointError).

        :param checkpoint_state: the checkpoint's dict when the caller has read it already (not read again)
        """
        from php_cli.drive.agents import make_agent

        return make_agent(self.kind, checkpoint=self.checkpoint, checkpoint_state=checkpoint_state,
                          device=self.device, hz=self.hz, dlf=self.dlf, min_score=self.min_score,
                          plan_fallback=self.plan_fallback)  # fmt: skip


@dataclass
class EvalConfig:
    """The world the routes are driven in (saved in every run's ``run.json`` and summary)."""

    dt: float = 0.1  # physics step [s]
    timeout_per_m: float = 0.8  # leaderboard timeout: this much per metre of route + 5 s [s/m]
    pedestrians: bool = True  # walkers cross at the city's crosswalks
    traffic: TrafficConfig = field(default_factory=TrafficConfig)

    def episode_config(self) -> EpisodeConfig:
        return EpisodeConfig(dt=self.dt, timeout_per_m=self.timeout_per_m, pedestrians=self.pedestrians,
                             traffic=self.traffic)  # fmt: skip

    def check(self) -> None:
        for key in ("dt", "timeout_per_m"):
            if not getattr(self, key) > 0:
                raise ConfigError(key, f"must be positive, not {getattr(self, key)}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict[str, Any]) -> EvalConfig:
        """What :meth:`to_dict` wrote (raises ConfigError naming a bad key)."""
        return config_from_dict(EvalConfig, data)


# -- one route ----------------------------------------------------------------------


class InfractionLog:
    """The monitor's events with place and actor, lane infractions as stretches, the early end."""

    def __init__(self, episode: Episode) -> None:
        self.ep = episode
        self.events: list[dict[str, Any]] = []
        self._seen = 0
        self._actors: dict[int, tuple[Any, str]] = {}  # id -> (body, label); the body is kept so ids stay unique
        self._stretch: dict[str, Any] | None = None
        self._lane_m = {"off_lane": 0.0, "wrong_way": 0.0}

    def _xy(self) -> list[float]:
        return [round(float(v), 2) for v in self.ep.ego.position]

    def _actor(self, kind: str) -> str | None:
        """Label of the ``kind`` body overlapping the ego (the nearest, if several)."""
        ego = self.ep.ego
        walkers = self.ep.walkers.walkers if self.ep.walkers else []
        hit = [o for o in [*self.ep.traffic.cars, *walkers] if collision_kind(o) == kind and bodies_overlap(ego, o)]
        if not hit:
            return None
        body = min(hit, key=lambda o: float(np.linalg.norm(o.position - ego.position)))
        if id(body) not in self._actors:
            self._actors[id(body)] = (body, f"{kind}-{len(self._actors)}")
        return self._actors[id(body)][1]

    def update(self, lane_state: str) -> None:
        """Call after every ``Episode.step`` with the step's lane state."""
        inf = self.ep.monitor.inf
        for ev in inf.events[self._seen :]:
            out = {**ev, "xy": self._xy()}
            if ev["kind"].startswith("collision_"):
                out["actor"] = self._actor(ev["kind"].removeprefix("collision_"))
            self.events.append(out)
        self._seen = len(inf.events)
        lane_m = {"off_lane": inf.off_lane_m, "wrong_way": inf.wrong_way_m}
        if self._stretch is not None and self._stretch["kind"] != lane_state:
            self._close()
        if lane_state in lane_m:
            if self._stretch is None:
                self._stretch = {"kind": lane_state, "t": round(self.ep.t, 2), "xy": self._xy(), "m": 0.0}
            self._stretch["m"] += lane_m[lane_state] - self._lane_m[lane_state]
            self._stretch["t_end"], self._stretch["xy_end"] = round(self.ep.t, 2), self._xy()
        self._lane_m = lane_m

    def _close(self) -> None:
        self._stretch["m"] = round(self._stretch["m"], 2)
        self.events.append(self._stretch)
        self._stretch = None

    def finish(self) -> list[dict[str, Any]]:
        if self._stretch is not None:
            self._close()
        if self.ep.reason in ("deviation", "blocked", "timeout"):
            self.events.append({"t": round(self.ep.t, 2), "kind": self.ep.reason, "xy": self._xy()})
        return sorted(self.events, key=lambda e: e["t"])


def _stage_latency(timings: dict[str, list[float]], start: dict[str, int]) -> dict[str, dict[str, float]]:
    out = {}
    for stage, values in timings.items():
        v = np.asarray(values[start.get(stage, 0) :], float)
        if len(v):
            out[stage] = {"n": int(len(v)), "total_s": float(v.sum()), "mean_ms": float(1000 * v.mean()),
                          "p50_ms": float(1000 * np.median(v)), "p95_ms": float(1000 * np.percentile(v, 95))}  # fmt: skip
    return out


def run_route(
    entry: RouteEntry,
    agent: Agent,
    config: EvalConfig | None = None,
    *,
    on_step: Callable[[Episode, Agent], None] | None = None,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Drive ``entry`` with ``agent`` until the route ends; its record (see :mod:`scoring`).

    :param on_step: called after every physics step (the video recorder)
    :param max_steps: stop after this many steps (reason ``"running"``); None: to the end
    """
    config = config or EvalConfig()
    episode = Episode(get_town(entry.town), entry.seed, config.episode_config(), route=entry.build_route())
    agent.reset(episode, entry.weather)  # the weather the php agent renders its cameras under
    start = {k: len(v) for k, v in agent.timings.items()}
    log = InfractionLog(episode)
    t0 = time.perf_counter()
    while not episode.done and (max_steps is None or episode.steps < max_steps):
        info = episode.step(agent.act(episode))
        log.update(info["lane"])
        if on_step is not None:
            on_step(episode, agent)
    wall = time.perf_counter() - t0
    inf = episode.monitor.inf
    record = {
        "format": ROUTE_FORMAT,
        "format_version": FORMAT_VERSION,
        "index": entry.index,
        "id": entry.id,
        "town": entry.town,
        "seed": entry.seed,
        "weather": entry.weather,
        "route": {"lanes": list(entry.lanes), "start_s": entry.start_s, "end_s": entry.end_s},
        "length_m": round(episode.route.length, 2),
        "outcome": {"reason": episode.reason or "running", "progress_m": round(episode.monitor.progress, 2),
                    "seconds": round(episode.t, 2), "steps": episode.steps, "timeout_s": round(episode.timeout, 2)},
        "driven_m": round(inf.driven_m, 2),
        "off_lane_m": round(inf.off_lane_m, 2),
        "wrong_way_m": round(inf.wrong_way_m, 2),
        "infractions": log.finish(),
        "latency": _stage_latency(agent.timings, start),
        "wall_s": round(wall, 3),
    }  # fmt: skip
    record["scores"] = {k: v for k, v in scoring.score_route(record).items() if k in ("RC", "IS", "DS")}
    return record


class RouteProgress:
    """Progress inside one route on a stream: an ``on_step`` callback for :func:`run_route`.

    ``bar``: a tqdm bar over the route's metres (route progress), the simulated time and the
    steps per second beside it, gone when the route ends (a terminal, one route at a time).
    Else one plain line every ``period`` wall seconds (a log file; several worker processes on
    one stream, whose lines never interleave within a line)::

        short-000 city: 123 / 457 m (27 %), sim 45.6 s, 89.1 steps/s

    :param entry: the route driven
    :param bar: a tqdm bar, else plain lines
    :param period: wall time between two lines [s] (lines only)
    :param stream: where to write (default: ``sys.stderr`` at the first step)
    :param clock: wall clock [s] (tests)
    """

    def __init__(self, entry: RouteEntry, *, bar: bool, period: float = PROGRESS_PERIOD_S,
                 stream: TextIO | None = None, clock: Callable[[], float] = time.monotonic) -> None:  # fmt: skip
        self.entry, self.bar, self.period, self.stream, self.clock = entry, bar, float(period), stream, clock
        self._bar: Any = None
        self._t0 = self._t_line = 0.0
        self._steps_line = 0
        self._started = False

    def _start(self, episode: Episode) -> None:
        self._started = True
        if self.stream is None:
            self.stream = sys.stderr
        self._t0 = self._t_line = self.clock()
        self._steps_line = episode.steps
        if self.bar:
            from tqdm import tqdm

            self._bar = tqdm(total=round(float(episode.route.length), 1), desc=self.entry.id, unit="m",
                             file=self.stream, leave=False, dynamic_ncols=True,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} m [{elapsed}{postfix}]")  # fmt: skip

    def __call__(self, episode: Episode, agent: Agent | None = None) -> None:
        """After a physics step of ``episode``."""
        if not self._started:
            self._start(episode)
        now = self.clock()
        if self._bar is not None:
            done = min(float(episode.monitor.progress), self._bar.total)
            rate = episode.steps / max(now - self._t0, 1e-9)
            self._bar.set_postfix_str(f"sim {episode.t:.1f} s, {rate:.1f} steps/s", refresh=False)
            self._bar.update(max(0.0, done - self._bar.n))
        elif now - self._t_line >= self.period:
            rate = (episode.steps - self._steps_line) / max(now - self._t_line, 1e-9)
            self.stream.write(self.line(episode, rate) + "\n")  # one write: whole lines from several workers
            self.stream.flush()
            self._t_line, self._steps_line = now, episode.steps

    def line(self, episode: Episode, steps_per_s: float) -> str:
        """The plain progress line of ``episode`` now."""
        total = float(episode.route.length)
        done = float(episode.monitor.progress)
        pct = 100.0 * min(1.0, done / max(total, 1e-6))
        return (f"{self.entry.id} {self.entry.town}: {done:.0f} / {total:.0f} m ({pct:.0f} %), "
                f"sim {episode.t:.1f} s, {steps_per_s:.1f} steps/s")  # fmt: skip

    def close(self) -> None:
        """End the bar (lines need nothing)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def route_progress_mode(progress: bool, workers: int, stream: TextIO | None = None) -> str | None:
    """How :func:`evaluate` shows progress inside a route: ``"bar"`` (one route at a time on a
    terminal), ``"lines"`` (a log file, or ``workers`` > 1: bars of several processes on one
    terminal would overwrite each other) or None (``progress`` off)."""
    if not progress:
        return None
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    return "bar" if workers == 1 and callable(isatty) and isatty() else "lines"


# -- many routes ----------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(
    spec: AgentSpec, config: EvalConfig, out: str, record: bool, progress: str | None = None, period: float = 0.0
) -> None:
    from php_cli.drive.agents import NETWORK_AGENTS  # spec.make() imports it too

    if spec.kind in NETWORK_AGENTS:  # the agents without a network never load torch
        import torch

        torch.set_num_threads(1)
    _WORKER.update(agent=spec.make(), config=config, out=Path(out), record=record, progress=progress, period=period)


def _run_one(entry: RouteEntry) -> dict[str, Any]:
    w = _WORKER
    return drive_and_write(entry, w["agent"], w["config"], w["out"], w["record"], w["progress"], w["period"])


def drive_and_write(
    entry: RouteEntry,
    agent: Agent,
    config: EvalConfig,
    out: Path,
    record: bool,
    progress: str | None = None,
    period: float = PROGRESS_PERIOD_S,
) -> dict[str, Any]:
    """Run one route (recording its video if asked) and write its record atomically.

    :param progress: progress inside the route on stderr, ``"bar"`` or ``"lines"`` (:class:`RouteProgress`); None: none
    :param period: wall time between two progress lines [s]
    """
    recorder = None
    if record:
        from php_cli.evaluate.record import RouteRecorder

        recorder = RouteRecorder(Path(out) / "videos" / f"{entry.index:03d}.mp4", entry, config.dt)
    shown = RouteProgress(entry, bar=progress == "bar", period=period) if progress else None
    callbacks = [c for c in (recorder.add if recorder else None, shown) if c is not None]

    def on_step(episode: Episode, agent: Agent) -> None:
        for callback in callbacks:
            callback(episode, agent)

    try:
        rec = run_route(entry, agent, config, on_step=on_step if callbacks else None)
    finally:
        if shown is not None:
            shown.close()
        if recorder is not None:
            recorder.close()
    write_record(out, rec)
    return rec


def progress_line(rec: dict[str, Any], done: int, total: int) -> str:
    s = rec["scores"]
    return (f"[{done}/{total}] {rec['id']:>24s} {rec['town']:>15s}  DS {s['DS']:5.1f}  RC {s['RC']:5.1f}  "
            f"IS {s['IS']:.2f}  {rec['outcome']['reason']:<9s} {rec['wall_s']:6.1f} s")  # fmt: skip


def evaluate(
    suite: Suite,
    indices: Sequence[int],
    out: Path,
    *,
    spec: AgentSpec,
    config: EvalConfig,
    agent: Agent | None = None,
    workers: int = 1,
    record: bool = False,
    progress: bool = True,
    progress_period: float | None = None,
) -> dict[int, dict[str, Any]]:
    """Drive the routes ``indices`` of ``suite`` that have no record in ``out`` yet; all their records.

    :param agent: an agent already built from ``spec`` (used when ``workers`` is 1)
    :param workers: processes; each builds its own agent from ``spec``
    :param progress: a line per finished route on stderr, and progress inside each route
        (:func:`route_progress_mode`: a bar on a terminal with one worker, else plain lines)
    :param progress_period: wall time between two progress lines inside a route [s];
        None: ``PROGRESS_PERIOD_S``
    """
    out = Path(out)
    clean_temporaries(out)
    have = load_records(out)
    todo = [suite.routes[i] for i in indices if i not in have]
    done = len(indices) - len(todo)
    mode = route_progress_mode(progress, workers if len(todo) > 1 else 1)
    period = PROGRESS_PERIOD_S if progress_period is None else float(progress_period)
    if todo and workers > 1:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(min(workers, len(todo)), _init_worker, (spec, config, str(out), record, mode, period)) as pool:
            for rec in pool.imap_unordered(_run_one, todo):
                have[rec["index"]] = rec
                done += 1
                if progress:
                    print(progress_line(rec, done, len(indices)), file=sys.stderr, flush=True)
    elif todo:
        agent = agent or spec.make()
        for entry in todo:
            rec = drive_and_write(entry, agent, config, out, record, mode, period)
            have[rec["index"]] = rec
            done += 1
            if progress:
                print(progress_line(rec, done, len(indices)), file=sys.stderr, flush=True)
    return {i: have[i] for i in indices}


def parse_slice(text: str, n: int) -> list[int]:
    """``"i:j"`` (Python slice bounds, either may be empty) -> route indices of a suite of ``n``."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"--routes {text!r}: expected i:j (e.g. 0:8)")
    try:
        lo, hi = (int(p) if p.strip() else None for p in parts)
    except ValueError:
        raise ValueError(f"--routes {text!r}: i and j must be whole numbers") from None
    indices = list(range(n))[slice(lo, hi)]
    if not indices:
        raise ValueError(f"--routes {text!r}: no route of the suite's {n} in that slice")
    return indices
