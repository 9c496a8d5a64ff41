"""Weathers: the lighting, fog, wetness, rain and noise a frame is rendered under.

Thirteen presets named after CARLA's: the seven noon ones (clear, cloudy, wet,
wet-cloudy and three rain strengths), five sunset ones and a clear night. Colours are
RGB 0-255; light intensities are RGB factors applied to surface albedos.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Weather:
    name: str
    sky_top: RGB = (70.0, 125.0, 205.0)  # sky colour at the zenith
    sky_horizon: RGB = (180.0, 205.0, 230.0)  # sky colour at the horizon
    ambient: RGB = (0.55, 0.58, 0.62)  # diffuse sky light reaching every surface
    sun: RGB = (0.6, 0.57, 0.52)  # direct sunlight on a surface facing the sun
    sun_azimuth: float = 2.2  # direction towards the sun, world frame, from east counter-clockwise [rad]
    sun_elevation: float = 1.0  # sun height above the horizon [rad]
    fog_density: float = 0.002  # extinction: fog weight is 1 - exp(-density * distance) [1/m]
    fog_colour: RGB = (190.0, 205.0, 220.0)
    wetness: float = 0.0  # 0 dry .. 1 soaked: darker road, sky sheen at grazing angles
    rain: float = 0.0  # 0 none .. 1 downpour: streak density and brightness
    noise_sigma: float = 2.0  # sensor noise standard deviation [DN of 255]
    night: bool = False  # lamps glow, headlights light the ground ahead
    headlights: float = 0.0  # ego headlight intensity on the ground ahead (night)

    def sun_direction(self) -> np.ndarray:
        """Unit vector towards the sun in the world frame."""
        ce = math.cos(self.sun_elevation)
        return np.array(
            [ce * math.cos(self.sun_azimuth), ce * math.sin(self.sun_azimuth), math.sin(self.sun_elevation)]
        )

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict) -> Weather:
        return Weather(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


_CLEAR_NOON = Weather("ClearNoon")
_CLOUDY_NOON = replace(
    _CLEAR_NOON,
    name="CloudyNoon",
    sky_top=(128.0, 136.0, 148.0),
    sky_horizon=(188.0, 192.0, 198.0),
    ambient=(0.78, 0.78, 0.8),
    sun=(0.1, 0.1, 0.1),
    fog_density=0.006,
    fog_colour=(172.0, 176.0, 182.0),
    noise_sigma=2.5,
)
_RAIN_NOON = replace(
    _CLOUDY_NOON,
    sky_top=(92.0, 98.0, 108.0),
    sky_horizon=(150.0, 154.0, 160.0),
    ambient=(0.6, 0.61, 0.64),
    sun=(0.0, 0.0, 0.0),
    wetness=0.9,
    fog_colour=(140.0, 144.0, 150.0),
)
_CLEAR_SUNSET = replace(
    _CLEAR_NOON,
    name="ClearSunset",
    sky_top=(58.0, 80.0, 150.0),
    sky_horizon=(245.0, 158.0, 92.0),
    ambient=(0.56, 0.5, 0.52),
    sun=(0.85, 0.52, 0.28),
    sun_azimuth=math.pi - 0.3,
    sun_elevation=0.12,
    fog_density=0.003,
    fog_colour=(215.0, 150.0, 110.0),
)
_CLOUDY_SUNSET = replace(
    _CLEAR_SUNSET,
    name="CloudySunset",
    sky_top=(98.0, 92.0, 112.0),
    sky_horizon=(200.0, 145.0, 118.0),
    ambient=(0.66, 0.57, 0.55),
    sun=(0.12, 0.08, 0.05),
    fog_density=0.007,
    fog_colour=(170.0, 132.0, 116.0),
    noise_sigma=2.5,
)

WEATHERS: dict[str, Weather] = {
    w.name: w
    for w in (
        _CLEAR_NOON,
        _CLOUDY_NOON,
        replace(_CLEAR_NOON, name="WetNoon", wetness=0.8, fog_density=0.003),
        replace(_CLOUDY_NOON, name="WetCloudyNoon", wetness=0.85, ambient=(0.7, 0.7, 0.72)),
        replace(_RAIN_NOON, name="SoftRainNoon", rain=0.3, fog_density=0.009, noise_sigma=3.0),
        replace(
            _RAIN_NOON,
            name="MidRainNoon",
            rain=0.6,
            fog_density=0.014,
            ambient=(0.52, 0.53, 0.56),
            sky_top=(80.0, 85.0, 94.0),
            noise_sigma=3.5,
        ),
        replace(
            _RAIN_NOON,
            name="HardRainNoon",
            rain=1.0,
            fog_density=0.024,
            ambient=(0.44, 0.45, 0.48),
            sky_top=(66.0, 70.0, 78.0),
            sky_horizon=(125.0, 128.0, 134.0),
            fog_colour=(118.0, 121.0, 127.0),
            wetness=1.0,
            noise_sigma=4.0,
        ),
        _CLEAR_SUNSET,
        _CLOUDY_SUNSET,
        replace(_CLEAR_SUNSET, name="WetSunset", wetness=0.8, fog_density=0.004),
        replace(
            _CLOUDY_SUNSET,
            name="SoftRainSunset",
            rain=0.3,
            wetness=0.9,
            fog_density=0.011,
            ambient=(0.56, 0.49, 0.48),
            noise_sigma=3.0,
        ),
        replace(
            _CLOUDY_SUNSET,
            name="HardRainSunset",
            rain=1.0,
            wetness=1.0,
            fog_density=0.026,
            ambient=(0.45, 0.4, 0.4),
            sky_top=(70.0, 66.0, 80.0),
            sky_horizon=(150.0, 112.0, 100.0),
            fog_colour=(122.0, 100.0, 94.0),
            noise_sigma=4.0,
        ),
        Weather(
            "ClearNight",
            sky_top=(4.0, 6.0, 16.0),
            sky_horizon=(22.0, 26.0, 40.0),
            ambient=(0.1, 0.11, 0.15),
            sun=(0.04, 0.045, 0.06),  # moonlight
            sun_azimuth=0.8,
            sun_elevation=0.7,
            fog_density=0.01,
            fog_colour=(16.0, 18.0, 26.0),
            noise_sigma=4.0,
            night=True,
            headlights=1.0,
        ),
    )
}


def get_weather(name: str) -> Weather:
    """The preset called ``name`` (CARLA's spelling, e.g. ``"WetCloudyNoon"``)."""
    try:
        return WEATHERS[name]
    except KeyError:
        raise KeyError(f"unknown weather {name!r}; valid names: {', '.join(WEATHERS)}") from None
