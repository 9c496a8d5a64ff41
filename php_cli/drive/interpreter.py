"""The double-edge interpreter (paper Section III-E): a double-edge into Trajectory = [Path, Speed, Stop].

Input is a :class:`~php_cli.label.double_edge.DoubleEdgeLabel` (the ground truth, for the
privileged agent) or a :class:`~php_cli.model.prediction.Prediction` (the network's), in
the ego frame (x forward, y left, [m]). Output is a :class:`Trajectory` in the same frame.

- **Planned sections.** Left point ``j`` and right point ``j`` of one double-edge are the
  two ends of a cross-section of its lane. A section is *planned* when both ends have
  plan = 1 and the lane is valid; its midpoint is a Path point (Eq. 9). It is *occupied*
  when either end has occ = 0 (occ = 1 means free, the paper's convention).
- **Path** (Eq. 9). The midpoints are chained from the ego forward: each next point is
  the nearest one ahead of the last, ahead along the bisector of the two sections' lane
  directions (a section's direction is normal to its left-right segment; the ego's
  heading stands for the first), with lateral offset counted ``lateral_weight`` times.
  On a circular arc the bisector is the chord's direction, so a turn is ordered along
  the turn, not by x, and a ring's sections 12 m apart still link. The chain is joined
  by cubic Hermite curves along those directions, smoothed (Gaussian along its length,
  ends kept by odd reflection), resampled every ``spacing`` m, and starts at the foot of
  the ego on it. When the target point is the route's end (nearer than
  ``destination_radius``; the scene gives it only within 10 m of the end) and lies
  beyond the chain, it ends the chain: the plan stops at the last section before the end.
- **DLF** (Eq. 10). Only dir = 1 lanes count. Stop when a planned section is occupied
  within the stopping horizon ``v^2 / (2 a_comfort) + horizon_margin`` ahead of the
  front bumper, or when the chain has one point or none (the front stops at the one
  point, the car braking to it on the lane's speed), or when its path from the ego's foot
  is shorter than ``MIN_PATH_LENGTH`` (a degenerate prediction: the ego at or past the
  chain's end; the same stop at that end, ``short_path``). The obstacle's rear lies
  somewhere between the last free planned section and the first occupied one, so the
  car stops ``standoff`` before that free section (the nearer, safe end).
  ``dlf=False`` is the paper's Eq. 10 as written, Table IV row C: any planned section
  occupied, whatever its lane's direction and however far, stops the car.
- **Lights.** A red light, or a yellow the car can stop for braking at most
  ``yellow_decel``, stops it ``line_standoff`` before the line: the first section of the
  first junction (int = 1) lane that starts ahead on the path with an approach lane's
  section on it (:func:`stop_line`). Once the front is past the line the car goes on.
  This is not part of DLF and applies with ``dlf=False`` too.
- **Speed.** The predicted speed (the lane's limit) times ``speed_factor``, lowered where
  the path curves so that the lateral acceleration stays under ``a_lat`` and braked
  down to that ahead of a curve at ``a_comfort``: a profile along the path, whose value at
  the ego is ``Trajectory.speed``.

- **Lane changes** (with DLF). The chain's first lane change waits at its start while the
  target lane has an occupied section from ``change_gap_behind`` behind the ego to the
  change's end (:func:`lane_change_blocked`): a car beside the ego is on no planned section.

- **Crossings** (with DLF). A junction lane off the route that crosses the path ahead, with
  a car on it before or in the crossing, stops the car before the crossing
  (:func:`crossing_stop`): the car is on no planned section until it is across the path.

Stop reasons: ``""`` (no stop), ``"occupied"``, ``"short_path"``, ``"red_light"``,
``"yellow_light"``, ``"lane_change"``, ``"crossing"``; of several, the one that stops the car first.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.world import geometry as geo
from php_cli.world.scene import SIGNAL_RED, SIGNAL_YELLOW

# A path from the ego's foot shorter than this has no direction to drive along; it stops as a path
# of one point does (a weak network's chain of two points 0.2 m apart behind the foot gave one) [m].
MIN_PATH_LENGTH = 0.01


@dataclass(frozen=True)
class InterpreterConfig:
    spacing: float = 1.0  # path resampling step [m]
    smoothing: float = 2.0  # Gaussian smoothing of the chained midpoints, standard deviation along the path [m]
    max_link: float = 16.0  # the chain's next point lies within this (lateral offsets weighted) of the last [m]
    lateral_weight: float = 2.0  # the chain's link length counts lateral offset this many times
    min_step: float = 0.5  # the chain's next point lies at least this far ahead of the last [m]
    start_behind: float = 1.0  # the chain's first point may lie this far behind the ego's centre [m]
    a_comfort: float = 3.0  # deceleration of the stopping horizon and of the speed profile [m/s^2]
    horizon_margin: float = 5.0  # added to the braking distance v^2 / (2 a_comfort) [m]
    ego_front: float = 2.4  # ego centre to front bumper (EgoVehicle.LENGTH / 2) [m]
    standoff: float = 1.5  # gap kept between the front bumper and an occupied section [m]
    line_standoff: float = 0.5  # gap kept between the front bumper and a stop line [m]
    line_tolerance: float = 1.5  # a junction lane's first section is a line with an approach section this near [m]
    yellow_decel: float = 4.0  # a yellow stops the car when it can stop before the line braking at most this [m/s^2]
    change_offset: float = 1.5  # a chain link this far across its lane's direction is a lane change [m]
    change_gap_behind: float = 10.0  # a lane change waits for the target lane free from this behind the ego on [m]
    cross_width: float = 2.5  # a junction lane whose centre comes this near the path crosses it [m]
    cross_margin: float = 2.5  # a crossing car's half length: kept before the crossing's nearest point [m]
    occupancy_lateral: float = 2.5  # planned sections off the chain count for occupancy within this of the path [m]
    speed_factor: float = 0.9  # target speed / predicted speed limit
    a_lat: float = 2.5  # lateral acceleration allowed in curves [m/s^2]
    min_curve_speed: float = 2.0  # curves never lower the target below this [m/s]
    curvature_window: float = 3.0  # curvature is measured as the heading change over this [m]
    fallback_length: float = 10.0  # straight path given when there is none (the car stops on it) [m]
    destination_radius: float = 8.0  # a target point this near is the route's end (others lie >= 10 m ahead) [m]
    plan_fallback: float = 0.0  # a prediction whose plan = 1 sections chain to one point or none is read again with
    # plan = (plan_prob >= this) (0: off, the paper's interpreter; ground truth has no probabilities)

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
    """Planned sections of a frame (internal): midpoints (n, 2) [m], unit lane directions (n, 2), their
    double-edge and index along it, their lane's int/dir, occupied."""

    mid: np.ndarray
    tangent: np.ndarray
    lane: np.ndarray
    k: np.ndarray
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
    # The lane runs along the section's normal: left minus right turned by -90 degrees.
    across = left - right
    tangent = np.stack([across[:, 1], -across[:, 0]], axis=-1)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    return _Sections(
        mid=(left + right) / 2,
        tangent=tangent.reshape(-1, 2),
        lane=lane,
        k=k,
        int=label.int[lane] == 1,
        dir=label.dir[lane] == 1,
        occupied=np.asarray(occupied, bool),
    )


def chain(points: np.ndarray, tangents: np.ndarray, cfg: InterpreterConfig) -> np.ndarray:
    """Indices of ``points`` (n, 2) [m] in driving order from the ego at (0, 0) heading +x.

    ``tangents`` (n, 2) are the unit lane directions at the points. A link from the last
    point to a candidate is measured along the bisector of their two directions (the
    ego's heading for the first link): on a circular arc that is the chord's own
    direction, so a curve's sections, however far apart, link with no lateral offset.
    Each next point is the nearest one at least ``min_step`` ahead of the last along that
    bisector (the first one: at most ``start_behind`` behind the ego), with lateral offsets
    weighted ``lateral_weight`` times and within ``max_link``, its direction within 90
    degrees of the last one's; points never picked (behind, duplicates, strays) are left out.
    """
    pts = np.asarray(points, float).tolist()  # a few dozen points: plain floats beat numpy calls here
    tan = np.asarray(tangents, float).tolist()
    free = list(range(len(pts)))
    order: list[int] = []
    cx = cy = 0.0
    hx, hy = 1.0, 0.0
    lw = cfg.lateral_weight
    while free:
        least = cfg.min_step if order else -cfg.start_behind
        best, best_cost = -1, cfg.max_link
        for j in free:
            tx, ty = tan[j]
            if tx * hx + ty * hy <= 0.0:
                continue
            bx, by = hx + tx, hy + ty
            nb = math.hypot(bx, by)
            bx, by = bx / nb, by / nb
            dx, dy = pts[j][0] - cx, pts[j][1] - cy
            fwd = dx * bx + dy * by
            if fwd < least:
                continue
            cost = math.hypot(fwd, lw * (dy * bx - dx * by))
            if cost <= best_cost and (best < 0 or cost < best_cost):
                best, best_cost = j, cost
        if best < 0:
            break
        free.remove(best)
        cx, cy = pts[best]
        hx, hy = tan[best]
        order.append(best)
    return np.array(order, dtype=int)


def hermite(points: np.ndarray, tangents: np.ndarray, step: float) -> np.ndarray:
    """The polyline through ``points`` (n, 2) [m] along cubic Hermite curves that leave and reach each
    point along its ``tangents`` (n, 2, unit), points every ``step`` m or closer.

    Each link's tangents are scaled by its chord, which follows a circular arc closely: sections
    12 m apart on a 15 m ring give a path on the ring, where the chords would cut 1.2 m inside.
    """
    p0, p1 = points[:-1], points[1:]
    chord = np.linalg.norm(p1 - p0, axis=1, keepdims=True)  # (n-1, 1)
    m0, m1 = tangents[:-1] * chord, tangents[1:] * chord
    k = max(2, int(math.ceil(float(chord.max()) / step)) + 1) if len(chord) else 2
    t = np.linspace(0.0, 1.0, k)[:-1, None, None]  # (k-1, 1, 1): each link's own end is the next one's start
    h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
    curve = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1  # (k-1, n-1, 2)
    return np.vstack([curve.transpose(1, 0, 2).reshape(-1, 2), points[-1:]])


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
    sec, order, points, tangents = _chained(label, cfg)
    if len(points) <= 1 and cfg.plan_fallback > 0 and getattr(label, "plan_prob", None) is not None:
        label = replace(label, plan=((label.plan_prob >= cfg.plan_fallback) & label.valid[:, None]).astype(np.uint8))
        sec, order, points, tangents = _chained(label, cfg)
    limit = float(label.speed) * cfg.speed_factor
    if len(points) <= 1:
        return _short_path(points, limit, cfg)
    points, tangents = with_lane_behind(points, tangents, label, sec, order)

    path = from_ego(smooth(hermite(points, tangents, cfg.spacing / 2), cfg), cfg)
    if len(path) < 2 or geo.cumulative_length(path)[-1] < MIN_PATH_LENGTH:
        # The chain has points, but nothing of its line lies beyond the ego's foot on it (the ego is at or
        # past its end, or the line folds back onto itself): no path to drive, the one-point stop at its end.
        return _short_path(path[-1:], limit, cfg)
    profile = speed_profile(path, limit, cfg)
    stops: list[tuple[float, str]] = []

    # Occupancy (Eq. 10): every planned section near the path, chained or not.
    s, lat = along(path, sec.mid)
    near = (lat <= cfg.occupancy_lateral) & (s >= 0)
    near[order] = s[order] >= 0
    counts = near & (sec.dir if dlf else np.ones_like(near))
    occupied = counts & sec.occupied
    s_occ = float(s[occupied].min()) if occupied.any() else math.inf
    if dlf:
        s_occ = min(s_occ, occupied_past_end(label, path, sec, cfg))
    if s_occ < math.inf:
        free_before = near & ~sec.occupied & (s < s_occ)
        rear = float(s[free_before].max()) if free_before.any() else cfg.ego_front
        if not dlf or rear - cfg.ego_front <= stopping_horizon(ego_speed, cfg):
            stops.append((max(0.0, rear - cfg.ego_front - cfg.standoff), "occupied"))

    # Lane changes (with DLF): the target lane beside the ego must be free before the path leaves its lane.
    if dlf:
        change = lane_change_blocked(label, path, sec, order, cfg)
        if change is not None:
            stops.append((change, "lane_change"))

    # Crossing junction lanes (with DLF): a car on its way across the path, not on it yet.
    if dlf:
        cross = crossing_stop(label, path, cfg)
        if cross is not None and cross - cfg.ego_front <= stopping_horizon(ego_speed, cfg):
            stops.append((max(0.0, cross - cfg.ego_front - cfg.standoff - cfg.cross_margin), "crossing"))

    # Lights: stop before the line where the path enters a junction, until the front is past it.
    if label.signal in (SIGNAL_RED, SIGNAL_YELLOW):
        line = stop_line(s, lat <= cfg.occupancy_lateral, sec, cfg)
        if line is not None and line - cfg.ego_front > 0:
            room = line - cfg.ego_front - cfg.line_standoff
            if label.signal == SIGNAL_RED:
                stops.append((max(0.0, room), "red_light"))
            elif room > 0 and ego_speed**2 / (2 * room) <= cfg.yellow_decel:
                stops.append((room, "yellow_light"))

    if not stops:
        return Trajectory(path, float(profile[0]), False, "", math.inf, profile)
    stop_at, reason = min(stops)
    return Trajectory(path, float(profile[0]), True, reason, stop_at, profile)


def occupied_past_end(label: DoubleEdgeLabel, path: np.ndarray, sec: _Sections, cfg: InterpreterConfig) -> float:
    """Arc length [m] (beyond the path's end) of the nearest occupied section of a planned lane that lies
    past the path's end, within ``occupancy_lateral`` of its straight continuation and
    ``destination_radius`` of it; inf if none.

    The plan ends at the route's end (and 40 m ahead), and a car standing just past it is on no
    planned section: the car drove to the end at 10 m/s into the queue standing there (long-005).
    """
    nh = label.points.shape[1] // 2
    lanes = np.unique(sec.lane)
    if not len(lanes) or len(path) < 2:
        return math.inf
    occ = ((label.occ[lanes, :nh] == 0) | (label.occ[lanes, nh:] == 0)).reshape(-1)
    if not occ.any():
        return math.inf
    mids = ((label.points[lanes, :nh] + label.points[lanes, nh:]).astype(float) / 2).reshape(-1, 2)[occ]
    u = path[-1] - path[-2]
    u = u / max(float(np.linalg.norm(u)), 1e-9)
    d = mids - path[-1]
    ahead, lat = d @ u, np.abs(d[:, 0] * u[1] - d[:, 1] * u[0])
    past = (ahead >= 0) & (ahead <= cfg.destination_radius) & (lat <= cfg.occupancy_lateral)
    return float(geo.cumulative_length(path)[-1] + ahead[past].min()) if past.any() else math.inf


def with_lane_behind(
    points: np.ndarray, tangents: np.ndarray, label: DoubleEdgeLabel, sec: _Sections, order: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The path's points (n, 2) [m] and directions, after the first chained section's own lane's sections
    back to the first one behind the ego (x <= 0) when the chain starts ahead of it.

    The labeller plans sections from the ego's progress on, so the first lies up to a section spacing
    ahead, and the path is extended back to the ego's foot from it: straight along its direction,
    which on a tight curve lay 1.6 m aside of the lane, and the MPC steered the car there, into the
    car on the lane beside (long-008, a two-lane U-turn). The lane's unplanned sections before it
    are where the lane runs.
    """
    if not len(order) or points[0, 0] <= 0.0 or sec.k[order[0]] == 0:
        return points, tangents
    nh = label.points.shape[1] // 2
    lane, k0 = int(sec.lane[order[0]]), int(sec.k[order[0]])
    left, right = label.points[lane, :k0].astype(float), label.points[lane, nh : nh + k0].astype(float)
    mid = (left + right) / 2
    across = left - right
    t = np.stack([across[:, 1], -across[:, 0]], axis=-1)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-9)
    behind = np.flatnonzero(mid[:, 0] <= 0.0)
    first = int(behind[-1]) if len(behind) else 0
    return np.vstack([mid[first:], points]), np.vstack([t[first:], tangents])


def with_destination(
    points: np.ndarray, tangents: np.ndarray, target: np.ndarray, cfg: InterpreterConfig
) -> tuple[np.ndarray, np.ndarray]:
    """The chained points (n, 2) [m] and their directions, with the target point (2,) [m] after them when
    it is the route's end and continues them: ahead of the ego, beyond the last point along its
    direction and within ``max_link`` of it.

    The scene's target point is the next route waypoint at least 10 m ahead along the route, except
    the last one, the route's end; so a target within ``destination_radius`` is the destination. The
    plan ends there, and the last planned section lies up to a section spacing (6.7 m) before it:
    without the target the car would stop short of the end (Eq. 10's one-point path) and not complete
    the route.
    """
    target = np.asarray(target, float).reshape(2)
    if not (np.all(np.isfinite(target)) and target[0] > 0 and np.hypot(*target) <= cfg.destination_radius):
        return points, tangents
    last, heading = (points[-1], tangents[-1]) if len(points) else (np.zeros(2), np.array([1.0, 0.0]))
    link = float(np.linalg.norm(target - last))
    if float((target - last) @ heading) < cfg.min_step or link > cfg.max_link:
        return points, tangents
    chord = (target - last) / link
    return np.vstack([points, target]), np.vstack([tangents, chord])


def _chained(label: DoubleEdgeLabel, cfg: InterpreterConfig):
    """The planned sections, their chain order and the chained points and directions (Eq. 9)."""
    sec = planned_sections(label)
    order = chain(sec.mid, sec.tangent, cfg)
    points, tangents = with_destination(sec.mid[order], sec.tangent[order], label.target_point, cfg)
    return sec, order, points, tangents


def _short_path(points: np.ndarray, limit: float, cfg: InterpreterConfig) -> Trajectory:
    """Eq. 10's stop on a path of one point or none: a straight path towards the point (ahead, else
    along the ego's heading), the front stopping at the point (at once when there is none).

    The speed profile is the lane's, so the MPC brakes comfortably to a stop point ahead rather than
    standing still short of it; with no point the stop is at the ego and the car brakes at once.
    """
    heading = np.array([1.0, 0.0])
    stop_at = 0.0
    if len(points):
        p = points[0]
        dist = float(np.hypot(*p))
        if p[0] > 0 and dist > 1e-6:
            heading = p / dist
            stop_at = max(0.0, dist - cfg.ego_front)
    path = np.arange(int(cfg.fallback_length / cfg.spacing) + 1)[:, None] * cfg.spacing * heading
    profile = np.full(len(path), max(limit, 0.0))
    return Trajectory(path, float(profile[0]), True, "short_path", stop_at, profile)


def stop_line(s: np.ndarray, near: np.ndarray, sec: _Sections, cfg: InterpreterConfig) -> float | None:
    """Arc length along the path [m] of the next line where it enters a junction, or None.

    :param s: arc length of every planned section (negative behind the path's start) [m]
    :param near: the sections within ``occupancy_lateral`` of the path

    A junction (int = 1) lane is entered at its first section when that one is planned (the lane
    starts ahead of the ego) and a non-junction lane's planned section lies within
    ``line_tolerance`` of it: the approach lane's last section and the junction lane's first both
    lie on the line. The chain alone cannot place the line, since it keeps only one of those two
    duplicates, either one. A junction lane the ego is already in has its first section behind,
    unplanned, and a junction lane after another one (inside a junction) has no approach lane there.
    """
    road = s[near & ~sec.int]
    if not len(road):
        return None
    lines = [
        float(s[i])
        for i in np.flatnonzero(near & sec.int & (sec.k == 0))
        if np.abs(road - s[i]).min() <= cfg.line_tolerance
    ]
    return min(lines) if lines else None


def lane_change_blocked(
    label: DoubleEdgeLabel, path: np.ndarray, sec: _Sections, order: np.ndarray, cfg: InterpreterConfig
) -> float | None:
    """Where the ego's centre must wait [m along the path] when the chain's first lane change is not
    free yet; None when there is none or it is free.

    A lane change is a link between sections of two double-edges more than ``change_offset``
    apart across the first one's direction. Occupancy (Eq. 10) sees only what lies on the path,
    and the path reaches the target lane ahead of a car driving beside the ego there: the car
    would be cut off from its side. So any occupied section of the target lane, planned or not,
    from ``change_gap_behind`` behind the ego to the link's end holds the car in its lane at the
    link's start (where the path leaves the lane) until that stretch is free. Once the ego is past
    the link's start the chain no longer holds it and the change goes on.
    """
    if not len(order):
        return None
    pts, tan, lane = sec.mid[order], sec.tangent[order], sec.lane[order]
    # The ego starts the chain: a first section across from it (along the bisector of the ego's
    # heading and the section's direction, so a turn's first section is not) is a change from
    # the ego's lane, to be waited for where the ego is: a plan that already begins in the next
    # lane would otherwise steer the car into a car beside it there.
    bis = np.array([1.0, 0.0]) + tan[0]
    bis /= max(float(np.linalg.norm(bis)), 1e-9)
    if abs(float(bis[0] * pts[0, 1] - bis[1] * pts[0, 0])) > cfg.change_offset:
        s_start, s_end = 0.0, float(along(path, pts[:1])[0][0])
        target = int(lane[0])
    else:
        d = pts[1:] - pts[:-1]
        across = np.abs(tan[:-1, 0] * d[:, 1] - tan[:-1, 1] * d[:, 0])
        links = np.flatnonzero((lane[1:] != lane[:-1]) & (across > cfg.change_offset))
        if not len(links):
            return None
        i = int(links[0])
        (s_start, s_end), _ = along(path, pts[i : i + 2])
        target = int(lane[i + 1])
    nh = label.points.shape[1] // 2
    mids = (label.points[target, :nh] + label.points[target, nh:]).astype(float) / 2
    occupied = (label.occ[target, :nh] == 0) | (label.occ[target, nh:] == 0)
    s_t, _ = along(path, mids)
    if not np.any(occupied & (s_t >= -cfg.change_gap_behind) & (s_t <= s_end)):
        return None
    return max(0.0, float(s_start))


def crossing_stop(label: DoubleEdgeLabel, path: np.ndarray, cfg: InterpreterConfig) -> float | None:
    """Arc length along the path [m] where the nearest occupied crossing begins, or None.

    A junction (int = 1) lane with no planned section crosses the path where its centre line
    (the sections' midpoints, joined every metre) comes within ``cross_width`` of it; the
    crossing begins at the least arc length of those points. An occupied section of that lane
    up to the crossing's last point is a car on its way across, or in it: Eq. 10 sees it only
    once it covers a planned section, which for a car turning across the path, or along it
    towards the ego (a left turner from the opposite approach), is too late to stop.
    A crossing that begins behind the front bumper is not the car's to wait for: it clears it.
    A lane that ends on the path merges into it and does not cross it: its cars become leaders
    on planned sections, and waiting for a stream of them would hold the car inside a junction,
    where cars crossing behind its front would drive into it.
    """
    nh = label.points.shape[1] // 2
    planned = ((label.plan[:, :nh] == 1) & (label.plan[:, nh:] == 1)).any(axis=1)
    lanes = np.flatnonzero(np.asarray(label.valid, bool) & (label.int == 1) & ~planned)
    best = None
    for i in lanes:
        occupied = np.flatnonzero((label.occ[i, :nh] == 0) | (label.occ[i, nh:] == 0))
        if not len(occupied):
            continue
        mids = (label.points[i, :nh] + label.points[i, nh:]).astype(float) / 2
        cum = geo.cumulative_length(mids)
        if cum[-1] <= 0:
            continue
        u = np.append(np.arange(0.0, cum[-1], cfg.spacing), cum[-1])
        s, lat = along(path, geo.interpolate(mids, u))
        close = lat <= cfg.cross_width
        if not close.any() or close[-1] or occupied[0] > np.interp(u[close].max(), cum, np.arange(nh)):
            continue  # no crossing, a lane merging into the path (its cars become leaders), or the car is across
        start = float(s[close].min())
        if start > cfg.ego_front and (best is None or start < best):
            best = start
    return best
