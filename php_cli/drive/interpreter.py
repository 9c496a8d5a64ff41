"""The double-edge interpreter (paper Section III-E): a double-edge into Trajectory = [Path, Speed, Stop].

Input is a :class:`~php_cli.label.double_edge.DoubleEdgeLabel` (the ground truth, for the
privileged agent) or a :class:`~php_cli.model.prediction.Prediction` (the network's), in
the ego frame (x forward, y left, [m]). Output is a :class:`Trajectory` in the same frame.

- **Planned sections.** Left point ``j`` and right point ``j`` of one double-edge are the
  two ends of a cross-section of its lane. A section is *planned* when both ends have
  plan = 1 and the lane is valid; its midpoint is a Path point (Eq. 9). It is *occupied*
  when either end has occ = 0 (occ = 1 means free, the paper's convention).
- **Path** (Eq. 9). The midpoints are chained from the ego forward: each next point is
  the nearest one ahead of the last (ahead along the direction the chain is going, with
  lateral offset counted ``lateral_weight`` times), so a turning path is ordered along
  the turn, not by x. The chain is smoothed (Gaussian along its length, ends kept by odd
  reflection), resampled every ``spacing`` m, and starts at the foot of the ego on it.
- **DLF** (Eq. 10). Only dir = 1 lanes count. Stop when a planned section is occupied
  within the stopping horizon ``v^2 / (2 a_comfort) + horizon_margin`` ahead of the
  front bumper, or when the chain has one point or none. The obstacle's rear lies
  somewhere between the last free planned section and the first occupied one, so the
  car stops ``standoff`` before that free section (the nearer, safe end).
  ``dlf=False`` is the paper's Eq. 10 as written, Table IV row C: any planned section
  occupied, whatever its lane's direction and however far, stops the car.
- **Lights.** A red light, or a yellow the car can stop for braking at most
  ``yellow_decel``, stops it before the line: where the path enters an int = 1 lane (the
  last planned section before the first junction one). Once the front is past the line
  the car goes on. This is not part of DLF and applies with ``dlf=False`` too.
- **Speed.** The predicted speed (the lane's limit) times ``speed_factor``, lowered where
  the path curves so that the lateral acceleration stays under ``a_lat`` and braked
  down to that ahead of a curve at ``a_comfort``: a profile along the path, whose value at
  the ego is ``Trajectory.speed``.

Stop reasons: ``""`` (no stop), ``"occupied"``, ``"short_path"``, ``"red_light"``,
``"yellow_light"``; of several, the one that stops the car first.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.world import geometry as geo
from php_cli.world.scene import SIGNAL_RED, SIGNAL_YELLOW


@dataclass(frozen=True)
class InterpreterConfig:
    spacing: float = 1.0  # path resampling step [m]
    smoothing: float = 2.0  # Gaussian smoothing of the chained midpoints, standard deviation along the path [m]
    max_link: float = 14.0  # the chain's next point lies within this (lateral offsets weighted) of the last [m]
    lateral_weight: float = 2.0  # the chain's link length counts lateral offset this many times
    min_step: float = 0.5  # the chain's next point lies at least this far ahead of the last [m]
    start_behind: float = 1.0  # the chain's first point may lie this far behind the ego's centre [m]
    a_comfort: float = 3.0  # deceleration of the stopping horizon and of the speed profile [m/s^2]
    horizon_margin: float = 5.0  # added to the braking distance v^2 / (2 a_comfort) [m]
    ego_front: float = 2.4  # ego centre to front bumper (EgoVehicle.LENGTH / 2) [m]
    standoff: float = 1.5  # gap kept between the front bumper and an occupied section [m]
    line_standoff: float = 0.5  # gap kept between the front bumper and a stop line [m]
    yellow_decel: float = 4.0  # a yellow stops the car when it can stop before the line braking at most this [m/s^2]
    occupancy_lateral: float = 2.5  # planned sections off the chain count for occupancy within this of the path [m]
    speed_factor: float = 0.9  # target speed / predicted speed limit
    a_lat: float = 2.5  # lateral acceleration allowed in curves [m/s^2]
    min_curve_speed: float = 2.0  # curves never lower the target below this [m/s]
    curvature_window: float = 3.0  # curvature is measured as the heading change over this [m]
    fallback_length: float = 10.0  # straight path ahead given when there is none (the car stops on it) [m]

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Trajectory:
    """[Path, Speed, Stop] (Eq. 11) in the ego frame of the frame it was made from."""

    path: np.ndarray  # (K, 2) float [m], ordered ahead, every ``spacing`` m; path[0] is the ego's foot on it
    speed: float  # target speed at the ego [m/s]
    stop: bool
    reason: str = ""  # why it stops (see the module docstring)
    stop_distance: float = math.inf  # where the ego's centre must stand still: arc length from path[0] [m]
    speed_profile: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) target speed per path point [m/s]


@dataclass
class _Sections:
    """Planned sections of a frame (internal): midpoints (n, 2) [m], their lane's int/dir, occupied."""

    mid: np.ndarray
    int: np.ndarray
    dir: np.ndarray
    occupied: np.ndarray


def planned_sections(label: DoubleEdgeLabel) -> _Sections:
    """Midpoints of the cross-sections whose left and right points both have plan = 1 (Eq. 9)."""
    nh = label.points.shape[1] // 2
    valid = np.asarray(label.valid, bool)[:, None]
    plan = (label.plan[:, :nh] == 1) & (label.plan[:, nh:] == 1) & valid  # (nd, nh)
    lane, k = np.nonzero(plan)
    left = label.points[lane, k].astype(float)
    right = label.points[lane, nh + k].astype(float)
    occupied = (label.occ[lane, k] == 0) | (label.occ[lane, nh + k] == 0)
    return _Sections(
        mid=(left + right) / 2, int=label.int[lane] == 1, dir=label.dir[lane] == 1, occupied=np.asarray(occupied, bool)
    )


def chain(points: np.ndarray, cfg: InterpreterConfig) -> np.ndarray:
    """Indices of ``points`` (n, 2) [m] in driving order from the ego at (0, 0) heading +x.

    Each next point is the nearest one at least ``min_step`` ahead of the last along the
    chain's current direction (the first one: at most ``start_behind`` behind the ego), with lateral offsets weighted ``lateral_weight`` times and
    within ``max_link``; points never picked (behind, duplicates, strays) are left out.
    """
    pts = np.asarray(points, float).tolist()  # a few dozen points: plain floats beat numpy calls here
    free = list(range(len(pts)))
    order: list[int] = []
    cx = cy = 0.0
    hx, hy = 1.0, 0.0
    lw = cfg.lateral_weight
    while free:
        least = cfg.min_step if order else -cfg.start_behind
        best, best_cost = -1, cfg.max_link
        for j in free:
            dx, dy = pts[j][0] - cx, pts[j][1] - cy
            fwd = dx * hx + dy * hy
            if fwd < least:
                continue
            cost = math.hypot(fwd, lw * (dy * hx - dx * hy))
            if cost <= best_cost and (best < 0 or cost < best_cost):
                best, best_cost = j, cost
        if best < 0:
            break
        free.remove(best)
        dx, dy = pts[best][0] - cx, pts[best][1] - cy
        if order:  # the first link starts at the ego, whose heading is the chain's first direction
            d = math.hypot(dx, dy)
            hx, hy = dx / d, dy / d
        cx, cy = pts[best]
        order.append(best)
    return np.array(order, dtype=int)


def smooth(points: np.ndarray, cfg: InterpreterConfig) -> np.ndarray:
    """The chain resampled every ``spacing`` m and Gaussian-smoothed; straight lines and both ends are kept."""
    dense = geo.resample_step(points, cfg.spacing)
    sigma = cfg.smoothing / cfg.spacing
    r = min(int(math.ceil(3 * sigma)), len(dense) - 1)
    if r < 1:
        return dense
    # Odd reflection about each end: a straight line stays straight, and the ends stay put.
    padded = np.concatenate([2 * dense[0] - dense[r:0:-1], dense, 2 * dense[-1] - dense[-2 : -r - 2 : -1]])
    kernel = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    out = np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)], axis=-1)
    return geo.resample_step(out, cfg.spacing)


def from_ego(line: np.ndarray, cfg: InterpreterConfig) -> np.ndarray:
    """``line`` from the foot of the ego (the origin) on it onward; extended straight back when the ego is behind it."""
    u0 = line[1] - line[0]
    u0 = u0 / max(np.linalg.norm(u0), 1e-9)
    behind = float(line[0] @ u0)  # how far the first point lies ahead of the ego's foot on the first segment
    if behind > 0:
        line = np.vstack([line[0] - behind * u0, line])
    s0 = float(geo.project(line, np.zeros((1, 2)))[0][0])
    total = geo.cumulative_length(line)[-1]
    s = np.append(np.arange(s0, total, cfg.spacing), total)
    if len(s) > 2 and s[-1] - s[-2] < 1e-6:
        s = s[:-1]
    return geo.interpolate(line, s)


def along(path: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length along ``path`` [m] (negative behind path[0]) and lateral distance [m] of ``points`` (M, 2)."""
    if len(points) == 0:
        return np.zeros(0), np.zeros(0)
    s, lat = geo.project(path, points)
    u0 = path[1] - path[0]
    u0 = u0 / max(np.linalg.norm(u0), 1e-9)
    back = (points - path[0]) @ u0
    behind = (s <= 1e-9) & (back < 0)
    s = np.where(behind, back, s)
    return s, np.abs(lat)


def speed_profile(path: np.ndarray, limit: float, cfg: InterpreterConfig) -> np.ndarray:
    """Target speed at each path point [m/s]: ``limit`` lowered for curvature and braked down to it ahead."""
    v = np.full(len(path), max(float(limit), 0.0))
    if len(path) < 3:
        return v
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    heading = np.unwrap(np.arctan2(*np.diff(path, axis=0).T[::-1]))
    # Curvature of each segment pair from the heading change over ``curvature_window``; each point
    # takes the largest one within twice that ahead (the smoothed ends are straighter than the road).
    w = max(1, int(round(cfg.curvature_window / cfg.spacing)))
    kappa = np.zeros(len(path))
    if len(heading) > w:
        turn = np.abs(heading[w:] - heading[:-w]) / (w * cfg.spacing)
        kappa[: len(turn)] = turn
        kappa[len(turn) :] = turn[-1]
    ahead = np.lib.stride_tricks.sliding_window_view(np.append(kappa, np.full(2 * w, kappa[-1])), 2 * w + 1)
    kappa = ahead.max(axis=1)[: len(path)]
    v_curve = np.sqrt(cfg.a_lat / np.maximum(kappa, 1e-9))
    v = np.minimum(v, np.maximum(v_curve, min(cfg.min_curve_speed, v.max())))
    # Brake down to each point's speed at a_comfort: v_i <= sqrt(v_{i+1}^2 + 2 a ds).
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * cfg.a_comfort * seg[i]))
    return v


def stopping_horizon(ego_speed: float, cfg: InterpreterConfig) -> float:
    """Distance ahead of the front bumper in which an occupied planned section stops the car [m]."""
    return ego_speed**2 / (2 * cfg.a_comfort) + cfg.horizon_margin


def interpret(
    label: DoubleEdgeLabel, ego_speed: float, *, dlf: bool = True, config: InterpreterConfig | None = None
) -> Trajectory:
    """Trajectory = [Path, Speed, Stop] of one frame (paper Eq. 9-11; rules in the module docstring).

    :param label: the frame's double-edges (ground truth or prediction), ego frame [m]
    :param ego_speed: the ego's speed [m/s]
    :param dlf: late fusion with the direction filter and the stopping horizon (Table IV row D);
        False: any occupied planned section stops (row C)
    :param config: interpreter constants
    """
    cfg = config or InterpreterConfig()
    sec = planned_sections(label)
    order = chain(sec.mid, cfg)
    limit = float(label.speed) * cfg.speed_factor
    if len(order) <= 1:
        path = np.zeros((int(cfg.fallback_length / cfg.spacing) + 1, 2))
        path[:, 0] = np.arange(len(path)) * cfg.spacing
        stop_at = 0.0
        if len(order) == 1:
            # Up to the one planned point (Eq. 10's length-1 path), never beyond it.
            stop_at = max(0.0, float(sec.mid[order[0]] @ np.array([1.0, 0.0])) - cfg.ego_front)
        return Trajectory(path, 0.0, True, "short_path", stop_at, np.zeros(len(path)))

    path = from_ego(smooth(sec.mid[order], cfg), cfg)
    profile = speed_profile(path, limit, cfg)
    stops: list[tuple[float, str]] = []

    # Occupancy (Eq. 10): every planned section near the path, chained or not.
    s, lat = along(path, sec.mid)
    near = (lat <= cfg.occupancy_lateral) & (s >= 0)
    near[order] = s[order] >= 0
    counts = near & (sec.dir if dlf else np.ones_like(near))
    occupied = counts & sec.occupied
    if occupied.any():
        s_occ = float(s[occupied].min())
        free_before = near & ~sec.occupied & (s < s_occ)
        rear = float(s[free_before].max()) if free_before.any() else cfg.ego_front
        if not dlf or rear - cfg.ego_front <= stopping_horizon(ego_speed, cfg):
            stops.append((max(0.0, rear - cfg.ego_front - cfg.standoff), "occupied"))

    # Lights: the line is the last planned section before the chain's first junction section.
    if label.signal in (SIGNAL_RED, SIGNAL_YELLOW):
        s_chain = s[order]
        is_int = sec.int[order]
        enter = np.flatnonzero(is_int[1:] & ~is_int[:-1])
        if len(enter):
            line = float(s_chain[enter[0]])
            room = line - cfg.ego_front - cfg.line_standoff
            if line - cfg.ego_front > 0:
                if label.signal == SIGNAL_RED:
                    stops.append((max(0.0, room), "red_light"))
                elif room > 0 and ego_speed**2 / (2 * room) <= cfg.yellow_decel:
                    stops.append((room, "yellow_light"))

    if not stops:
        return Trajectory(path, float(profile[0]), False, "", math.inf, profile)
    stop_at, reason = min(stops)
    return Trajectory(path, float(profile[0]), True, reason, stop_at, profile)
