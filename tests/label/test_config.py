"""LabelConfig defaults, validation and dict round trip."""

from __future__ import annotations

import pytest

from php_cli.dataset.config_io import ConfigError
from php_cli.label.config import LabelConfig


def test_defaults_are_the_papers():
    cfg = LabelConfig()
    cfg.check()
    assert cfg.bev_range == (-20.0, -30.0, 40.0, 30.0)
    assert (cfg.nd, cfg.np, cfg.points_per_edge) == (30, 20, 10)
    assert (cfg.plan_distance, cfg.signal_distance) == (40.0, 30.0)


def test_dict_round_trip():
    cfg = LabelConfig(bev_range=(-10, -15, 50, 15), nd=12, np=8, plan_distance=25.0)
    d = cfg.to_dict()
    assert d["bev_range"] == [-10.0, -15.0, 50.0, 15.0]
    assert LabelConfig.from_dict(d) == LabelConfig(
        bev_range=(-10.0, -15.0, 50.0, 15.0), nd=12, np=8, plan_distance=25.0
    )
    assert LabelConfig.from_dict({}) == LabelConfig()


@pytest.mark.parametrize(
    ("kwargs", "key", "message"),
    [
        (dict(bev_range=(40, -30, -20, 30)), "bev_range", "is empty"),
        (dict(bev_range=(-20, 5, 40, 5)), "bev_range", "is empty"),
        (dict(bev_range=(5, -30, 40, 30)), "bev_range", "must contain the ego"),
        (dict(bev_range=(-20, -30, 40)), "bev_range", "4 finite numbers"),
        (dict(np=7), "np", "must be an even integer >= 4"),
        (dict(np=2), "np", "must be an even integer >= 4"),
        (dict(nd=0), "nd", "must be an integer >= 1"),
        (dict(plan_distance=0.0), "plan_distance", "must be positive"),
        (dict(plan_distance=-5.0), "plan_distance", "must be positive"),
        (dict(signal_distance=0.0), "signal_distance", "must be positive"),
        (dict(signal_distance=50.0), "signal_distance", "must be 30.0 .m., not 50.0: the raw frames' signal was"),
        (dict(min_length=-1.0), "min_length", "must be >= 0"),
        (dict(occupancy="box"), "occupancy", "must be one of section, strip, got 'box'"),
    ],
)
def test_bad_values_are_named(kwargs, key, message):
    with pytest.raises(ConfigError, match=message) as e:
        LabelConfig(**kwargs).check()
    assert e.value.key == key


def test_from_dict_checks_types_and_keys():
    with pytest.raises(ConfigError, match="unknown key; known keys: bev_range, min_length, nd, np") as e:
        LabelConfig.from_dict({"n_points": 20})
    assert e.value.key == "n_points"
    with pytest.raises(ConfigError, match="must be a whole number") as e:
        LabelConfig.from_dict({"nd": 2.5})
    assert e.value.key == "nd"
    with pytest.raises(ConfigError, match="must be 4 values") as e:
        LabelConfig.from_dict({"bev_range": [1, 2]})
    with pytest.raises(ConfigError, match="must be an integer >= 1"):  # from_dict checks the values too
        LabelConfig.from_dict({"nd": 0})


def test_signal_distance_is_the_simulators():
    from php_cli.world.sim import SIGNAL_DISTANCE

    assert LabelConfig().signal_distance == SIGNAL_DISTANCE  # the range scene.signal was decided at
