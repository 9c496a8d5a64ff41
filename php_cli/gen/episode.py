"""One raw episode: the work plan's unit ``(town, seed)`` simulated, sensed and tabulated.

The expert drives the ego at ``dt`` steps. After ``warmup`` a frame is recorded every
``steps_per_frame`` steps (2 Hz by default) until ``frames`` frames or the episode's end.
A frame holds the scene state and sensors seen after a step, and the expert's control
of the next step (the one it chooses from that state). The simulation then runs on, up
to ``plan_horizon`` m or ``plan_tail`` s more, so that every frame's ``plan_path`` can be
the expert's actual future: the ego's positions from that frame on, resampled every 1 m
by arc length over ``plan_horizon`` m, extended along the route where the ego drove less
(episode end). The planned lanes are thus the lanes the expert really drives through.

Randomness: the episode's own generator (``Episode``), one for rendering and one for
IMU/GPS noise, all seeded from ``(town, seed)``; an episode is a pure function of its
unit and the config, whatever ran before it in the process.

Generated towns: a towns entry ``procedural`` gives every episode its own town,
``proc-<episode seed>``; ``procedural:N`` takes the pool ``proc-0`` .. ``proc-(N-1)`` in
turn (the k-th episode of that entry drives ``proc-(k % N)``). A generated town is drawn
with ``GenConfig.procedural``; the episode key carries its ``town_seed``, and its
``town_spec`` (JSON) when that spec is not the default, so that the town can be built again
(``php_cli.world.towns.procedural_town``).
"""

from __future__ import annotations

import json
import time
import zlib
from collections import defaultdict
from dataclasses import asdict, dataclass, field, replace

import cv2
import numpy as np
import pyarrow as pa

from php_cli.gen.config import PROCEDURAL, GenConfig, pool_size
from php_cli.gen.noise import SteeringNoise
from php_cli.gen.schema import frames_table
from php_cli.sensors.camera import CameraRig
from php_cli.sensors.imu import gps_readings, imu_readings
from php_cli.sensors.render import opencv_threads, render_views
from php_cli.sensors.weather import get_weather
from php_cli.world.driver import STEER_MAX
from php_cli.world.scene import SceneState
from php_cli.world.sim import Episode, EpisodeConfig
from php_cli.world.town import Town
from php_cli.world.towns import ProceduralSpec, get_town, procedural_seed, procedural_town
from php_cli.world.towns.procedural import town_name

SEED_STRIDE = 100003  # episode i of base seed b simulates seed b * SEED_STRIDE + i


@dataclass(frozen=True)
class WorkUnit:
    """One episode of the work plan."""

    episode_index: int
    town: str
    seed: int
    weather: str


def pick_weather(seed: int, weathers: list[str]) -> str:
    """The weather of the episode with this seed: a seeded draw from ``weathers``."""
    return weathers[int(np.random.default_rng([seed, 0x57EA]).integers(len(weathers)))]


def work_plan(cfg: GenConfig, num_shards: int = 1, shard_index: int = 0) -> list[WorkUnit]:
    """The episodes of ``cfg``, or of its part ``shard_index`` of ``num_shards`` (i % N == I)."""
    units = []
    for i in range(shard_index, cfg.episodes, num_shards):
        seed = cfg.seed * SEED_STRIDE + i
        town = episode_town(cfg.towns[i % len(cfg.towns)], i // len(cfg.towns), seed)
        units.append(WorkUnit(i, town, seed, pick_weather(seed, cfg.weathers)))
    return units


def episode_town(entry: str, turn: int, seed: int) -> str:
    """The town an episode of the towns entry ``entry`` drives: the entry itself, or for ``procedural``
    the generated town of the episode's ``seed``, for ``procedural:N`` pool town ``turn % N`` (``turn``:
    how many episodes of this entry came before)."""
    if entry == PROCEDURAL:
        return town_name(seed)
    n = pool_size(entry)
    return entry if n is None else town_name(turn % n)


def resolve_town(name: str, spec: ProceduralSpec) -> Town:
    """The town an episode drives: a generated town drawn with ``spec``, any other by name."""
    seed = procedural_seed(name)
    return get_town(name) if seed is None else procedural_town(seed, spec)


def town_key(name: str, spec: ProceduralSpec) -> dict:
    """What an episode key records of a generated town, so that it can be built again: its seed, and
    its spec (JSON) where that is not the default; nothing for a hand-made town."""
    seed = procedural_seed(name)
    if seed is None:
        return {}
    key = {"town_seed": seed}
    if spec != ProceduralSpec():
        key["town_spec"] = json.dumps(asdict(spec), sort_keys=True)
    return key


def camera_rig(cfg: GenConfig) -> CameraRig:
    width, height = cfg.image_size
    return CameraRig.default(focus=cfg.focus_camera, width=width, height=height)


@dataclass
class EpisodeResult:
    unit: WorkUnit
    key: dict  # the writer's episode key: episode_index, town, seed, weather, route_length, outcome
    table: pa.Table | None  # None when the episode ended before its first frame
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage
    steps: int = 0  # physics steps simulated (warm-up and plan tail included)

    @property
    def frames(self) -> int:
        return 0 if self.table is None else self.table.num_rows


@dataclass
class _Recording:
    steps: list[int] = field(default_factory=list)  # physics step of each frame
    scenes: list[SceneState] = field(default_factory=list)
    timestamps: list[float] = field(default_factory=list)
    speeds: list[float] = field(default_factory=list)
    controls: list[tuple[float, float]] = field(default_factory=list)


RENDER_STREAM, SENSOR_STREAM, NOISE_STREAM = 1, 2, 3  # the tags of an episode's generators


def episode_rng(town: str, seed: int, tag: int) -> np.random.Generator:
    """The generator ``tag`` (``RENDER_STREAM``, ...) of the episode ``(town, seed)``."""
    return np.random.default_rng([int(seed), zlib.crc32(town.encode()), tag])


def render_rng(town: str, seed: int) -> np.random.Generator:
    """The render generator of the episode ``(town, seed)``: gen-data's, and the php agent's live cameras'."""
    return episode_rng(town, seed, RENDER_STREAM)


def encode_view(view: np.ndarray, image_format: str, jpeg_quality: int) -> bytes:
    """A camera view (H, W, 3) uint8 RGB as a dataset stores it: ``jpg`` at ``jpeg_quality`` or ``png``."""
    ext, params = (
        (".jpg", [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        if image_format == "jpg"
        else (".png", [cv2.IMWRITE_PNG_COMPRESSION, 3])
    )
    ok, buf = cv2.imencode(ext, cv2.cvtColor(view, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise RuntimeError(f"cannot encode a camera view as {image_format}")
    return buf.tobytes()


def generate_episode(unit: WorkUnit, cfg: GenConfig) -> EpisodeResult:
    """Simulate, sense and tabulate one episode (``RAW_FRAME_SCHEMA`` rows)."""
    timings: dict[str, float] = defaultdict(float)
    t0 = time.perf_counter()
    ep = Episode(
        resolve_town(unit.town, cfg.procedural),
        unit.seed,
        EpisodeConfig(dt=cfg.dt, route_length=cfg.route_length, traffic=cfg.traffic, pedestrians=cfg.pedestrians),
    )
    timings["setup"] += time.perf_counter() - t0  # town (built once per process), route, traffic
    rec, xy, heading = _simulate(ep, cfg, timings, unit)
    key = {**asdict(unit), **town_key(unit.town, cfg.procedural), "route_length": round(float(ep.route.length), 3),
           "outcome": ep.reason or "running"}  # fmt: skip
    if not rec.scenes:
        return EpisodeResult(unit, key, None, dict(timings), ep.steps)

    t0 = time.perf_counter()
    paths = future_paths(xy, np.array(rec.steps), ep.route_path_ahead(cfg.plan_horizon), cfg.plan_horizon)
    scenes = [replace(s, plan_path=p) for s, p in zip(rec.scenes, paths, strict=True)]
    sensors = episode_rng(unit.town, unit.seed, SENSOR_STREAM)
    accel, yaw_rate = imu_readings(xy, heading, np.array(rec.steps), cfg.dt, sensors, cfg.sensors)
    gps = gps_readings(xy[rec.steps], sensors, cfg.sensors)
    timings["sensors"] += time.perf_counter() - t0

    images = render_and_encode(scenes, unit, cfg, timings)
    t0 = time.perf_counter()
    table = frames_table(
        episode_index=unit.episode_index,
        town=unit.town,
        seed=unit.seed,
        weather=unit.weather,
        timestamp=np.array(rec.timestamps),
        images=images,
        speed=np.array(rec.speeds),
        accel=accel,
        yaw_rate=yaw_rate,
        gps=gps,
        controls=np.array(rec.controls, np.float64).reshape(-1, 2),
        scenes=scenes,
    )
    timings["table"] += time.perf_counter() - t0
    return EpisodeResult(unit, key, table, dict(timings), ep.steps)


def recorded_control(ep: Episode, steer_offset: float) -> tuple[float, float]:
    """The control a frame records: what the ego did, but the expert's own steering (within the
    ego's bounds) while noise was added to it, so that the data shows the expert's command."""
    executed = ep.last_action
    steer = float(executed["steering"])
    if steer_offset:
        steer = float(np.clip(ep.expert_action["steering"], -STEER_MAX, STEER_MAX))
    return steer, float(executed["acceleration"])


def _simulate(
    ep: Episode, cfg: GenConfig, timings: dict[str, float], unit: WorkUnit
) -> tuple[_Recording, np.ndarray, np.ndarray]:
    """Drive the episode; the frames and the ego's track (pose after every step, step 0 = start)."""
    rec = _Recording()
    xy = [np.array(ep.ego.position, np.float64)]
    heading = [float(ep.ego.heading)]
    odometer = [0.0]  # arc length driven up to each step [m]

    noise = SteeringNoise(cfg.noise, episode_rng(unit.town, unit.seed, NOISE_STREAM), cfg.dt)

    def advance() -> float:
        t0 = time.perf_counter()
        offset = noise.offset()
        ep.step(steer_offset=offset)
        timings["simulate"] += time.perf_counter() - t0
        xy.append(np.array(ep.ego.position, np.float64))
        heading.append(float(ep.ego.heading))
        odometer.append(odometer[-1] + float(np.linalg.norm(xy[-1] - xy[-2])))
        return offset

    next_frame = cfg.warmup_steps
    while not ep.done and len(rec.scenes) < cfg.frames:
        if ep.steps == next_frame:
            t0 = time.perf_counter()
            rec.scenes.append(ep.scene_state())
            timings["scene"] += time.perf_counter() - t0
            rec.steps.append(ep.steps)
            rec.timestamps.append(ep.t)
            rec.speeds.append(float(ep.ego.speed))
            offset = advance()
            rec.controls.append(recorded_control(ep, offset))
            next_frame += cfg.steps_per_frame
        else:
            advance()
    if rec.steps:
        last_step, tail_steps = rec.steps[-1], round(cfg.plan_tail / cfg.dt)
        while (
            not ep.done and odometer[-1] - odometer[last_step] < cfg.plan_horizon and ep.steps - last_step < tail_steps
        ):
            advance()
    return rec, np.array(xy), np.array(heading)


def future_paths(track: np.ndarray, steps: np.ndarray, ahead: np.ndarray, horizon: float) -> list[np.ndarray]:
    """Each frame's future path: the track from its step on, then ``ahead``, every 1 m over ``horizon`` m.

    :param track: (S, 2) ego positions after every physics step [m]
    :param steps: (F,) the frames' steps, indexes into ``track``
    :param ahead: (K, 2) the route from the ego's last progress on (may be empty) [m]
    :return: F float32 arrays (n_i, 2) [m], the first point the ego's position at the frame
    """
    line = np.concatenate([track, ahead[1:]]) if len(ahead) > 1 else track
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 1e-9])  # a standing ego repeats its position
    cum_k, line_k = cum[keep], line[keep]
    paths = []
    for k in np.asarray(steps):
        length = min(horizon, cum[-1] - cum[k])
        s = cum[k] + np.arange(0.0, length + 1e-6, 1.0)
        path = np.stack([np.interp(s, cum_k, line_k[:, 0]), np.interp(s, cum_k, line_k[:, 1])], axis=-1)
        paths.append(path.astype(np.float32))
    return paths


def render_and_encode(
    scenes: list[SceneState], unit: WorkUnit, cfg: GenConfig, timings: dict[str, float]
) -> dict[str, list[bytes]]:
    """Each camera's images of ``scenes``, encoded as ``cfg.image_format``."""
    rig = camera_rig(cfg)
    weather = get_weather(unit.weather)
    rng = render_rng(unit.town, unit.seed)
    out: dict[str, list[bytes]] = {name: [] for name in rig.names}
    with opencv_threads(1):  # faster for views this small, and fair to the other worker processes
        for k, scene in enumerate(scenes):
            t0 = time.perf_counter()
            views = render_views(scene, rig, weather, rng, cfg.render)
            t1 = time.perf_counter()
            if k == 0:
                # The first frame of an episode fills the renderer's caches (weather maps, the
                # lanes' shapes, ground cells): kept apart so benchmarks can show it.
                timings["render_first"] += t1 - t0
            for name in rig.names:
                out[name].append(encode_view(views[name], cfg.image_format, cfg.jpeg_quality))
            timings["render"] += t1 - t0
            timings["encode"] += time.perf_counter() - t1
    return out
