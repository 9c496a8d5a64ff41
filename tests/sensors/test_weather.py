"""Weather presets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from php_cli.sensors.weather import WEATHERS, Weather, get_weather

NAMES = [
    "ClearNoon", "CloudyNoon", "WetNoon", "WetCloudyNoon", "SoftRainNoon", "MidRainNoon", "HardRainNoon",
    "ClearSunset", "CloudySunset", "WetSunset", "SoftRainSunset", "HardRainSunset", "ClearNight",
]  # fmt: skip


def test_thirteen_carla_presets():
    assert list(WEATHERS) == NAMES
    assert all(w.name == n for n, w in WEATHERS.items())
    assert len({tuple(w.to_dict().items())[1:] for w in WEATHERS.values()}) == 13


def test_unknown_weather_lists_the_valid_names():
    with pytest.raises(KeyError) as err:
        get_weather("Foggy")
    assert "ClearNoon" in str(err.value) and "ClearNight" in str(err.value)


@pytest.mark.parametrize("name", NAMES)
def test_round_trip_and_sane_values(name):
    w = get_weather(name)
    assert Weather.from_dict(json.loads(json.dumps(w.to_dict()))) == w
    assert np.linalg.norm(w.sun_direction()) == pytest.approx(1.0)
    assert 0 <= w.wetness <= 1 and 0 <= w.rain <= 1 and w.fog_density >= 0


def test_rain_implies_wet_and_night_has_headlights():
    assert all(w.wetness > 0 for w in WEATHERS.values() if w.rain > 0)
    assert get_weather("ClearNight").night and get_weather("ClearNight").headlights > 0
    assert get_weather("HardRainNoon").rain > get_weather("MidRainNoon").rain > get_weather("SoftRainNoon").rain
