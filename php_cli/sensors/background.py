"""A camera's background: the ground textures warped in, lit and fogged, and the sky above.

The ground is flat and the camera rigid, so every pixel always sees the ground at the
same ego-frame point and distance: lighting (ambient, sun, the ego's headlights at
night), fog and wet sheen are per-pixel constants of a camera and a weather, cached as
two maps ``A`` and ``B``; a frame costs two warps and ``pixel = texture * A / 128 + B``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from php_cli.sensors.camera import CameraConfig, ground_homography, pixel_rays
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.ground import GRASS, Ground, GroundTexture, wet
from php_cli.sensors.weather import Weather

A_SCALE = 128.0  # A maps store a light factor * 128, so lighting up to 2x fits in uint8
FRONT_BUMPER = 2.3  # the ego's headlights sit this far ahead of its centre [m]


def haze(distance: np.ndarray, weather: Weather, config: RenderConfig) -> np.ndarray:
    """Fog weight at a distance [m]: exponential fog, plus a fade to fog colour by ``ground_range``."""
    d = np.asarray(distance, dtype=float)
    fog = 1.0 - np.exp(-weather.fog_density * d)
    r0, r1 = config.haze_start * config.ground_range, config.ground_range
    t = np.clip((d - r0) / (r1 - r0), 0.0, 1.0)
    return 1.0 - (1.0 - fog) * (1.0 - t * t * (3 - 2 * t))


def sky_colour(elevation: np.ndarray, weather: Weather) -> np.ndarray:
    """RGB (..., 3) of the sky at an elevation above the horizon [rad]."""
    t = np.clip(np.asarray(elevation) / (np.pi / 2), 0.0, 1.0) ** 0.55
    return (1 - t)[..., None] * np.asarray(weather.sky_horizon) + t[..., None] * np.asarray(weather.sky_top)


def headlight(xy_ego: np.ndarray, weather: Weather) -> np.ndarray:
    """RGB light factor (..., 3) the ego's own lamps cast at ego-frame ground points (night only)."""
    xy = np.asarray(xy_ego, dtype=float)
    out = np.zeros((*xy.shape[:-1], 3))
    if not weather.night or weather.headlights <= 0:
        return out
    fx = xy[..., 0] - FRONT_BUMPER
    beam = np.zeros(xy.shape[:-1])
    for lamp_y in (-0.7, 0.7):
        angle = np.arctan2(xy[..., 1] - lamp_y, np.maximum(fx, 1e-3))
        beam += np.exp(-((angle / 0.32) ** 2))
    d = np.hypot(fx, xy[..., 1])
    beam *= (fx > 0) * np.clip(fx / 3.0, 0.0, 1.0) / (1.0 + (d / 14.0) ** 2)
    behind = -xy[..., 0] - FRONT_BUMPER
    rear = np.exp(-(np.maximum(behind, 0.0) ** 2 + xy[..., 1] ** 2) / 4.0) * (behind > -0.5)
    out += weather.headlights * 0.9 * beam[..., None] * np.array([1.0, 0.95, 0.82])
    out += weather.headlights * 0.12 * rear[..., None] * np.array([1.0, 0.1, 0.08])
    return out


@dataclass(frozen=True)
class CameraGround:
    """What a camera needs to turn the textures into its background, fixed for a camera and weather."""

    a: np.ndarray  # (H, W, 3) uint8 light factor * 128 (0 on the sky and wholly fogged ground)
    b: np.ndarray  # (H, W, 3) uint8 fog, sheen and sky
    first_row: int  # rows above this show no ground
    near_row: int  # rows from this one down see only ground within the fine texture


@lru_cache(maxsize=64)
def camera_ground(cam: CameraConfig, weather: Weather, config: RenderConfig) -> CameraGround:
    """The maps for ``pixel = texture * A / 128 + B`` and the rows each texture serves."""
    rays = pixel_rays(cam)  # (H, W, 3) ego frame
    down = -rays[..., 2]
    ground = down > 1e-4
    t = np.where(ground, cam.z / np.maximum(down, 1e-4), 0.0)  # distance from the camera [m]
    hit = np.array([cam.x, cam.y])[None, None] + t[..., None] * rays[..., :2]  # ego-frame ground point
    reach = np.where(ground, np.hypot(hit[..., 0], hit[..., 1]), np.inf)  # from the ego centre [m]
    fog = haze(np.where(ground, np.maximum(t, reach), 1e9), weather, config)
    sun = weather.sun_direction()
    light = np.asarray(weather.ambient) + np.asarray(weather.sun) * max(sun[2], 0.0)
    light = light[None, None, :] + headlight(hit, weather)
    grazing = np.arcsin(np.clip(down, 0.0, 1.0))
    fresnel = 0.03 + 0.97 * (1.0 - np.sin(grazing)) ** 5
    sheen = (weather.wetness * 0.55 * fresnel)[..., None] * sky_colour(grazing, weather)
    a = np.where(ground[..., None], (1.0 - fog)[..., None] * light * A_SCALE, 0.0)
    fog_rgb = fog[..., None] * np.asarray(weather.fog_colour) + (1.0 - fog)[..., None] * sheen
    b = np.where(ground[..., None], fog_rgb, sky_colour(np.arcsin(np.clip(rays[..., 2], 0.0, 1.0)), weather))
    a = np.clip(a, 0, 255).round().astype(np.uint8)
    b = np.clip(b, 0, 255).round().astype(np.uint8)
    lit = np.flatnonzero(a.max(axis=(1, 2)) > 0)
    first = int(lit[0]) if len(lit) else cam.height
    # The fine texture's corner snaps to its texel grid: keep two texels of margin.
    misses = np.flatnonzero(~(reach < config.near_range - 2 * config.near_resolution).all(axis=1))
    near_row = max(first, int(misses[-1]) + 1 if len(misses) else 0)
    return CameraGround(a, b, first, near_row)


def _warp(texture: GroundTexture, ego_pose: np.ndarray, cam: CameraConfig, rows: tuple[int, int],
          border: tuple) -> np.ndarray:  # fmt: skip
    """Rows ``rows[0]:rows[1]`` of the camera's view of one texture, through the ground homography."""
    shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -rows[0]], [0.0, 0.0, 1.0]])
    h = shift @ ground_homography(ego_pose, cam) @ texture.world_from_texel()
    return cv2.warpPerspective(
        texture.image, h, (cam.width, rows[1] - rows[0]), flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=border,
    )  # fmt: skip


def render_background(ground: Ground, ego_pose: np.ndarray, cam: CameraConfig, weather: Weather,
                      config: RenderConfig) -> np.ndarray:  # fmt: skip
    """The camera's view of the ground and sky (H, W, 3) uint8, before anything standing is drawn.

    Only rows that show ground are warped (the sky would map through the plane's far
    side, slowly and for nothing): the fine texture from ``near_row`` down, the coarse above.
    """
    g = camera_ground(cam, weather, config)
    top, mid = g.first_row, g.near_row
    if top >= cam.height:
        return g.b.copy()
    image = np.empty_like(g.b)
    image[:top] = g.b[:top]  # sky and fully fogged ground; the rows below are composed in place
    border = tuple(float(c) for c in wet(GRASS, weather, 0.3))
    parts = []
    if mid > top:
        parts.append(_warp(ground.far, ego_pose, cam, (top, mid), border))
    if cam.height > mid:
        parts.append(_warp(ground.near, ego_pose, cam, (mid, cam.height), border))
    warped = parts[0] if len(parts) == 1 else np.concatenate(parts)
    rows = slice(top, cam.height)
    cv2.multiply(warped, g.a[rows], dst=warped, scale=1.0 / A_SCALE)
    cv2.add(warped, g.b[rows], dst=image[rows])
    return image
