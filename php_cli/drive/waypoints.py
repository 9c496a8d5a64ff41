"""The end-to-end baseline's waypoints as a Trajectory for the MPC (what the interpreter is to PHP).

The network predicts K waypoints ``dt`` apart in time (``php_cli.model.e2e``). AIM and
TransFuser steer at the first waypoints with a PID and take the target speed from their
spacing (TransFuser: twice the distance between the first two, at 0.5 s), braking below
0.4 m/s. Here the same MPC as the php agent's tracks them:

- **Path**: the polyline from the ego (0, 0) through the waypoints, resampled every
  ``spacing`` m, extended straight on along its last direction to ``min_length`` m (the MPC
  looks 2 s ahead, which a car faster than the prediction drives past); a path too short to
  have a direction (under ``spacing``) runs straight ahead along the ego's heading;
- **Speed**: each stretch between two waypoints is driven at its length / ``dt``; the speed
  profile is that along the path (the extension at the last stretch's);
- **Stop**: when the mean speed of the first ``speed_points`` stretches is under
  ``brake_speed``, the trajectory stops where the waypoints end (the car stands still at
  the prediction's end, at once when they bunch at the ego).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from php_cli.drive.interpreter import Trajectory
from php_cli.world import geometry as geo


@dataclass(frozen=True)
class WaypointConfig:
    spacing: float = 1.0  # path resampling step [m] (the interpreter's)
    min_length: float = 10.0  # the path is extended straight on to this length [m]
    brake_speed: float = 0.4  # a target speed under this stops the car (TransFuser's) [m/s]
    speed_points: int = 2  # the target speed is the mean over the first this many stretches

    def to_dict(self) -> dict:
        return asdict(self)


def waypoint_trajectory(waypoints: np.ndarray, dt: float, cfg: WaypointConfig | None = None) -> Trajectory:
    """Trajectory = [Path, Speed, Stop] of predicted waypoints (rules in the module docstring).

    :param waypoints: (K, 2) [m], ego frame, the ego's centre ``dt``, 2 ``dt``, ... ahead
    :param dt: time between waypoints [s]
    """
    cfg = cfg or WaypointConfig()
    points = np.vstack([np.zeros((1, 2)), np.asarray(waypoints, float).reshape(-1, 2)])
    stretch = np.linalg.norm(np.diff(points, axis=0), axis=1)  # (K,) [m]
    speeds = stretch / dt  # (K,) [m/s], each stretch's
    target = float(speeds[: cfg.speed_points].mean())
    ends = np.cumsum(stretch)  # arc length at each waypoint [m]
    line = points[np.concatenate([[True], stretch > 1e-9])]
    if float(ends[-1]) < cfg.spacing:  # no direction to speak of: straight ahead
        line = np.array([[0.0, 0.0], [cfg.spacing, 0.0]])
    direction = (line[-1] - line[-2]) / np.linalg.norm(line[-1] - line[-2])
    total = float(geo.cumulative_length(line)[-1])
    if total < cfg.min_length:
        line = np.vstack([line, line[-1] + (cfg.min_length - total) * direction])
    path = geo.resample_step(line, cfg.spacing)
    s = geo.cumulative_length(path)
    profile = speeds[np.clip(np.searchsorted(ends, s, side="left"), 0, len(speeds) - 1)]  # the stretch s lies in
    if target < cfg.brake_speed:
        return Trajectory(path, target, True, "waypoints", float(ends[-1]), np.zeros(len(path)))
    return Trajectory(path, float(profile[0]), False, "", math.inf, profile)
