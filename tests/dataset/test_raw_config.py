"""php_cli.gen.config and php_cli.gen.schema: GenConfig round trip and checks; the raw frame schema."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from php_cli.dataset.schema_io import schema_to_json
from php_cli.gen.config import ConfigError, GenConfig, parse_image_size
from php_cli.gen.schema import RAW_FRAME_FIELDS
from php_cli.sensors.weather import WEATHERS
from php_cli.world.traffic import TrafficConfig

SCHEMAS = Path(__file__).parents[2] / "schemas"


def valid(**kwargs) -> GenConfig:
    return GenConfig(**{"towns": ["figure8"], "weathers": ["ClearNoon"], **kwargs})


def test_round_trip_through_json():
    cfg = valid(image_size=(64, 48), route_length=(200.0, 300.0), traffic=TrafficConfig(density=0.01, max_cars=9))
    again = GenConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg
    assert GenConfig.from_dict({}) == GenConfig()


@pytest.mark.parametrize(
    ("data", "key", "message"),
    [
        ({"frame": 3}, "frame", "unknown key"),
        ({"frames": "3"}, "frames", "must be a number"),
        ({"frames": 2.5}, "frames", "whole number"),
        ({"pedestrians": 1}, "pedestrians", "true or false"),
        ({"traffic": {"dens": 1}}, "traffic.dens", "unknown key"),
        ({"traffic": 3}, "traffic", "must be an object"),
        ({"towns": 3}, "towns", "must be a list or a comma-separated string"),
        ({"image_size": "big"}, "image_size", "W or WxH"),
    ],
)
def test_from_dict_names_the_bad_key(data, key, message):
    with pytest.raises(ConfigError, match=message) as e:
        GenConfig.from_dict(data)
    assert e.value.key == key


@pytest.mark.parametrize(
    ("kwargs", "key", "message"),
    [
        ({"frames": 0}, "frames", "must be positive"),
        ({"episodes": -1}, "episodes", "must be positive"),
        ({"fps": 0.0}, "fps", "must be positive"),
        ({"fps": 3.0}, "fps", "whole number of 0.1 s physics steps"),
        ({"fps": 20.0}, "fps", "whole number"),
        ({"image_size": (0, 10)}, "image_size", "must be positive"),
        ({"image_format": "gif"}, "image_format", "jpg, png"),
        ({"towns": ["atlantis"]}, "towns", "unknown town 'atlantis'; valid towns: highway, "),
        ({"weathers": ["Sunny"]}, "weathers", "unknown weather 'Sunny'; valid weathers: ClearNoon, "),
        ({"weathers": []}, "weathers", "none given"),
        ({"seed": -1}, "seed", "must not be negative"),
    ],
)
def test_check(kwargs, key, message):
    with pytest.raises(ConfigError, match=message) as e:
        valid(**kwargs).check()
    assert e.value.key == key


def test_steps_per_frame():
    assert valid().steps_per_frame == 5 and valid().warmup_steps == 10
    assert valid(fps=10.0).steps_per_frame == 1 and valid(fps=0.5).steps_per_frame == 20
    valid(fps=2.5, weathers=list(WEATHERS)).check()


def test_parse_image_size():
    assert parse_image_size("224") == (224, 224)
    assert parse_image_size("224x160") == (224, 160)
    assert parse_image_size(64) == (64, 64)
    assert parse_image_size([64, 32]) == (64, 32)


def test_committed_raw_frame_schema_is_the_full_frame():
    committed = json.loads((SCHEMAS / "raw_frame.schema.json").read_text())
    assert committed == schema_to_json(RAW_FRAME_FIELDS, "raw frame"), (
        "regenerate: python -m php_cli.dataset.schema_io schemas/raw_frame.schema.json "
        'php_cli.gen.schema:RAW_FRAME_FIELDS --title "raw frame"'
    )


def test_every_field_has_a_description_and_physical_ones_a_unit():
    for f in RAW_FRAME_FIELDS:
        meta = f.metadata or {}
        assert meta.get(b"description"), f.name
    units = {f.name: (f.metadata or {}).get(b"unit") for f in RAW_FRAME_FIELDS}
    assert units["ego.speed"] == b"m/s" and units["imu.accel"] == b"m/s^2" and units["gps.xy"] == b"m"
    assert units["imu.yaw_rate"] == b"rad/s" and units["control.steering"] == b"rad" and units["timestamp"] == b"s"
