"""The driving logic shared by the traffic and the expert: follow a lane path, keep gaps, yield.

A driver looks along its own lane path, not only at its current lane (highway-env's
``IDMVehicle`` searches the current lane, so vehicles on merging or crossing
connectors see each other only once they are on the same lane):

- **leaders** are whatever lies on the path ahead within half a lane: vehicles, the ego,
  pedestrians on a crosswalk, the red stop-line wall of a light;
- **junctions** (crossings, T-junctions, roundabouts) are entered by reservation
  (:mod:`php_cli.world.reservations`): a driver waits at the entry until it can reserve
  every conflict zone on its way through, no vehicle with right of way could reach one of
  them first, and the lane past the exit has room for it;
- **yielding** elsewhere (lanes merging into one, such as ramps): a driver without right of
  way waits at the entry while a vehicle heading for the conflict point could get there
  first;
- longitudinal control is IDM (Treiber et al.) against the nearest leader or stop;
  steering is pure pursuit on the path's centre line.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass, field

import numpy as np
import shapely

from php_cli.world import geometry as geo
from php_cli.world.conflicts import ConflictMap
from php_cli.world.reservations import STANDING_SPEED, Reservations
from php_cli.world.town import Town

STEER_MAX = np.pi / 4  # [rad]
ACC_MIN, ACC_MAX = -6.0, 3.0  # [m/s^2]


@dataclass
class DriverParams:
    """IDM and pursuit parameters of one driver."""

    accel: float = 2.0  # IDM maximum acceleration [m/s^2]
    decel: float = 3.0  # IDM comfortable deceleration [m/s^2]
    delta: float = 4.0  # IDM acceleration exponent
    min_gap: float = 3.0  # jam distance, bumper to bumper [m]
    headway: float = 1.4  # time headway [s]
    speed_factor: float = 0.95  # desired speed / speed limit
    lookahead_min: float = 4.5  # pure pursuit look-ahead at standstill [m]
    lookahead_gain: float = 0.55  # look-ahead growth with speed [s]
    yield_gap: float = 2.5  # time margin kept from a vehicle with right of way [s]
    wheelbase: float = 2.8  # [m]
    preview: float = 60.0  # speed limits, junctions and conflict zones are looked for this far ahead [m]
    conflict_horizon: float = 45.0  # merges are looked for on lanes starting within this [m]
    hard_decel: float = 5.0  # braking still done to stop short of a zone rather than go on into it [m/s^2]
    yellow_decel: float = 3.5  # a yellow light is run when stopping for it needs more than this [m/s^2]
    reserve_margin: float = 8.0  # a junction is reserved this far before its comfortable braking point [m]
    room_speed: float = 2.0  # a car past a junction's exit slower than this leaves no room behind it [m/s]
    sibling_reach: float = 60.0  # a car on a lane branching from ours is checked this far along it [m]
    sibling_overlap: float = 2.5  # ... and counts as ahead while its centre is this close to our centre line [m]


def local_coordinates_near(lane, position: np.ndarray, s_hint: float) -> tuple[float, float]:
    """(s, lateral) [m] of ``position`` on ``lane``, searched near ``s_hint`` where the lane supports it."""
    near = getattr(lane, "local_coordinates_near", None)
    return near(position, s_hint) if near is not None else lane.local_coordinates(position)


def _span(cum: list[float], s0: float, s1: float) -> tuple[int, int]:
    """Vertex slice [i0, i1) a path window from ``s0`` to ``s1`` [m] is cut from, given the arc length
    ``cum`` at each vertex: at least the last two vertices."""
    n = len(cum)
    i0 = max(bisect_left(cum, s0) - 1, 0)  # bisect_left: np.searchsorted's default side
    i1 = min(bisect_left(cum, s1) + 1, n)
    return (i0, i1) if i1 - i0 >= 2 else (n - 2, n)


@dataclass
class LanePath:
    """Where a driver is going: the lanes ahead, starting with the one it is on."""

    lanes: list[int]
    s: float = 0.0  # position on ``lanes[0]`` [m]
    _key: tuple = field(default=(), repr=False)
    _poly: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    _starts: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    _cum: np.ndarray | None = field(default=None, repr=False)
    _lists: tuple[list[float], list[float], list[float]] | None = field(default=None, repr=False)

    def polyline(self, town: Town, count: int = 6) -> tuple[np.ndarray, np.ndarray]:
        """Centre polyline of the next ``count`` lanes from the start of ``lanes[0]``, and each lane's start offset [m]."""
        key = tuple(self.lanes[:count])
        if key != self._key:
            pieces, starts, off = [], [], 0.0
            for lid in key:
                rec = town.lane(lid)
                pieces.append(rec.centre if not pieces else rec.centre[1:])
                starts.append(off)
                off += rec.length
            self._poly = np.concatenate(pieces)
            self._starts = np.array(starts)
            self._key = key
            self._cum = None
            self._lists = None
        return self._poly, self._starts

    def _arc(self, town: Town) -> tuple[np.ndarray, np.ndarray, tuple[list[float], list[float], list[float]]]:
        """The polyline, its arc length at each vertex [m], and both as plain lists (cum, x, y), all kept
        as long as the polyline itself."""
        poly, _ = self.polyline(town)
        if self._cum is None or len(self._cum) != len(poly):
            self._cum = geo.cumulative_length(poly)
            self._lists = None
        if self._lists is None:
            self._lists = (self._cum.tolist(), poly[:, 0].tolist(), poly[:, 1].tolist())
        return poly, self._cum, self._lists

    def point_at(self, town: Town, s: float) -> tuple[float, float]:
        """Point (x, y) [m] of the path's centre line at ``s`` [m] (measured like ``self.s``), clamped
        to the ends: ``np.interp`` on the vertices, as plain floats."""
        return geo.interp_xy(*self._arc(town)[2], s)

    def window(self, town: Town, s0: float, s1: float) -> tuple[np.ndarray, np.ndarray]:
        """The path's centre polyline between ``s0`` and ``s1`` [m] (measured like ``s``), starting at ``s0``."""
        poly, cum, lists = self._arc(town)
        i0, i1 = _span(lists[0], s0, s1)
        pts = poly[i0:i1]
        # geo.interpolate(poly, [max(s0, 0.0)]), on the kept arc lengths.
        head = np.array([geo.interp_xy(*lists, min(max(s0, 0.0), lists[0][-1]))])
        rest = pts[cum[i0 : i0 + len(pts)] > s0]
        out = np.concatenate([head, rest]) if len(rest) else np.concatenate([head, poly[-1:]])
        return out, cum

    def window_bounds(self, town: Town, s0: float, s1: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Corners (min x, min y) and (max x, max y) [m] of a box holding :meth:`window` (s0, s1),
        without building it: the box of the vertices the window is cut from."""
        _, _, lists = self._arc(town)
        i0, i1 = _span(lists[0], s0, s1)
        xs, ys = lists[1][i0:i1], lists[2][i0:i1]
        return (min(xs), min(ys)), (max(xs), max(ys))

    def update(self, town: Town, position: np.ndarray) -> None:
        """Project the position on the current lane and step onto the next lanes as they end."""
        rec = town.lane(self.lanes[0])
        s = local_coordinates_near(rec.lane, position, self.s)[0]
        while s > rec.length and len(self.lanes) > 1:
            s -= rec.length
            self.lanes.pop(0)
            rec = town.lane(self.lanes[0])
            s = rec.lane.local_coordinates(position)[0]
        self.s = float(s)

    def ahead(self, town: Town, horizon: float) -> list[tuple[int, float]]:
        """(lane, metres from the driver to that lane's start) for lanes starting within ``horizon``."""
        out = []
        off = -self.s
        lengths = town.network.lengths
        for lid in self.lanes:
            if off > horizon:
                break
            out.append((lid, off))
            off += lengths[lid]
        return out

    def remaining(self, town: Town) -> float:
        lengths = town.network.lengths
        return sum(lengths[lid] for lid in self.lanes) - self.s


@dataclass
class Occupancy:
    """Who is where at the start of a step, indexed for the leader search.

    ``on_lane[lane]``: (s [m], half length [m], speed [m/s], vehicle) of every vehicle
    whose path is on ``lane``; ``wall[lane]``: ``"red"``/``"yellow"`` for lanes that end
    at a closed stop line; walkers as points.
    """

    town: Town
    on_lane: dict[int, list[tuple[float, float, float, object]]]
    wall: dict[int, str]
    walker_xy: np.ndarray  # (W, 2) [m]
    vehicles: list  # every vehicle, for lane-change gap checks
    reservations: Reservations  # the episode's junction reservations (live, not a snapshot)
    _held: dict[int, bool] | None = None
    _walker_list: list[list[float]] | None = None

    def walker_points(self) -> list[list[float]]:
        """``walker_xy`` as plain [x, y] lists (memoised): a handful of walkers is cheaper to scan
        in Python than through numpy calls."""
        if self._walker_list is None:
            self._walker_list = self.walker_xy.tolist()
        return self._walker_list

    def siblings(self, lane: int) -> list[int]:
        """Lanes branching from the same predecessors as ``lane`` (they overlap at their start)."""
        return list(lane_and_siblings(self.town)[lane][1:])


def _siblings(town: Town, lane: int) -> list[int]:
    """Lanes branching from the same predecessors as ``lane``, predecessor by predecessor."""
    out = []
    for p in town.lane(lane).predecessors:
        out += [s for s in town.lane(p).successors if s != lane]
    return out


def lane_and_siblings(town: Town) -> list[tuple[int, ...]]:
    """Per lane id: the lane itself, then its siblings (:meth:`Occupancy.siblings`), the lanes a
    leader search looks at for it.

    Built once per town and kept on it, as :func:`~php_cli.world.conflicts.conflicts_of` keeps
    the conflict map: a town's lanes and links never change.
    """
    table = getattr(town, "_lane_and_siblings", None)
    if table is None:
        table = [(rec.id, *_siblings(town, rec.id)) for rec in town.lanes]
        town._lane_and_siblings = table
    return table


def idm(v: float, v0: float, gap: float, dv: float, p: DriverParams) -> float:
    """IDM acceleration [m/s^2] at speed ``v`` toward desired ``v0``, ``gap`` [m] to a leader closing at ``dv``."""
    free = 1.0 - (max(v, 0.0) / max(v0, 0.1)) ** p.delta
    if gap == math.inf:
        return p.accel * free
    s_star = p.min_gap + max(0.0, v * p.headway + v * dv / (2.0 * math.sqrt(p.accel * p.decel)))
    return p.accel * (free - (s_star / max(gap, 0.1)) ** 2)


def _requests(obj, lane: int) -> bool:
    """Whether ``obj`` is signalling a lane change into ``lane``."""
    request = getattr(getattr(obj, "expert", None), "merge_request", None)
    return request is not None and request[0] == lane


def arrival_time(distance: float, v: float, accel: float) -> float:
    """Seconds to cover ``distance`` [m] from speed ``v`` [m/s] accelerating at ``accel`` [m/s^2]."""
    if distance <= 0:
        return 0.0
    return (-v + math.sqrt(v * v + 2.0 * accel * distance)) / accel


def pursuit(
    position: np.ndarray, heading: float, speed: float, target_at, s: float, p: DriverParams, length: float
) -> float:
    """Pure-pursuit steering angle [rad] toward the path point one look-ahead away.

    highway-env's bicycle model turns at ``v sin(beta) / (length / 2)`` with
    ``beta = atan(tan(delta) / 2)``, i.e. an effective wheelbase of ``length``.
    """
    ld = p.lookahead_min + p.lookahead_gain * speed
    tx, ty = target_at(s + ld)
    dx, dy = float(tx - position[0]), float(ty - position[1])
    lateral = -math.sin(heading) * dx + math.cos(heading) * dy  # target in the vehicle frame, left positive
    dist2 = max(dx * dx + dy * dy, 1e-6)
    curvature = 2.0 * lateral / dist2
    return min(max(math.atan(curvature * length), -STEER_MAX), STEER_MAX)


class Driver:
    """Computes (steering, acceleration) for one vehicle following a :class:`LanePath`."""

    def __init__(self, town: Town, conflicts: ConflictMap, params: DriverParams) -> None:
        self.town = town
        self.conflicts = conflicts
        self.p = params

    def desired_speed(self, ahead: list[tuple[int, float]]) -> float:
        """Speed limit ahead, previewed so the driver slows before a slower lane."""
        p = self.p
        best = math.inf
        limits = self.town.network.limits
        for lid, off in ahead:
            if off > p.preview:
                break
            lim = limits[lid] * p.speed_factor
            best = min(best, lim if off <= 0 else math.sqrt(lim * lim + 1.2 * p.decel * off))
        return best

    def leader_gap(
        self, me, path: LanePath, occ: Occupancy, horizon: float, ahead: list[tuple[int, float]] | None = None
    ) -> tuple[float, float]:
        """Gap [m] (bumper to bumper) and closing speed [m/s] to the nearest thing on the path ahead.

        Vehicles are found by lane (cars on the path's lanes, and on connectors that branch
        off a path lane's predecessor while they are still at their start); walkers by
        geometry against the path; red and yellow stop lines by the lanes they close.
        """
        v = max(me.speed, 0.0)
        best_gap, best_dv = np.inf, 0.0
        town = self.town
        scan = lane_and_siblings(town)
        for lid, off in ahead if ahead is not None else path.ahead(town, horizon):
            if off > horizon:
                break
            for lane in scan[lid]:
                for s_j, hl_j, v_j, obj in occ.on_lane.get(lane, ()):
                    if obj is me:
                        continue
                    if lane != lid:
                        # A lane branching from ours (a ramp's diverge, a junction's turn
                        # connectors) starts on top of it: its cars are in our way until
                        # they are beside our lane, however gently it bends away.
                        if not 0.0 <= s_j <= min(self.p.sibling_reach, town.network.lengths[lid]):
                            continue
                        s_j, lat = local_coordinates_near(town.lane(lid).lane, obj.position, s_j)
                        if abs(lat) > self.p.sibling_overlap:
                            continue
                    gap = off + s_j - hl_j - me.LENGTH / 2
                    if off + s_j <= 0.0 or gap >= best_gap:
                        continue
                    if gap < 2.0 and _requests(obj, lane):
                        continue  # a car asking to merge right beside us: let it sort itself out
                    best_gap, best_dv = gap, v - v_j
            # Past a merge point, cars on the merging lane are in this lane too.
            for c in self.conflicts.merging.get(lid, ()):
                for s_j, hl_j, v_j, obj in occ.on_lane.get(c.other, ()):
                    if obj is me or s_j < c.other_s - hl_j:
                        continue
                    ahead_m = off + c.s + (s_j - c.other_s)
                    gap = ahead_m - hl_j - me.LENGTH / 2
                    if ahead_m > 0.0 and gap < best_gap:
                        best_gap, best_dv = gap, v - v_j
            state = occ.wall.get(lid)
            if state is not None:
                gap = off + town.network.lengths[lid] - me.LENGTH / 2 - 0.5
                if gap > -1.0:
                    if not (state == "yellow" and self.runs_yellow(v, gap)) and gap < best_gap:
                        best_gap, best_dv = max(gap, 0.05), v
        if len(occ.walker_xy):
            gap = self._walker_gap(me, path, occ, horizon)
            if gap < best_gap:
                best_gap, best_dv = gap, v
        return best_gap, best_dv

    def _walker_gap(self, me, path: LanePath, occ: Occupancy, horizon: float) -> float:
        """Gap [m] to the nearest walker on the path ahead (within its width plus a metre), inf if none.

        Walkers are sifted in plain Python first, by distance to the car and then by a box that
        holds the path's window grown by that reach; only those left are projected (most walkers
        are on the sidewalks, and a step has a handful).
        """
        x0, y0 = float(me.position[0]), float(me.position[1])
        limit = horizon + 5.0
        pts = occ.walker_points()
        near = [k for k, (x, y) in enumerate(pts) if math.sqrt((x - x0) * (x - x0) + (y - y0) * (y - y0)) < limit]
        if not near:
            return np.inf
        reach = me.WIDTH / 2 + 1.0
        # |lateral| is the distance to the window's polyline: a walker outside the box cannot be in the way.
        (lx, ly), (hx, hy) = path.window_bounds(self.town, path.s - 2.0, path.s + horizon)
        keep = [k for k in near if lx - reach <= pts[k][0] <= hx + reach and ly - reach <= pts[k][1] <= hy + reach]
        if not keep:
            return np.inf
        poly, cum = path.window(self.town, path.s - 2.0, path.s + horizon)
        if len(poly) < 2:
            return np.inf
        s_c, lat = geo.project(poly, occ.walker_xy[keep])
        hit = (np.abs(lat) < reach) & (s_c > 2.0 + me.LENGTH / 2)
        if not hit.any():
            return np.inf
        return float(s_c[hit].min() - 2.0 - me.LENGTH / 2 - 1.0)

    def yield_gap(
        self,
        me,
        path: LanePath,
        claims: dict[int, list[tuple[object, float, float]]],
        ahead: list[tuple[int, float]],
        occ: Occupancy,
        passage: tuple[tuple[int, ...], float] | None = None,
    ) -> tuple[float, float]:
        """Where the driver must wait for conflicting vehicles outside the reservations: (yield
        stop, block stop), metres from the driver's centre to the stop point, inf where nothing
        applies.

        ``claims[lane]`` lists (vehicle, metres from it to the lane's start, its speed) for
        every vehicle whose path runs through ``lane``; ``passage`` is :meth:`next_passage`'s.
        Two rules:

        - **block**, whatever the priorities: never drive into a conflict point that a vehicle
          already on the other lane will not have cleared by the time this one gets there;
        - **yield**, without right of way: wait at the entry of the conflicting lane (or before
          the conflict point if already on it) while a vehicle could reach the conflict point
          before this one has cleared it, plus ``yield_gap`` s.

        Inside a reserved junction only the block rule applies, and only to bodies that hold no
        reservation (a car that entered without one, an ego driven by an agent); before one,
        :meth:`junction_stop` decides. A driver that finds itself inside one without a
        reservation falls back on both rules.
        """
        p = self.p
        v = max(me.speed, 0.0)
        yield_at = block_at = math.inf
        by_lane = self.conflicts.by_lane
        res = occ.reservations
        held_lanes = res.held_lanes(me)
        unreserved_inside = set(passage[0]) if passage is not None and passage[1] - me.LENGTH / 2 < 0.0 else set()
        held = self._held(occ)
        for k, (lid, off) in enumerate(ahead):
            if off > p.conflict_horizon:
                break
            for c in by_lane.get(lid, ()):
                bodies_only = False
                if res.is_reserved(c):
                    if lid in held_lanes:
                        bodies_only = True
                    elif lid not in unreserved_inside:
                        continue  # ahead of the junction's entry: junction_stop decides
                d_me = off + c.s  # metres to where the conflict zone starts
                if off + c.s_exit < 0.0 or d_me > p.preview:
                    continue  # through the zone already, or far away
                if d_me < 0.0:
                    continue  # inside the zone: clear it
                must = self.conflicts.must_yield(lid, c.other)
                t_me = arrival_time(off + c.s_exit + me.LENGTH / 2 + 1.0, v, 1.2)
                hold = d_me - me.LENGTH / 2 - 1.0  # stop point short of the zone
                for veh, d_lane, vj in claims.get(c.other, ()):
                    if veh is me:
                        continue
                    d_j = d_lane + c.other_s  # metres from j to its zone entry
                    if d_lane + c.other_exit < -(veh.LENGTH / 2 + 0.5):
                        continue  # j has cleared the zone
                    if d_j < veh.LENGTH / 2 + 0.5:
                        if bodies_only and res.holds_pair(veh, (c.other, lid)):
                            continue
                        # j's body is in the zone; a stopped j beside our way does not count.
                        if vj < 0.3 and not self._in_corridor(me, path, veh, off + c.s_exit + me.LENGTH):
                            continue
                        block_at = min(block_at, hold)
                        continue
                    if bodies_only:
                        continue
                    if d_lane <= 0.0 and not must and vj > 0.5:
                        # j is on its lane heading for the zone and should give way: can it still stop?
                        if d_j - veh.LENGTH / 2 - 1.0 > self.braking_distance(vj):
                            continue
                        if arrival_time(d_j - veh.LENGTH / 2, vj, 1.5) < t_me + 1.0:
                            block_at = min(block_at, hold)
                        continue
                    # On the conflicting lane and moving, a yielding driver commits once it could no
                    # longer stop short of the zone (the same test the other driver makes).
                    committed = k == 0 and v > 1.0 and hold <= self.braking_distance(v)
                    if not must or committed:
                        continue
                    if vj < 0.3 and d_j > 8.0:
                        continue  # j is standing well back
                    if held.get(c.other):
                        continue  # j must first stop at a red light
                    t_j = max(arrival_time(d_j, vj, 1.5), 0.0)
                    if t_j < t_me + p.yield_gap:
                        if k > 0 and off - 1.0 <= hold:
                            yield_at = min(yield_at, off - 1.0)
                        else:  # the zone starts on this lane (or right at its start): hold short of it
                            block_at = min(block_at, hold)
        return yield_at, block_at

    def braking_distance(self, v: float) -> float:
        """Metres to stop from ``v`` [m/s] braking at ``hard_decel``."""
        return v * v / (2.0 * self.p.hard_decel)

    def runs_yellow(self, v: float, gap: float) -> bool:
        """Whether a driver at ``v`` [m/s], ``gap`` [m] short of a yellow light goes on: stopping would
        need more than ``yellow_decel``."""
        return gap < v * v / (2.0 * self.p.yellow_decel) + 1.0

    # -- junctions -------------------------------------------------------------------
    def next_passage(self, me, path: LanePath, occ: Occupancy) -> tuple[tuple[int, ...], float] | None:
        """The next junction passage on the path that this driver holds no reservation for: its lanes
        and the metres from the driver's centre to its entry (negative once past it), or None
        within ``preview`` m."""
        res = occ.reservations
        held = res.held_lanes(me)
        lengths = self.town.network.lengths
        off = -path.s
        for i, lid in enumerate(path.lanes):
            if off > self.p.preview:
                break
            if res.reserved[lid] and lid not in held:
                return res.passage(path.lanes, i), off
            off += lengths[lid]
        return None

    def junction_stop(
        self, me, path: LanePath, occ: Occupancy, claims, passage: tuple[tuple[int, ...], float] | None
    ) -> float:
        """Metres from the driver's centre to where it must stop short of the next junction, inf if
        it may go on. Close to the entry (within its comfortable braking distance plus
        ``reserve_margin``) the driver reserves the passage when :meth:`may_enter` allows; until
        then it stops at the entry, where a red light would stop it."""
        if passage is None:
            return math.inf
        lanes, entry = passage
        p = self.p
        v = max(me.speed, 0.0)
        front = entry - me.LENGTH / 2  # front bumper to the entry [m]
        if front > v * v / (2.0 * p.decel) + p.reserve_margin:
            return math.inf
        if self.may_enter(me, path, occ, claims, lanes, entry):
            occ.reservations.reserve(me, lanes)
            return math.inf
        if front < 0.0:
            return math.inf  # in already without a reservation: clear it (yield_gap's rules apply)
        occ.reservations.waiting.setdefault(me, occ.reservations.t)
        return entry - 0.5

    def may_enter(
        self,
        me,
        path: LanePath,
        occ: Occupancy,
        claims,
        lanes: tuple[int, ...],
        entry: float,
        beside: int | None = None,
    ) -> bool:
        """Whether the driver may reserve the passage ``lanes`` whose entry is ``entry`` m ahead: the
        light before it lets it go, nobody holds a zone on its way, the lane past the exit has room
        for it, no vehicle with right of way (or already inside without a reservation) could reach
        one of its zones before it has cleared it, plus ``yield_gap`` s, and no driver waiting at a
        neighbouring entry has its turn first (:meth:`_goes_first`).

        With ``beside`` (a junction lane), whether it could go but for the traffic of ``beside``
        and the turn order: the vehicles that drive ``beside`` (their holds included) are left
        out, and so are the turn order's waits (see :meth:`_free_but_for`)."""
        p = self.p
        res = occ.reservations
        v = max(me.speed, 0.0)
        lengths = self.town.network.lengths
        k = path.lanes.index(lanes[0])
        state = occ.wall.get(path.lanes[k - 1]) if k > 0 else None
        if state == "red" or (state == "yellow" and not self.runs_yellow(v, entry - me.LENGTH / 2 - 0.5)):
            return False
        if res.blocker(me, lanes, beside) is not None:
            return False
        if not self._room_after(me, path, occ, k, k + len(lanes), entry):
            return False
        held = self._held(occ)
        off = entry
        for a in lanes:
            for c in res.zones.get(a, ()):
                separated = (a, c.other) in res.separated
                must = not separated and self.conflicts.must_yield(a, c.other)
                t_me = arrival_time(off + c.s_exit + me.LENGTH / 2 + 1.0, v, 1.2)
                for veh, d_lane, vj in claims.get(c.other, ()):
                    if veh is me or res.holds_pair(veh, (c.other, a)):
                        continue  # holders: see blocker
                    if beside is not None and beside in veh.path.lanes[: veh.path.lanes.index(c.other) + 1]:
                        continue  # it drives the lane beside before this one
                    if d_lane + c.other_exit < -(veh.LENGTH / 2 + 0.5):
                        continue  # it has cleared the zone
                    inside = d_lane <= 0.0  # on the other lane already, without a reservation
                    if inside and d_lane + c.other_s < veh.LENGTH / 2 + 0.5:
                        return False  # its body is in the zone
                    turn = beside is None and a == lanes[0] and vj < STANDING_SPEED
                    if turn and not separated and not held.get(c.other):
                        if entry - me.LENGTH / 2 > 0.0 and self._waits_at_entry(veh, c.other, d_lane, res):
                            if self._goes_first(veh, c.other, me, a, res):
                                if self._free_but_for(veh, c.other, d_lane, a, occ, claims):
                                    return False  # it waits at the entry beside ours and its turn comes first
                    if vj < STANDING_SPEED or not (must or inside) or (not inside and held.get(c.other)):
                        continue  # standing (it must reserve first), giving way, or stopping at a red light
                    if arrival_time(d_lane + c.other_s, vj, 1.5) < t_me + p.yield_gap:
                        if not self._queued(veh, c.other, occ):
                            return False
            off += lengths[a]
        return True

    def _queued(self, veh, lane: int, occ: Occupancy) -> bool:
        """Whether a vehicle stands ahead of ``veh`` on its path short of ``lane``: then ``veh`` cannot
        reach ``lane`` before that one has moved, and that one must reserve first. Giving way to such a
        follower closed a cycle with the turn order: we waited for it, it for the driver ahead of it,
        and that driver for us (routes tjunctions 500011, mixed 300004 of the expert benchmark)."""
        lanes = veh.path.lanes
        if lane not in lanes:
            return False
        for i, lid in enumerate(lanes[: lanes.index(lane)]):
            for s_j, _hl, v_j, obj in occ.on_lane.get(lid, ()):
                if obj is not veh and v_j < STANDING_SPEED and (i > 0 or s_j > veh.path.s):
                    return True
        return False

    def _free_but_for(self, veh, lane: int, entry: float, mine: int, occ: Occupancy, claims) -> bool:
        """Whether ``veh``, waiting ``entry`` m short of the start of ``lane``, could reserve its
        passage were it not for the traffic of our lane ``mine`` (us, the cars ahead of us and the
        holds they made, the cars behind us) and the turn order, judged by its own driver. Only
        then does its turn count: a claim kept while it stood refused by something else (a holder
        or a car with right of way on another lane, a red light, no room past its exit) let the
        minor road wait for each left turn of the major road that was itself waiting for oncoming
        cars, its gaps taken one by one (route tjunctions 300004 of the expert benchmark, 'blocked'
        at the left turn out of the minor arm). So a turn-order wait always points at a driver
        whose only obstacles are of our own lane, which move on or wait for us to stop (then they
        stand, and standing cars are not given way to), or are turn-order waits themselves, which
        form no cycle (:meth:`_goes_first`)."""
        driver = getattr(veh, "driver", None) or getattr(getattr(veh, "expert", None), "driver", self)
        passage = occ.reservations.passage(veh.path.lanes, veh.path.lanes.index(lane))
        return driver.may_enter(veh, veh.path, occ, claims, passage, entry, beside=mine)

    def _waits_at_entry(self, veh, lane: int, d_lane: float, res: Reservations) -> bool:
        """Whether ``veh``, ``d_lane`` m from the start of ``lane``, waits before a junction whose
        passage on its path starts with ``lane``: its front short of the entry, within ``reserve_margin``."""
        if not 0.0 < d_lane - veh.LENGTH / 2 <= self.p.reserve_margin:
            return False
        lanes = veh.path.lanes
        k = lanes.index(lane) if lane in lanes else 0
        return k > 0 and not res.reserved[lanes[k - 1]]

    def _goes_first(self, veh, lane: int, me, mine: int, res: Reservations) -> bool:
        """Turn order of two drivers waiting at entries whose first junction lanes (``lane``, ``mine``)
        conflict: right of way (road priority, then straight before turning) first; between lanes
        equal in both, whoever was refused entry first, then the lane-id rule of ``must_yield``.
        A strict order over (lane, waiting since), so these waits form no cycle among themselves; every
        other wait of :meth:`may_enter` is for a car that moves on (a holder, one inside, one with right
        of way that is not queued behind a standing car: see :meth:`_queued`), and the turn counts only
        while the driver who has it could go but for us (:meth:`_free_but_for`)."""
        ra, rb = self.town.lane(mine), self.town.lane(lane)
        turning = self.conflicts.turning
        if ra.priority != rb.priority or bool(turning[mine]) != bool(turning[lane]):
            return self.conflicts.must_yield(mine, lane)
        t_veh, t_me = res.waiting.get(veh, res.t), res.waiting.get(me, res.t)
        if t_veh != t_me:
            return t_veh < t_me
        return self.conflicts.must_yield(mine, lane)

    def _room_after(self, me, path: LanePath, occ: Occupancy, k0: int, k1: int, entry: float) -> bool:
        """Whether nothing slower than ``room_speed`` stands on the path between the passage's
        entry (``path.lanes[k0]``, ``entry`` m ahead) and one car length plus the jam gap past its
        exit (the start of ``path.lanes[k1]``)."""
        lengths = self.town.network.lengths
        exit_at = entry + sum(lengths[lid] for lid in path.lanes[k0:k1])
        need = exit_at + me.LENGTH + self.p.min_gap + 0.5
        off = entry
        for lid in path.lanes[k0:]:
            if off > need:
                break
            for s_j, hl_j, v_j, obj in occ.on_lane.get(lid, ()):
                if obj is not me and off + s_j > 0.0 and off + s_j - hl_j < need and v_j < self.p.room_speed:
                    return False
            off += lengths[lid]
        return True

    def _in_corridor(self, me, path: LanePath, other, length: float) -> bool:
        """Whether ``other``'s footprint overlaps the strip our body sweeps over the next ``length`` m."""
        poly, _ = path.window(self.town, path.s, path.s + length)
        strip = shapely.LineString(poly).buffer(me.WIDTH / 2 + 0.3, cap_style="flat")
        return bool(strip.intersects(shapely.Polygon(geo.footprint(other))))

    def _held(self, occ: Occupancy) -> dict[int, bool]:
        """Lanes entered only through a red stop line right now (memoised per step)."""
        if occ._held is None:
            records = self.town.network.records
            occ._held = {
                succ: True for lane, state in occ.wall.items() if state == "red" for succ in records[lane].successors
            }
        return occ._held

    def controls(self, me, path: LanePath, occ: Occupancy, claims, extra_stop: float = np.inf) -> tuple[float, float]:
        """(steering [rad], acceleration [m/s^2]) for this step."""
        p = self.p
        v = max(me.speed, 0.0)
        steer = pursuit(me.position, me.heading, v, lambda x: path.point_at(self.town, x), path.s, p, me.LENGTH)
        horizon = max(40.0, 4.0 * v + 15.0)
        ahead = path.ahead(self.town, max(horizon, p.preview))
        v0 = self.desired_speed(ahead)
        gap, dv = self.leader_gap(me, path, occ, horizon, ahead)
        acc = idm(v, v0, gap, dv, p)
        passage = self.next_passage(me, path, occ)
        yield_at, block_at = self.yield_gap(me, path, claims, ahead, occ, passage)
        if yield_at < math.inf:
            gap_stop = yield_at - me.LENGTH / 2
            # Past the point or too late to stop comfortably: commit rather than stop in the junction.
            if gap_stop >= 0.0 and (gap_stop > self.braking_distance(v) - 0.5 or v < 1.0):
                acc = min(acc, idm(v, v0, max(gap_stop, 0.1), v, p))
        block_at = min(block_at, self.junction_stop(me, path, occ, claims, passage), extra_stop)
        if block_at < math.inf:
            acc = min(acc, idm(v, v0, max(block_at - me.LENGTH / 2, 0.1), v, p))
        # Every lane of the path within the horizon: the path ends that far ahead. None within it (a
        # driver far behind its path's start, as an agent-driven ego can be): nothing ends.
        remaining = math.inf
        if ahead and len(ahead) == len(path.lanes):
            last, off = ahead[-1]
            remaining = off + self.town.network.lengths[last]
        if remaining < max(40.0, v * v / 4.0 + 20.0):
            acc = min(acc, idm(v, v0, max(remaining - me.LENGTH / 2, 0.1), v, p))
        return steer, min(max(acc, ACC_MIN), ACC_MAX)
