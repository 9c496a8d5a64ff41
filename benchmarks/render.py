"""Cost of rendering the four 224x224 camera views, per weather, in one run.

    nice -n 15 python benchmarks/render.py                 # synthetic crossroads, all 13 weathers, 60 frames each
    nice -n 15 python benchmarks/render.py --frames 200 --weathers ClearNoon ClearNight
    nice -n 15 python benchmarks/render.py --town suburb   # also scenes recorded from an episode in a town
    nice -n 15 python benchmarks/render.py --threads 2     # OpenCV on two threads (gen-data renders on one)
    nice -n 15 python benchmarks/render.py --frames 0 --sample docs/img/cameras_sample.png   # just the sample image

The synthetic scene is a signalised crossroads of two-way roads (48 lanes, 15 cars, 3
pedestrians, a cone, 4 lights, 4 zebra crossings). Two drives are timed, one after the
other, per weather:

- **drive**: the ego drives up the south arm, through the junction and up the north arm,
  5 m further every frame (10 m/s at the dataset's 2 Hz) and never back over the same
  ground, as on a route: the coarse ground texture, cached per 16 m cell, is redrawn
  whenever the ego enters a new cell (every 3.2 frames); the frames where it was are
  counted and printed. Cars the ego would overlap are left out of its frame.
- **loop**: 13 poses 80 .. 20 m before the centre, over and over: they fit in 4 cells,
  which the cache holds, so after the first pass the coarse ground is never redrawn. This
  is what the benchmark timed before; its ratio to the drive is what the cache saves.

Prints per weather the mean and median wall time of ``render_views`` for the four views
[ms], the mean CPU time of the rendering thread (what rendering costs when other jobs
share the machine and stretch the wall time; the load average is printed too) and per
view, then over all weathers, and the drive/loop ratio of the means. Goal: at most ~4 ms
per frame (1 ms per view) on a 2-core machine.

For comparison it times highway-env's own top-down renderer (pygame, headless) drawing
one 224x224 image of a 4-lane road with 15 vehicles.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import fields, replace

import cv2
import numpy as np

from php_cli.sensors import ground
from php_cli.sensors.camera import CameraRig
from php_cli.sensors.render import compose_views, render_views
from php_cli.sensors.testing import crossroads_scene
from php_cli.sensors.weather import WEATHERS
from php_cli.world.scene import SceneState


def _ego_at(base: SceneState, y: float) -> SceneState:
    """``base`` with the ego at ``y`` on its lane (heading north) and the cars it would overlap left out."""
    pose = base.ego_pose.copy()
    pose[1] = y
    a = base.agents
    keep = np.flatnonzero(np.linalg.norm(a.xy - pose[None, :2], axis=1) > (a.length + base.ego_size[0]) / 2 + 1.0)
    agents = replace(a, **{f.name: getattr(a, f.name)[keep] for f in fields(a)})
    return replace(base, ego_pose=pose, agents=agents)


def driving_crossroads(frames: int) -> list[SceneState]:
    """The ego driving north through the crossroads, 5 m a frame from 125 m before the centre to 125 m
    past it (51 poses), then again from the start (the cache holds 4 cells: none is left by then)."""
    base = crossroads_scene(0, ego_distance=32.0)
    return [_ego_at(base, -125.0 + 5.0 * (i % 51)) for i in range(frames)]


def looping_crossroads(frames: int) -> list[SceneState]:
    """The ego 80 m .. 20 m before the centre, 5 m further each frame, 13 poses over and over."""
    base = crossroads_scene(0, ego_distance=32.0)
    return [_ego_at(base, -80.0 + 5.0 * (i % 13)) for i in range(frames)]


def town_scenes(name: str, frames: int) -> list[SceneState]:
    """Scene states every 0.5 s of an expert episode in a town (recorded before timing)."""
    from php_cli.world.sim import Episode
    from php_cli.world.towns import get_town

    episode = Episode(get_town(name), 1001)
    out = []
    while len(out) < frames and not episode.done:
        for _ in range(5):
            episode.step()
        out.append(episode.scene_state())
    return out


def time_weathers(scenes: list[SceneState], weathers: list[str], warmup: int = 5) -> dict[str, dict[str, np.ndarray]]:
    """Per weather: wall and thread CPU time of each frame [ms], and whether the coarse ground was redrawn."""
    rig = CameraRig.default()
    times = {}
    for name in weathers:
        weather = WEATHERS[name]
        rng = np.random.default_rng(0)
        ground._FAR.clear()  # each weather starts as a drive would: no coarse texture of the scene yet
        for scene in scenes[:warmup]:
            render_views(scene, rig, weather, rng)
        wall, cpu, redrawn = [], [], []
        for scene in scenes:
            known = set(ground._FAR)
            t0, c0 = time.perf_counter(), time.thread_time()
            render_views(scene, rig, weather, rng)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - t0)
            redrawn.append(bool(set(ground._FAR) - known))
        times[name] = {"wall": 1000.0 * np.array(wall), "cpu": 1000.0 * np.array(cpu), "redrawn": np.array(redrawn)}
    return times


def report(title: str, times: dict[str, dict[str, np.ndarray]], views: int = 4) -> None:
    print(f"\n{title}  (load average {os.getloadavg()[0]:.1f})")
    print(f"{'weather':16s} {'frame mean':>10s} {'frame p50':>10s} {'CPU mean':>10s} {'view mean':>10s} {'view CPU':>10s}"
          f"   [ms]  far ground redrawn")  # fmt: skip
    every = {k: np.concatenate([t[k] for t in times.values()]) for k in ("wall", "cpu", "redrawn")}
    for name, t in [*times.items(), ("all", every)]:
        w, c = t["wall"], t["cpu"]
        print(f"{name:16s} {w.mean():10.2f} {np.median(w):10.2f} {c.mean():10.2f} {w.mean() / views:10.2f} "
              f"{c.mean() / views:10.2f}   {t['redrawn'].sum()} of {len(w)} frames")  # fmt: skip


def highway_env_topdown(frames: int) -> float | None:
    """ms per 224x224 image from highway-env's pygame renderer, or None if pygame will not start."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    try:
        import pygame
        from highway_env.road.graphics import RoadGraphics, WorldSurface
        from highway_env.road.road import Road, RoadNetwork
        from highway_env.vehicle.kinematics import Vehicle

        pygame.display.init()
        pygame.display.set_mode((1, 1))
    except Exception as err:  # noqa: BLE001  any failure to start pygame only skips the comparison
        print(f"highway-env comparison skipped: {err}")
        return None
    net = RoadNetwork.straight_road_network(4, length=1000)
    road = Road(network=net, np_random=np.random.RandomState(0))
    for i in range(15):
        road.vehicles.append(Vehicle(road, net.get_lane(("0", "1", i % 4)).position(20 + 15 * i, 0)))
    surface = WorldSurface((224, 224), 0, pygame.Surface((224, 224)))
    surface.scaling = 224 / 100.0  # 100 m across, like the cameras' range

    def frame() -> np.ndarray:
        surface.move_display_window_to(road.vehicles[0].position)
        RoadGraphics.display(road, surface)
        RoadGraphics.display_traffic(road, surface, offscreen=True)
        return pygame.surfarray.array3d(surface)

    frame()
    t0 = time.perf_counter()
    for _ in range(frames):
        frame()
    return 1000.0 * (time.perf_counter() - t0) / frames


def write_sample(path: str, weathers: tuple[str, ...] = ("ClearNoon", "HardRainNoon", "ClearNight")) -> None:
    """The crossroads from all four cameras, one row per weather, labelled (no sensor noise: it would
    triple the PNG)."""
    scene = crossroads_scene(0, ego_distance=21.0)
    rows = []
    for name in weathers:
        weather = replace(WEATHERS[name], noise_sigma=0.0)
        tiled = compose_views(render_views(scene, CameraRig.default(), weather, np.random.default_rng(0)))
        cv2.putText(tiled, name, (tiled.shape[1] - 8 - 9 * len(name), 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
        rows.extend([tiled, np.full((4, tiled.shape[1], 3), 255, np.uint8)])
    cv2.imwrite(path, cv2.cvtColor(np.concatenate(rows[:-1]), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=60, help="frames per weather")
    parser.add_argument("--weathers", nargs="+", default=list(WEATHERS), choices=list(WEATHERS))
    parser.add_argument("--town", default=None, help="also time scenes recorded in this town")
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1, as php gen-data renders)")
    parser.add_argument("--sample", default=None, help="write the four views under three weathers to this PNG")
    args = parser.parse_args()
    if args.sample:
        write_sample(args.sample)
        print(f"wrote {args.sample}")
    if args.frames <= 0:
        return
    cv2.setNumThreads(args.threads)
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads, {os.cpu_count()} CPUs")

    s = crossroads_scene(0)
    print(f"crossroads: {len(s.lanes)} lanes, {len(s.agents)} agents, {len(s.lights)} lights, "
          f"{len(s.crosswalks.corners)} crosswalks")  # fmt: skip
    drive = time_weathers(driving_crossroads(args.frames), args.weathers)
    report("Synthetic crossroads, drive: 5 m per frame, never back", drive)
    loop = time_weathers(looping_crossroads(args.frames), args.weathers)
    report("Synthetic crossroads, loop: 13 poses in 4 cached cells, over and over", loop)
    ratio = {n: drive[n]["wall"].mean() / loop[n]["wall"].mean() for n in args.weathers}
    cpu_ratio = {n: drive[n]["cpu"].mean() / loop[n]["cpu"].mean() for n in args.weathers}
    print("\ndrive / loop, mean frame time: wall " + ", ".join(f"{n} {r:.2f}" for n, r in ratio.items()))
    print("drive / loop, mean frame time: CPU  " + ", ".join(f"{n} {r:.2f}" for n, r in cpu_ratio.items()))
    all_wall = np.concatenate([t["wall"] for t in drive.values()]).mean()
    all_cpu = np.concatenate([t["cpu"] for t in drive.values()]).mean()
    print(f"SUMMARY render (drive): {all_wall / 4:.2f} ms per view wall, {all_cpu / 4:.2f} ms CPU; drive / loop "
          f"{min(ratio.values()):.2f}-{max(ratio.values()):.2f} wall, {min(cpu_ratio.values()):.2f}-"
          f"{max(cpu_ratio.values()):.2f} CPU")  # fmt: skip
    if args.town:
        scenes = town_scenes(args.town, args.frames)
        lanes = np.mean([len(x.lanes) for x in scenes])
        agents = np.mean([len(x.agents) for x in scenes])
        report(f"Town {args.town}: {len(scenes)} frames, {lanes:.0f} lanes and {agents:.0f} agents on average",
               time_weathers(scenes, args.weathers))  # fmt: skip
    ms = highway_env_topdown(max(20, args.frames))
    if ms is not None:
        print(f"\nhighway-env top-down renderer (pygame), one 224x224 image, 4 lanes, 15 vehicles: {ms:.2f} ms")


if __name__ == "__main__":
    main()
