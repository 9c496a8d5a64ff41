"""The MPC driving the project's ego (highway-env's kinematic Vehicle with the project's clips) as the plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork

from php_cli.drive.mpc import MPC, MPCConfig, bicycle_step
from php_cli.world import geometry as geo
from php_cli.world.expert import EgoVehicle

DT = 0.1


def _ego(x: float, y: float, heading: float, speed: float) -> EgoVehicle:
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([-100.0, 0.0], [5000.0, 0.0]))
    road = Road(network=net, np_random=np.random.RandomState(0))
    return EgoVehicle(road, np.array([x, y], float), heading, speed=speed)


def _drive(path_w: np.ndarray, speed_ref: float, ego: EgoVehicle, steps: int, stop_s: float | None = None):
    """Closed loop: each step the path from the ego's foot on, in its frame; returns poses, speeds, commands."""
    mpc = MPC()
    cum_w = geo.cumulative_length(path_w)
    prev = (0.0, 0.0)
    poses, speeds, commands = [], [], []
    for _ in range(steps):
        pose = np.array([*ego.position, ego.heading])
        s0 = float(geo.project(path_w, ego.position[None])[0][0])
        s = np.append(np.arange(s0, cum_w[-1], 1.0), cum_w[-1])
        path = geo.to_frame(geo.interpolate(path_w, s), pose)
        stop = None if stop_s is None else stop_s - s0
        cmd = mpc.solve(path, np.full(len(path), speed_ref), float(ego.speed), stop, prev)
        commands.append((cmd["steering"], cmd["acceleration"]))
        prev = commands[-1]
        ego.act(dict(cmd))
        ego.step(DT)
        poses.append([*ego.position, ego.heading])
        speeds.append(ego.speed)
    return np.array(poses), np.array(speeds), np.array(commands)


def _assert_bounds(commands: np.ndarray, cfg: MPCConfig) -> None:
    steer, acc = commands[:, 0], commands[:, 1]
    eps = 1e-9
    assert np.all(np.abs(steer) <= cfg.steer_max + eps)
    assert np.all((acc >= cfg.acc_min - eps) & (acc <= cfg.acc_max + eps))
    assert np.all(np.abs(np.diff(steer, prepend=0.0)) <= cfg.steer_rate_max * DT + eps)
    assert np.all(np.abs(np.diff(acc, prepend=0.0)) <= cfg.jerk_max * DT + eps)


def test_the_model_is_the_plant_the_ego_is():
    ego = _ego(3.0, -2.0, 0.4, 7.0)
    z = np.array([3.0, -2.0, 0.4, 7.0])
    for u in ([0.3, 1.0], [-0.5, -2.0], [0.1, 0.0]):
        ego.act({"steering": u[0], "acceleration": u[1]})
        ego.step(DT)
        z = bicycle_step(z, np.array(u), DT, EgoVehicle.LENGTH / 2)
        np.testing.assert_allclose(z, [*ego.position, ego.heading, ego.speed], atol=1e-12)


def test_converges_to_the_lane_centre_and_the_target_speed():
    x = np.arange(-10.0, 600.0, 1.0)
    path = np.stack([x, np.zeros_like(x)], -1)
    poses, speeds, commands = _drive(path, 10.0, _ego(0.0, 1.0, 0.0, 5.0), 150)
    assert abs(poses[-1, 1]) < 0.05
    assert speeds[-1] == pytest.approx(10.0, abs=0.1)
    assert np.max(np.abs(poses[:, 1])) < 1.1  # no overshoot beyond where it started
    _assert_bounds(commands, MPCConfig())


def test_tracks_a_30_m_curve_at_10_m_s():
    radius = 30.0
    th = np.linspace(0.0, 1.8 * math.pi, 800)
    path = np.stack([radius * np.sin(th), radius * (1 - np.cos(th))], -1)
    poses, speeds, commands = _drive(path, 10.0, _ego(0.0, 0.0, 0.0, 10.0), 120)
    lateral = np.abs(np.hypot(poses[:, 0], poses[:, 1] - radius) - radius)
    assert lateral.max() < 0.3
    assert speeds[-1] == pytest.approx(10.0, abs=0.2)
    _assert_bounds(commands, MPCConfig())


def test_stops_before_a_stop_point_from_15_m_s_without_crossing_it():
    x = np.arange(-10.0, 300.0, 1.0)
    path = np.stack([x, np.zeros_like(x)], -1)
    stop_x = 45.0  # 37.5 m of braking at 3 m/s^2 from 15 m/s, and some room
    poses, speeds, commands = _drive(path, 15.0, _ego(0.0, 0.0, 0.0, 15.0), 120, stop_s=stop_x + 10.0)
    assert speeds[-1] == pytest.approx(0.0, abs=1e-6)
    assert poses[:, 0].max() <= stop_x + 1e-3
    assert poses[-1, 0] > stop_x - 1.0
    _assert_bounds(commands, MPCConfig())


def test_a_stop_too_close_to_make_brakes_hard_inside_the_bounds_and_keeps_to_the_path():
    x = np.arange(-10.0, 300.0, 1.0)
    path = np.stack([x, np.zeros_like(x)], -1)
    poses, speeds, commands = _drive(path, 15.0, _ego(0.0, 0.0, 0.0, 15.0), 60, stop_s=10.0 + 10.0)
    assert speeds[-1] == pytest.approx(0.0, abs=1e-6)
    assert commands[:, 1].min() == pytest.approx(MPCConfig().acc_min, abs=1e-6)  # full braking
    assert np.abs(poses[:, 1]).max() < 0.05  # steering cannot shorten a stop: it never leaves the path
    _assert_bounds(commands, MPCConfig())


def test_bounds_hold_from_far_off_the_path():
    x = np.arange(-10.0, 300.0, 1.0)
    path = np.stack([x, np.zeros_like(x)], -1)
    _, _, commands = _drive(path, 20.0, _ego(0.0, 4.0, 0.6, 12.0), 80)
    _assert_bounds(commands, MPCConfig())


def test_stops_within_a_metre_of_a_red_light_line_12_m_ahead_from_10_m_s():
    # The interpreter's stop for a red light 12 m ahead of the front (14.4 m ahead of the centre) at
    # 10 m/s: the centre at 14.4 - 2.4 - 0.5 = 11.5 m, which needs 100 / 23 = 4.3 m/s^2. The front
    # must stand within 1 m before the line and never cross it.
    from php_cli.drive.interpreter import interpret
    from php_cli.world.scene import SIGNAL_RED
    from tests.drive.helpers import make_label, straight

    label = make_label(
        [
            {"centre": straight(0.0, -20.0, 14.4), "plan": (np.linspace(-20.0, 14.4, 10) >= 0).astype(np.uint8)},
            {"centre": straight(0.0, 14.4, 34.4), "int": 1},
        ],
        signal=SIGNAL_RED,
    )
    traj = interpret(label, 10.0)
    assert traj.reason == "red_light"
    x = np.arange(-10.0, 300.0, 1.0)
    path = np.stack([x, np.zeros_like(x)], -1)
    poses, speeds, commands = _drive(path, 9.0, _ego(0.0, 0.0, 0.0, 10.0), 60, stop_s=traj.stop_distance + 10.0)
    front = poses[:, 0] + EgoVehicle.LENGTH / 2
    assert speeds[-1] == pytest.approx(0.0, abs=1e-6)
    assert front.max() <= 14.4
    assert front[-1] >= 14.4 - 1.0
    _assert_bounds(commands, MPCConfig())


def test_drives_from_rest_up_to_a_stop_point_ahead():
    # A stop point 4.27 m ahead (the interpreter's one-point path) with the lane's speed as reference:
    # the car pulls up to it, within 0.5 m, instead of standing where it is.
    x = np.arange(-10.0, 300.0, 1.0)
    path = np.stack([x, np.zeros_like(x)], -1)
    poses, speeds, commands = _drive(path, 9.0, _ego(0.0, 0.0, 0.0, 0.0), 60, stop_s=4.27 + 10.0)
    assert speeds[-1] == pytest.approx(0.0, abs=1e-6)
    assert 4.27 - 0.5 <= poses[-1, 0] <= 4.27 + 1e-3
    _assert_bounds(commands, MPCConfig())
