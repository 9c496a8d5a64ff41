"""php_cli.gen.episode and php_cli.sensors.imu: the work plan, one raw episode, plan paths, IMU/GPS."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from php_cli.dataset.scene_codec import scenes_from_columns
from php_cli.gen.config import GenConfig
from php_cli.gen.episode import SEED_STRIDE, future_paths, generate_episode, pick_weather, work_plan
from php_cli.gen.schema import IMAGE_COLUMNS, RAW_FRAME_SCHEMA
from php_cli.sensors.imu import ImuGpsConfig, gps_readings, imu_readings
from php_cli.sensors.weather import WEATHERS

NO_NOISE = ImuGpsConfig(0.0, 0.0, 0.0)


def small_config(**kwargs) -> GenConfig:
    base = dict(towns=["figure8", "roundabout_town"], weathers=list(WEATHERS), episodes=2, frames=6,
                image_size=(32, 24))  # fmt: skip
    return GenConfig(**{**base, **kwargs})


@pytest.fixture(scope="module")
def episode():
    cfg = small_config()
    return cfg, generate_episode(work_plan(cfg)[0], cfg)


def test_work_plan_cycles_towns_and_parts_partition_it():
    cfg = small_config(episodes=7, seed=3)
    plan = work_plan(cfg)
    assert [u.episode_index for u in plan] == list(range(7))
    assert [u.town for u in plan] == ["figure8", "roundabout_town"] * 3 + ["figure8"]
    assert [u.seed for u in plan] == [3 * SEED_STRIDE + i for i in range(7)]
    assert all(u.weather == pick_weather(u.seed, cfg.weathers) for u in plan)
    assert len({u.weather for u in plan}) > 1
    parts = [work_plan(cfg, 3, i) for i in range(3)]
    assert sorted((u for p in parts for u in p), key=lambda u: u.episode_index) == plan
    assert [u.episode_index for u in parts[1]] == [1, 4]
    assert work_plan(cfg) == plan


def test_episode_table(episode):
    cfg, result = episode
    table = result.table
    assert table.schema == RAW_FRAME_SCHEMA
    assert table.num_rows == 6 and result.frames == 6
    assert table.column("frame_index").to_pylist() == list(range(6))
    assert table.column("timestamp").to_pylist() == pytest.approx([1.0 + 0.5 * i for i in range(6)])
    assert result.key == {"episode_index": 0, "town": "figure8", "seed": 0, "weather": result.unit.weather,
                          "route_length": result.key["route_length"], "outcome": "running"}  # fmt: skip
    assert result.key["route_length"] > 100
    for col in IMAGE_COLUMNS:
        data = table.column(col)[0].as_py()
        assert data[:2] == b"\xff\xd8"  # JPEG
        assert cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).shape == (24, 32, 3)
    speed = table.column("ego.speed").to_numpy()
    scenes = scenes_from_columns(table)
    assert speed == pytest.approx([s.ego_speed for s in scenes], abs=1e-5)
    assert np.all(speed > 0)
    gps = np.array(table.column("gps.xy").to_pylist())
    ego = np.array([s.ego_pose[:2] for s in scenes])
    assert np.all(np.linalg.norm(gps - ego, axis=1) < 3.0)
    # The ego speeds up from rest: positive longitudinal acceleration, matching the control.
    accel = np.array(table.column("imu.accel").to_pylist())
    assert accel[0, 0] > 0.5
    assert np.array(table.column("target_point").to_pylist()) == pytest.approx(
        np.array([s.target_point for s in scenes])
    )
    steer = table.column("control.steering").to_numpy()
    assert np.all(np.abs(steer) <= np.pi / 4 + 1e-6)


def test_plan_path_starts_at_the_ego_and_follows_its_later_positions(episode):
    _, result = episode
    scenes = scenes_from_columns(result.table)
    for f, scene in enumerate(scenes):
        path = scene.plan_path.astype(float)
        assert path[0] == pytest.approx(scene.ego_pose[:2], abs=1e-3)
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert len(path) == 61  # 60 m ahead, every 1 m (the episode drives on long enough)
        assert steps == pytest.approx(1.0, abs=0.02)  # 1 m by arc length (chords of a curve a bit less)
        for later in scenes[f + 1 :]:
            d = np.min(np.linalg.norm(path - later.ego_pose[:2], axis=1))
            assert d < 0.6  # within half a metre of a 1 m sampled path


def test_episode_is_reproducible_and_independent_of_history():
    cfg = small_config(frames=2)
    a, b = work_plan(cfg)
    first = generate_episode(b, cfg).table
    generate_episode(a, cfg)
    assert generate_episode(b, cfg).table.equals(first)


def test_future_paths_extends_along_the_route():
    track = np.array([[0.0, 0.0], [0.0, 0.0], [0.5, 0.0], [2.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    ahead = np.array([[4.0, 0.3], [5.0, 0.3], [10.0, 0.3]])
    paths = future_paths(track, np.array([0, 2, 5]), ahead, horizon=6.0)
    assert paths[0][:, 0] == pytest.approx([0, 1, 2, 3, 4, 5, 6], abs=0.05)
    assert paths[0][4] == pytest.approx([4.0, 0.0])
    assert paths[1][0] == pytest.approx([0.5, 0.0])
    assert len(paths[2]) == 7 and paths[2][0] == pytest.approx([4.0, 0.0])
    assert paths[2][-1, 1] == pytest.approx(0.3)  # on the route
    short = future_paths(track, np.array([5]), np.zeros((0, 2)), horizon=6.0)
    assert short[0] == pytest.approx(np.array([[4.0, 0.0]]))
    assert all(p.dtype == np.float32 for p in paths)


def test_imu_on_a_circle_and_a_straight_line():
    dt, v, r = 0.1, 10.0, 50.0
    t = np.arange(0, 60) * dt
    angle = v / r * t
    xy = r * np.stack([np.sin(angle), 1 - np.cos(angle)], axis=-1)  # counter-clockwise from the origin, heading +x
    accel, yaw_rate = imu_readings(xy, angle, np.array([20, 40]), dt, np.random.default_rng(0), NO_NOISE)
    assert accel[:, 0] == pytest.approx(0.0, abs=0.05)
    assert accel[:, 1] == pytest.approx(v**2 / r, rel=0.01)  # centripetal, to the left
    assert yaw_rate == pytest.approx(v / r, rel=1e-4)
    x = 0.5 * 2.0 * t**2  # 2 m/s^2 from rest along +y
    straight = np.stack([np.zeros_like(x), x], axis=-1)
    accel, yaw_rate = imu_readings(straight, np.full(len(t), np.pi / 2), np.array([0, 5]), dt,
                                   np.random.default_rng(0), NO_NOISE)  # fmt: skip
    assert accel[1] == pytest.approx([2.0, 0.0], abs=1e-6)
    assert accel[0] == pytest.approx([0.0, 0.0])  # standing still before the first step
    assert yaw_rate == pytest.approx(0.0)


def test_gps_noise_is_seeded():
    xy = np.zeros((500, 2))
    fixes = gps_readings(xy, np.random.default_rng(1), ImuGpsConfig(gps_sigma=0.5))
    assert np.std(fixes) == pytest.approx(0.5, rel=0.1)
    assert np.array_equal(fixes, gps_readings(xy, np.random.default_rng(1), ImuGpsConfig(gps_sigma=0.5)))
