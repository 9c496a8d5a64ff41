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

from php_cli.sensors.camera import CameraConfig, ground_homography, pixel_ray_planes
from php_cli.sensors.config import RenderConfig
from php_cli.sensors.ground import GRASS, Ground, GroundTexture, wet
from php_cli.sensors.weather import Weather

A_SCALE = 128.0  # A maps store a light factor * 128, so lighting up to 2x fits in uint8
FRONT_BUMPER = 2.3  # the ego's headlights sit this far ahead of its centre [m]


def haze(distance: np.ndarray, weather: Weather, config: RenderConfig) -> np.ndarray:
    """Fog weight at a distance [m]: exponential fog, plus a fade to fog colour by ``ground_range``."""
    d = np.asarray(distance)
    d = d if d.dtype.kind == "f" else d.astype(float)  # float32 in, float32 out
    fog = 1.0 - np.exp(-weather.fog_density * d)
    r0, r1 = config.haze_start * config.ground_range, config.ground_range
    t = np.clip((d - r0) / (r1 - r0), 0.0, 1.0)
    return 1.0 - (1.0 - fog) * (1.0 - t * t * (3 - 2 * t))


BEAM_TINT = (1.0, 0.95, 0.82)  # the headlights' colour
REAR_TINT = (1.0, 0.1, 0.08)  # the tail lights' glow on the ground behind


def headlight(xy_ego: np.ndarray, weather: Weather) -> np.ndarray:
    """RGB light factor (..., 3) the ego's own lamps cast at ego-frame ground points (night only)."""
    xy = np.asarray(xy_ego, dtype=float)
    if not weather.night or weather.headlights <= 0:
        return np.zeros((*xy.shape[:-1], 3))
    beam, rear = _lamp_light(xy)
    return weather.headlights * (
        0.9 * beam[..., None] * np.array(BEAM_TINT) + 0.12 * rear[..., None] * np.array(REAR_TINT)
    )


def _lamp_light(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The headlight beam and the tail-light glow (...,) at ego-frame ground points, in their float dtype."""
    fx = xy[..., 0] - FRONT_BUMPER
    beam = np.zeros(xy.shape[:-1], xy.dtype)
    for lamp_y in (-0.7, 0.7):
        angle = np.arctan2(xy[..., 1] - lamp_y, np.maximum(fx, 1e-3))
        beam += np.exp(-((angle / 0.32) ** 2))
    d = np.sqrt(fx * fx + xy[..., 1] * xy[..., 1])
    beam *= (fx > 0) * np.clip(fx / 3.0, 0.0, 1.0) / (1.0 + (d / 14.0) ** 2)
    behind = -xy[..., 0] - FRONT_BUMPER
    rear = np.exp(-(np.maximum(behind, 0.0) ** 2 + xy[..., 1] ** 2) / 4.0) * (behind > -0.5)
    return beam, rear


@dataclass(frozen=True)
class CameraGround:
    """What a camera needs to turn the textures into its background, fixed for a camera and weather."""

    a: np.ndarray  # (H, W, 3) uint8 light factor * 128 (0 on the sky and wholly fogged ground)
    b: np.ndarray  # (H, W, 3) uint8 fog, sheen and sky
    first_row: int  # rows above this show no ground
    near_row: int  # rows from this one down see only ground within the fine texture


@dataclass(frozen=True)
class _CameraGeometry:
    """The weather-free part of a camera's maps: where each pixel's ray meets the ground.

    (H, W) float32 planes: per-channel arithmetic on them is several times faster in numpy
    than broadcasting over a trailing axis of three.
    """

    distance: np.ndarray  # fog distance: from the camera or the ego, whichever is more; 1e9 on the sky [m]
    hit: np.ndarray  # (H, W, 2) ego-frame ground point (0 on the sky) [m]
    sky_t: np.ndarray  # sky gradient parameter: of the grazing angle on the ground, of the elevation above
    fresnel: np.ndarray  # wet-road reflectance (0 on the sky)
    ground: np.ndarray  # 1 where the ray meets the ground, 0 on the sky
    first_row: int
    near_row: int


def _sky_t(elevation: np.ndarray) -> np.ndarray:
    """Where an elevation above the horizon [rad] sits on the sky's gradient: 0 horizon, 1 zenith."""
    return np.clip(np.asarray(elevation) / (np.pi / 2), 0.0, 1.0) ** 0.55


@lru_cache(maxsize=16)
def _camera_geometry(cam: CameraConfig, config: RenderConfig) -> _CameraGeometry:
    rx, ry, rz = pixel_ray_planes(cam, np.float32)  # ego frame; float32 is plenty for lighting and fog
    down = -rz
    ground = down > 1e-4
    t = np.where(ground, np.float32(cam.z) / np.maximum(down, 1e-4), 0.0)  # distance from the camera [m]
    hx, hy = cam.x + t * rx, cam.y + t * ry  # ego-frame ground point [m]
    reach = np.where(ground, np.sqrt(hx * hx + hy * hy), np.inf)  # from the ego centre [m]
    distance = np.where(ground, np.maximum(t, reach), 1e9)
    elevation = np.arcsin(np.clip(np.abs(rz), 0.0, 1.0))  # above the horizon on the sky, grazing angle on the ground
    fresnel = np.where(ground, 0.03 + 0.97 * (1.0 - np.sin(elevation)) ** 5, 0.0)
    # Beyond ground_range the haze is total: no texture shows there, whatever the weather.
    shown = np.flatnonzero((distance < config.ground_range).any(axis=1))
    first = int(shown[0]) if len(shown) else cam.height
    # The fine texture's corner snaps to its texel grid: keep two texels of margin.
    misses = np.flatnonzero(~(reach < config.near_range - 2 * config.near_resolution).all(axis=1))
    near_row = max(first, int(misses[-1]) + 1 if len(misses) else 0)
    f32 = lambda v: np.ascontiguousarray(v, dtype=np.float32)  # noqa: E731
    hit = np.stack([np.where(ground, hx, 0.0), np.where(ground, hy, 0.0)], axis=-1)
    return _CameraGeometry(f32(distance), f32(hit), f32(_sky_t(elevation)), f32(fresnel), f32(ground), first,
                           near_row)  # fmt: skip


@lru_cache(maxsize=16)
def _camera_headlights(cam: CameraConfig, config: RenderConfig) -> tuple[np.ndarray, ...]:
    """Per channel, the (H, W) float32 light of the ego's lamps on the ground the camera sees,
    per unit of ``Weather.headlights`` (see :func:`headlight`)."""
    beam, rear = _lamp_light(_camera_geometry(cam, config).hit)
    return tuple(
        np.float32(0.9 * b) * beam + np.float32(0.12 * r) * rear for b, r in zip(BEAM_TINT, REAR_TINT, strict=True)
    )


@lru_cache(maxsize=64)
def camera_ground(cam: CameraConfig, weather: Weather, config: RenderConfig) -> CameraGround:
    """The maps for ``pixel = texture * A / 128 + B`` and the rows each texture serves.

    The camera's geometry is cached apart from the weather, so a new weather costs a few
    float32 operations per channel.
    """
    g = _camera_geometry(cam, config)
    clear = 1.0 - haze(g.distance, weather, config)  # 0 on the sky
    sun = weather.sun_direction()
    light = np.asarray(weather.ambient) + np.asarray(weather.sun) * max(sun[2], 0.0)
    lamps = _camera_headlights(cam, config) if weather.night and weather.headlights > 0 else None
    wet_sheen = g.fresnel * np.float32(weather.wetness * 0.55)
    a_planes, b_planes = [], []
    for c in range(3):
        lit = (
            np.float32(light[c]) if lamps is None else np.float32(light[c]) + np.float32(weather.headlights) * lamps[c]
        )
        a_planes.append(clear * lit)
        horizon, top = np.float32(weather.sky_horizon[c]), np.float32(weather.sky_top[c])
        sky = horizon + g.sky_t * (top - horizon)  # seen above the horizon, mirrored by a wet road
        fog = np.float32(weather.fog_colour[c])
        on_ground = fog + clear * (sky * wet_sheen - fog)
        b_planes.append(sky + g.ground * (on_ground - sky))
    # convertScaleAbs rounds and saturates to uint8; every value here is non-negative.
    a = cv2.merge([cv2.convertScaleAbs(p, alpha=A_SCALE) for p in a_planes])
    b = cv2.merge([cv2.convertScaleAbs(p) for p in b_planes])
    return CameraGround(a, b, g.first_row, g.near_row)


def _warp(texture: GroundTexture, ego_pose: np.ndarray, cam: CameraConfig, rows: tuple[int, int],
          border: tuple, out: np.ndarray) -> None:  # fmt: skip
    """Rows ``rows[0]:rows[1]`` of the camera's view of one texture, through the ground homography,
    into ``out`` (those rows of the image)."""
    shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -rows[0]], [0.0, 0.0, 1.0]])
    h = shift @ ground_homography(ego_pose, cam) @ texture.world_from_texel()
    cv2.warpPerspective(
        texture.image, h, (cam.width, rows[1] - rows[0]), dst=out, flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=border,
    )  # fmt: skip


def render_background(ground: Ground, ego_pose: np.ndarray, cam: CameraConfig, weather: Weather,
                      config: RenderConfig) -> np.ndarray:  # fmt: skip
    """The camera's view of the ground and sky (H, W, 3) uint8, before anything standing is drawn.

    Only rows that show ground are warped (the sky would map through the plane's far
    side, slowly and for nothing): the fine texture from ``near_row`` down, the coarse above,
    each straight into its rows of the image, which are then lit in place.
    """
    g = camera_ground(cam, weather, config)
    top, mid = g.first_row, g.near_row
    if top >= cam.height:
        return g.b.copy()
    image = np.empty_like(g.b)
    image[:top] = g.b[:top]  # sky and fully fogged ground; the rows below are composed in place
    border = tuple(float(c) for c in wet(GRASS, weather, 0.3))
    if mid > top:
        _warp(ground.far, ego_pose, cam, (top, mid), border, image[top:mid])
    if cam.height > mid:
        _warp(ground.near, ego_pose, cam, (mid, cam.height), border, image[mid:])
    rows = image[top:]
    cv2.multiply(rows, g.a[top:], dst=rows, scale=1.0 / A_SCALE)
    cv2.add(rows, g.b[top:], dst=rows)
    return image
