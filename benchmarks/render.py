"""Cost of rendering the four 224x224 camera views, per weather, in one run.

    python benchmarks/render.py                      # synthetic crossroads, all 13 weathers, 60 frames each
    python benchmarks/render.py --frames 200 --weathers ClearNoon ClearNight
    python benchmarks/render.py --town suburb        # also scenes recorded from an episode in a town
    python benchmarks/render.py --threads 2          # OpenCV on two threads (gen-data renders on one)
    python benchmarks/render.py --frames 0 --sample docs/img/cameras_sample.png   # just the sample image

The synthetic scene is a signalised crossroads of two-way roads (48 lanes, 15 cars, 3
pedestrians, a cone, 4 lights, 4 zebra crossings) with the ego approaching it; the ego
moves 5 m every frame (10 m/s at the dataset's 2 Hz), so the ground textures are redrawn
as they would be. Prints per weather the mean and median time of ``render_views`` for
the four views [ms] and per view, then over all weathers, with the 10th percentile, a
fair estimate of the cost on an idle machine when other jobs share it (the load average
is printed too). Goal: at most ~4 ms per frame (1 ms per view) on a 2-core machine.

For comparison it times highway-env's own top-down renderer (pygame, headless) drawing
one 224x224 image of a 4-lane road with 15 vehicles.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import cv2
import numpy as np

from php_cli.sensors.camera import CameraRig
from php_cli.sensors.render import compose_views, render_views
from php_cli.sensors.testing import crossroads_scene
from php_cli.sensors.weather import WEATHERS
from php_cli.world.scene import SceneState


def moving_crossroads(frames: int) -> list[SceneState]:
    """The crossroads with the ego 80 m .. 20 m before the centre, 5 m further each frame."""
    base = crossroads_scene(0, ego_distance=32.0)
    out = []
    for i in range(frames):
        pose = base.ego_pose.copy()
        pose[1] = -80.0 + 5.0 * (i % 13)
        out.append(replace(base, ego_pose=pose))
    return out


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


def time_weathers(scenes: list[SceneState], weathers: list[str], warmup: int = 5) -> dict[str, np.ndarray]:
    rig = CameraRig.default()
    times = {}
    for name in weathers:
        weather = WEATHERS[name]
        rng = np.random.default_rng(0)
        for scene in scenes[:warmup]:
            render_views(scene, rig, weather, rng)
        t = []
        for scene in scenes:
            t0 = time.perf_counter()
            render_views(scene, rig, weather, rng)
            t.append(time.perf_counter() - t0)
        times[name] = 1000.0 * np.array(t)
    return times


def report(title: str, times: dict[str, np.ndarray], views: int = 4) -> None:
    print(f"\n{title}  (load average {os.getloadavg()[0]:.1f})")
    print(f"{'weather':16s} {'frame mean':>10s} {'frame p50':>10s} {'frame p10':>10s} {'view mean':>10s}   [ms]")
    rows = [*times.items(), ("all", np.concatenate(list(times.values())))]
    for name, t in rows:
        print(f"{name:16s} {t.mean():10.2f} {np.median(t):10.2f} {np.percentile(t, 10):10.2f} {t.mean() / views:10.2f}")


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

    scenes = moving_crossroads(args.frames)
    s = scenes[0]
    print(f"crossroads: {len(s.lanes)} lanes, {len(s.agents)} agents, {len(s.lights)} lights, "
          f"{len(s.crosswalks.corners)} crosswalks")  # fmt: skip
    report("Synthetic crossroads, ego moving 5 m per frame", time_weathers(scenes, args.weathers))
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
