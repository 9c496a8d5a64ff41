"""The e2e agent: waypoints to a trajectory by hand, what it gives its network, and driving a route."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from php_cli.drive.agents import make_agent
from php_cli.drive.waypoints import WaypointConfig, waypoint_trajectory
from php_cli.label.config import LabelConfig
from php_cli.model.checkpoint import CheckpointError, save_checkpoint
from php_cli.model.config import preset
from php_cli.model.e2e import E2ENet
from php_cli.model.inference import WaypointPrediction
from php_cli.sensors.camera import CameraRig
from php_cli.world.sim import Episode
from php_cli.world.towns import get_town


def test_waypoints_2_m_apart_at_half_a_second_are_a_path_ahead_at_4_m_s():
    traj = waypoint_trajectory(np.array([[2.0, 0.0], [4.0, 0.0], [6.0, 0.0], [8.0, 0.0]]), 0.5)
    assert not traj.stop and traj.speed == pytest.approx(4.0)
    # from the ego every 1 m, straight on past the last waypoint to the 10 m minimum
    np.testing.assert_allclose(traj.path, np.stack([np.arange(11.0), np.zeros(11)], -1), atol=1e-9)
    np.testing.assert_allclose(traj.speed_profile, 4.0)


def test_the_profile_follows_each_stretchs_spacing():
    # 1 m then 3 m per 0.5 s: 2 m/s up to the first waypoint, 6 m/s after; target the mean of the first two
    traj = waypoint_trajectory(np.array([[1.0, 0.0], [4.0, 0.0]]), 0.5)
    assert traj.speed == pytest.approx(2.0)
    s = np.linalg.norm(traj.path, axis=1)
    assert np.all(traj.speed_profile[s <= 1.0] == 2.0) and np.all(traj.speed_profile[s > 1.0] == 6.0)


def test_waypoints_bunched_at_the_ego_stop_the_car_where_they_end():
    traj = waypoint_trajectory(np.array([[0.05, 0.0], [0.1, 0.0], [0.1, 0.0], [0.1, 0.0]]), 0.5)
    assert traj.stop and traj.reason == "waypoints" and traj.stop_distance == pytest.approx(0.1)
    assert np.all(traj.speed_profile == 0.0)
    assert traj.path[1, 0] > 0 and np.all(traj.path[:, 1] == 0)  # straight ahead: the MPC needs a direction
    slow = waypoint_trajectory(np.array([[0.1, 0.0], [0.3, 0.0]]), 0.5, WaypointConfig(brake_speed=0.2))
    assert not slow.stop  # 0.3 m/s mean over the first two stretches: above this brake speed


class _FakeWaypoints:
    """Sees what the e2e agent gives a network; answers with waypoints ``step`` m apart along x."""

    camera_names = ("front", "left", "right", "back")
    camera_rig = CameraRig.default(width=64, height=48)
    path = None

    def __init__(self, step: float, episode: Episode | None = None) -> None:
        self.step = step
        self.episode = episode
        self.calls: list[tuple] = []

    def predict(self, images, target_point, speed):
        true = (self.episode.scene_state().target_point, self.episode.ego.speed) if self.episode else None
        self.calls.append(({k: v.shape for k, v in images.items()}, np.asarray(target_point), speed, true))
        return WaypointPrediction(np.stack([self.step * np.arange(1, 5), np.zeros(4)], -1), 0.5)


def _drive(agent, episode: Episode, steps: int) -> Episode:
    agent.reset(episode)
    while not episode.done and episode.steps < steps:
        episode.step(agent.act(episode))
    return episode


def test_the_agent_gives_its_network_the_views_the_target_and_the_speed_and_follows_the_waypoints():
    ep = Episode(get_town("highway"), 1)
    fake = _FakeWaypoints(3.0, ep)  # 6 m/s
    agent = make_agent("e2e", predictor=fake)
    _drive(agent, ep, 30)
    assert len(fake.calls) == 30
    shapes, target, speed, (true_target, true_speed) = fake.calls[-1]
    assert shapes == {name: (48, 64, 3) for name in _FakeWaypoints.camera_names}
    np.testing.assert_array_equal(target, true_target)
    assert speed == true_speed > 1.0
    assert abs(ep.ego.speed - 6.0) < 1.5 and ep.monitor.progress > 5.0
    assert agent.last["label"] is None and agent.last["waypoints"].shape == (4, 2)
    assert set(agent.timings) >= {"render", "model", "interpreter", "mpc"}


def test_the_agent_stands_when_its_waypoints_say_stop():
    ep = _drive(make_agent("e2e", predictor=_FakeWaypoints(0.0)), Episode(get_town("highway"), 1), 20)
    assert ep.monitor.progress < 0.5 and ep.ego.speed < 0.1


def _checkpoint(tmp_path):
    torch.manual_seed(0)
    net = E2ENet(preset("tiny", kind="e2e"))
    state = {"model": net.state_dict(), "model_config": net.cfg.to_dict(), "label_config": LabelConfig().to_dict(),
             "camera_rig": CameraRig.default(width=64, height=48).to_dict()}  # fmt: skip
    return save_checkpoint(state, tmp_path / "e2e.pt")


def test_a_checkpoint_drives_a_short_route_without_an_error(tmp_path):
    from php_cli.evaluate.closed_loop import AgentSpec, EvalConfig, run_route
    from php_cli.evaluate.suites import load_suite

    agent = AgentSpec(kind="e2e", checkpoint=str(_checkpoint(tmp_path))).make()
    entry = load_suite("short").routes[0]
    record = run_route(entry, agent, EvalConfig(), max_steps=40)
    assert record["outcome"]["steps"] == 40 and math.isfinite(record["scores"]["DS"])
    assert len(agent.timings["model"]) == len(agent.timings["mpc"]) == 40


def test_make_agent_refuses_what_the_e2e_agent_cannot_use(tmp_path):
    with pytest.raises(ValueError, match="e2e agent needs a checkpoint"):
        make_agent("e2e")
    with pytest.raises(ValueError, match="min_score and plan_fallback"):
        make_agent("e2e", predictor=_FakeWaypoints(1.0), min_score=0.3)
    with pytest.raises(CheckpointError, match="not a php one; php eval --agent e2e drives it"):
        make_agent("php", checkpoint=_checkpoint(tmp_path))
