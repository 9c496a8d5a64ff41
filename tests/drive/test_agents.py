"""The agents in closed loop on short stretches of easy towns."""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.drive.agents import latency, make_agent, scene_for_ego
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import label_scene
from php_cli.sensors.camera import CameraRig
from php_cli.world.sim import Episode
from php_cli.world.towns import get_town


def _drive(agent, episode: Episode, steps: int, weather: str | None = None) -> Episode:
    agent.reset(episode, weather)
    while not episode.done and episode.steps < steps:
        episode.step(agent.act(episode))
    return episode


def test_the_privileged_agent_drives_a_highway_stretch_without_infractions():
    ep = _drive(make_agent("privileged"), Episode(get_town("highway"), 1), 150)
    out = ep.outcome()
    assert out["collisions"] == {"vehicle": 0, "pedestrian": 0, "static": 0}
    assert out["off_lane_m"] == 0.0 and out["wrong_way_m"] == 0.0 and out["red_light"] == 0
    assert ep.monitor.progress > 50.0  # 15 s from standstill, with traffic to follow


def test_the_agent_plans_at_its_rate_and_the_mpc_runs_every_step():
    agent = make_agent("privileged", hz=2.0)
    _drive(agent, Episode(get_town("highway"), 1), 20)
    assert len(agent.timings["label"]) == len(agent.timings["interpreter"]) == 4  # steps 0, 5, 10, 15
    assert len(agent.timings["mpc"]) == 20
    lat = latency(agent.timings)
    assert lat["agent_ms"] == pytest.approx(lat["label_ms"] + lat["interpreter_ms"] + lat["mpc_ms"])
    assert lat["fps"] == pytest.approx(1e3 / lat["agent_ms"])


def test_the_autopilot_leaves_the_driving_to_the_expert():
    agent = make_agent("autopilot")
    ep = Episode(get_town("highway"), 1)
    agent.reset(ep)
    assert agent.act(ep) is None


class _FakePredictor:
    """Sees what the php agent gives a network; answers with the live ground truth."""

    camera_names = ("front", "left", "right", "back")
    camera_rig = CameraRig.default(width=64, height=48)
    image_size = (64, 48)

    def __init__(self, episode: Episode) -> None:
        self.episode = episode
        self.calls: list[tuple] = []

    def predict(self, images, target_point):
        self.calls.append(
            ({k: v.shape for k, v in images.items()}, target_point, self.episode.scene_state().target_point)
        )
        return label_scene(scene_for_ego(self.episode), LabelConfig())


def test_the_php_agent_gives_the_network_four_live_views_and_the_target_point():
    ep = Episode(get_town("highway"), 1)
    fake = _FakePredictor(ep)
    agent = make_agent("php", predictor=fake)
    _drive(agent, ep, 5, weather="HardRainNoon")
    assert len(fake.calls) == 5
    shapes, target, true_target = fake.calls[-1]
    assert shapes == {name: (48, 64, 3) for name in _FakePredictor.camera_names}
    np.testing.assert_array_equal(target, true_target)
    assert set(agent.timings) >= {"render", "model", "interpreter", "mpc"}
    assert agent.cameras.weather.name == "HardRainNoon"


def test_make_agent_rejects_what_it_cannot_build():
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("human")
    with pytest.raises(ValueError, match="needs a checkpoint"):
        make_agent("php")
    with pytest.raises(ValueError, match="hz"):
        make_agent("privileged", hz=0.0)
    with pytest.raises(ValueError, match="min_score goes to the Predictor"):  # a ready predictor keeps its own
        make_agent("php", predictor=_FakePredictor(Episode(get_town("highway"), 1)), min_score=0.3)


def test_the_privileged_agent_sees_a_lane_change_on_a_long_lane_as_planned():
    # routes42-028 (motorway) starts 296 m into lane 0, 587 m long, and changes to its neighbour
    # lane 1 before going on to lane 7. The scene counts route lanes ahead by whole lane lengths
    # (-296 + 587 = 291 m > its 120 m horizon) and lists lane 0 alone; the ego's scene adds the
    # two route lanes after the expert's: 0, then 1 and 7.
    from php_cli.evaluate.closed_loop import EvalConfig
    from php_cli.evaluate.suites import load_suite

    entry = load_suite("routes42").routes[84]
    ep = Episode(get_town(entry.town), entry.seed, EvalConfig().episode_config(), route=entry.build_route())
    assert ep.scene_state().route_lanes.tolist() == [0]
    assert scene_for_ego(ep).route_lanes.tolist() == [0, 1, 7]
