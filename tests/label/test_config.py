"""LabelConfig defaults, validation and dict round trip."""

from __future__ import annotations

import pytest

from php_cli.label.config import LabelConfig


def test_defaults_are_the_papers():
    cfg = LabelConfig().validate()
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
    ("kwargs", "message"),
    [
        (dict(bev_range=(40, -30, -20, 30)), "bev_range is empty"),
        (dict(bev_range=(-20, 5, 40, 5)), "bev_range is empty"),
        (dict(bev_range=(5, -30, 40, 30)), "must contain the ego"),
        (dict(bev_range=(-20, -30, 40)), "4 finite numbers"),
        (dict(np=7), "np must be an even integer >= 4"),
        (dict(np=2), "np must be an even integer >= 4"),
        (dict(nd=0), "nd must be an integer >= 1"),
        (dict(plan_distance=0.0), "plan_distance must be positive"),
        (dict(plan_distance=-5.0), "plan_distance must be positive"),
        (dict(signal_distance=0.0), "signal_distance must be positive"),
        (dict(min_length=-1.0), "min_length must be >= 0"),
    ],
)
def test_bad_values_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LabelConfig(**kwargs).validate()


def test_unknown_keys_are_an_error():
    with pytest.raises(ValueError, match="unknown label config keys: n_points"):
        LabelConfig.from_dict({"n_points": 20})
