"""IMU and GPS: readings derived from the ego's track, with seeded Gaussian noise.

The track is the ego's pose after every physics step (``xy`` (S, 2) [m] and heading (S,)
[rad], world frame), step 0 being the pose before the first step. A reading at step
``k`` uses only steps ``<= k`` (a sensor cannot see the future): velocity from
backward differences of positions, acceleration from backward differences of that
velocity, both rotated into the ego frame at step ``k`` (x forward, y left). Before the
first step the ego is taken as standing still.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from php_cli.world import geometry as geo


@dataclass(frozen=True)
class ImuGpsConfig:
    accel_sigma: float = 0.05  # IMU acceleration noise, per axis [m/s^2]
    yaw_rate_sigma: float = 0.005  # IMU yaw-rate noise [rad/s]
    gps_sigma: float = 0.5  # GPS position noise, per axis [m]

    def to_dict(self) -> dict:
        return asdict(self)


def imu_readings(
    xy: np.ndarray,
    heading: np.ndarray,
    steps: np.ndarray,
    dt: float,
    rng: np.random.Generator,
    config: ImuGpsConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """IMU readings at the physics steps ``steps``.

    :param xy: (S, 2) ego position after each step [m]
    :param heading: (S,) ego heading after each step [rad]
    :param steps: (F,) step indices of the readings, into ``xy``
    :param dt: physics step [s]
    :return: acceleration (F, 2) float32, longitudinal and lateral in the ego frame
        [m/s^2], and yaw rate (F,) float32 [rad/s], noise included
    """
    config = config or ImuGpsConfig()
    xy = np.asarray(xy, np.float64)
    heading = np.asarray(heading, np.float64)
    k = np.asarray(steps, np.int64)
    # Two copies of the start pose in front: standing still before the first step.
    pad_xy = np.concatenate([xy[:1], xy[:1], xy])
    pad_h = np.concatenate([heading[:1], heading[:1], heading])
    p0, p1, p2 = pad_xy[k], pad_xy[k + 1], pad_xy[k + 2]  # steps k-2, k-1, k
    accel_world = ((p2 - p1) - (p1 - p0)) / dt**2
    h = pad_h[k + 2]
    c, s = np.cos(h), np.sin(h)
    accel = np.stack(
        [c * accel_world[:, 0] + s * accel_world[:, 1], -s * accel_world[:, 0] + c * accel_world[:, 1]], -1
    )
    yaw_rate = geo.wrap_to_pi(pad_h[k + 2] - pad_h[k + 1]) / dt
    accel = accel + rng.normal(0.0, config.accel_sigma, accel.shape)
    yaw_rate = yaw_rate + rng.normal(0.0, config.yaw_rate_sigma, yaw_rate.shape)
    return accel.astype(np.float32), np.asarray(yaw_rate, np.float32)


def gps_readings(xy: np.ndarray, rng: np.random.Generator, config: ImuGpsConfig | None = None) -> np.ndarray:
    """GPS fixes (F, 2) float64 [m]: world positions ``xy`` plus Gaussian noise."""
    config = config or ImuGpsConfig()
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    return xy + rng.normal(0.0, config.gps_sigma, xy.shape)
