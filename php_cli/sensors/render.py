"""The camera renderer: a frame's :class:`SceneState` into one RGB image per camera.

Per frame the ground is rasterised once (:mod:`php_cli.sensors.ground`) and the standing
things are turned into lit quads once (:mod:`php_cli.sensors.boxes`); per camera the
ground is warped in, the quads painted far to near, then rain and sensor noise added.
Rain and noise come from banks generated once and sampled at random offsets drawn from
``rng``, which keeps them cheap and the output a pure function of the inputs and the seed.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache

import cv2
import numpy as np

from php_cli.sensors.background import render_background
from php_cli.sensors.boxes import paint_quads, project_quads, scene_quads
from php_cli.sensors.camera import CameraRig
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.ground import rasterise_ground
from php_cli.sensors.weather import Weather
from php_cli.world.scene import SceneState

__all__ = ["RenderConfig", "compose_views", "opencv_threads", "render_views"]


@contextmanager
def opencv_threads(count: int) -> Iterator[None]:
    """Run the body with OpenCV's thread pool at ``count`` threads (process-wide), then restore it.

    The renderer's OpenCV calls are small (a 224x224 view is a few hundred microseconds of
    work): handing them to a pool costs more than it saves (``benchmarks/gen_data.py`` ran
    about 10 % faster on one thread than on two here), and a run with one worker process
    per core must not have each process's pool compete for every core.
    """
    previous = cv2.getNumThreads()
    cv2.setNumThreads(count)
    try:
        yield
    finally:
        cv2.setNumThreads(previous)


def render_views(
    scene: SceneState,
    rig: CameraRig,
    weather: Weather,
    rng: np.random.Generator,
    config: RenderConfig | None = None,
) -> dict[str, np.ndarray]:
    """Render every camera of ``rig``: ``{name: (H, W, 3) uint8 RGB}``, in rig order."""
    config = config or RenderConfig()
    ground = rasterise_ground(scene, weather, config)
    quads = project_quads(scene_quads(scene, weather, config), scene.ego_pose, tuple(rig), weather, config)
    views = {}
    for cam, draws in zip(rig, quads, strict=True):
        image = render_background(ground, scene.ego_pose, cam, weather, config)
        if draws is not None:
            paint_quads(image, draws, cam, weather, config)
        if weather.rain > 0:
            layer = _rain_bank(cam.width, cam.height, weather.rain)
            cv2.add(image, _window(layer, cam.width, cam.height, rng), dst=image)
        if weather.noise_sigma > 0:
            up, down = _noise_bank(cam.width, cam.height, weather.noise_sigma)
            oy, ox = rng.integers(0, cam.height), rng.integers(0, cam.width)
            window = np.s_[oy : oy + cam.height, ox : ox + cam.width]
            cv2.add(image, up[window], dst=image)
            cv2.subtract(image, down[window], dst=image)
        views[cam.name] = image
    return views


def _window(bank: np.ndarray, width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """A random (height, width) window of a bank twice that size."""
    oy, ox = rng.integers(0, height), rng.integers(0, width)
    return bank[oy : oy + height, ox : ox + width]


@lru_cache(maxsize=16)
def _noise_bank(width: int, height: int, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian sensor noise [DN] split into its positive and negative parts (uint8 each): one
    (H, W, 3) period of it repeated to (2H, 2W, 3), so any window is one slice. Two saturating
    uint8 operations cost a tenth of one mixed-type addition."""
    up, down = _unit_noise(width, height)
    return tuple(np.tile(cv2.convertScaleAbs(part, alpha=sigma), (2, 2, 1)) for part in (up, down))


@lru_cache(maxsize=4)
def _unit_noise(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit Gaussian noise (H, W, 3) float32, as its positive part and its negated negative part."""
    noise = np.random.default_rng(7).standard_normal((height, width, 3), dtype=np.float32)
    return np.maximum(noise, 0.0), np.maximum(-noise, 0.0)


@lru_cache(maxsize=16)
def _rain_bank(width: int, height: int, rain: float) -> np.ndarray:
    """Rain streaks (2H, 2W, 3) uint8 to add to an image: slanted, faint, denser and longer with ``rain``."""
    rng = np.random.default_rng(11)
    w, h = 2 * width, 2 * height
    layer = np.zeros((h, w, 3), np.uint8)
    scale = height / 224.0
    count = int(rain * 500 * (w * h) / (448 * 448))
    start = rng.uniform(0, 1, (count, 2)) * [w, h]
    length = rng.uniform(5, 14, count) * (0.6 + 0.6 * rain) * scale
    angle = np.deg2rad(rng.normal(100.0, 4.0, count))  # mostly down, a little wind
    end = start + length[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    segs = np.round(np.stack([start, end], axis=1) * 16).astype(np.int32)
    bright = rng.uniform(0, 1, count)
    for level, sel in ((22 + 18 * rain, bright < 0.7), (40 + 30 * rain, bright >= 0.7)):
        cv2.polylines(layer, segs[sel], False, (level, level, level * 1.05), 1, cv2.LINE_AA, 4)
    return layer


def compose_views(
    images: dict[str, np.ndarray], order: tuple[str, ...] = ("front", "left", "right", "back")
) -> np.ndarray:
    """Tile the views side by side with their names, for ``php view`` (uint8 RGB)."""
    names = [n for n in order if n in images] + [n for n in images if n not in order]
    h = max(images[n].shape[0] for n in names)
    gap = 4
    tiles = []
    for name in names:
        img = images[name]
        tile = np.zeros((h, img.shape[1], 3), np.uint8)
        tile[: img.shape[0]] = img
        scale = max(0.35, img.shape[0] / 500.0)
        (tw, th), base = cv2.getTextSize(name, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        cv2.rectangle(tile, (0, 0), (tw + 8, th + base + 6), (0, 0, 0), -1)
        cv2.putText(tile, name, (4, th + 3), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.extend([tile, np.full((h, gap, 3), 255, np.uint8)])
    return np.concatenate(tiles[:-1], axis=1)
