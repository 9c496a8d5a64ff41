"""Town construction: roads with lanes both ways, junction connectors, lights, crosswalks.

Towns are built from highway-env lane classes (``StraightLane`` for straight pieces,
:class:`~php_cli.world.lanes.PolylineLane` for curves and connectors) by this
builder, which also keeps the project's lane records (stable id, ``junction``,
``speed_limit``, neighbours, successors).

Conventions: world frame x east / y north, counter-clockwise headings; right-hand
traffic, so a two-way road's forward lanes lie right of its reference line and the
opposite lanes left of it. A road's lanes are listed rightmost first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from highway_env.road.lane import AbstractLane, LineType, StraightLane

from php_cli.world import geometry as geo
from php_cli.world.lanes import URBAN_SPEED, LaneRecord, PolylineLane, make_record
from php_cli.world.network import TownNetwork
from php_cli.world.town import Crosswalk, Junction, SignalHead, SignalPlan, Town

LANE_WIDTH = 3.5  # [m]
LATERAL_ACCEL = 2.0  # comfortable lateral acceleration that sets curve speed limits [m/s^2]


@dataclass
class RoadHandle:
    """The lanes one :meth:`TownBuilder.road` call made (ids, rightmost first)."""

    fwd: list[int]
    back: list[int]


def arc(center: np.ndarray, radius: float, start: float, end: float, step: float = 1.0) -> np.ndarray:
    """Points of a circular arc from angle ``start`` to ``end`` [rad] (either sense)."""
    n = max(3, int(np.ceil(abs(end - start) * radius / step)) + 1)
    a = np.linspace(start, end, n)
    return np.asarray(center, float) + radius * np.stack([np.cos(a), np.sin(a)], axis=-1)


def curve_speed(points: np.ndarray, cap: float) -> float:
    """Speed limit [m/s] for a polyline from its tightest curvature, at most ``cap``."""
    if len(points) < 3:
        return cap
    h = np.unwrap(geo.headings(points))
    ds = np.maximum(np.linalg.norm(np.gradient(points, axis=0), axis=1), 1e-6)
    k = np.max(np.abs(np.gradient(h) / ds))
    if k < 1e-4:
        return cap
    return float(min(cap, max(4.0, np.sqrt(LATERAL_ACCEL / k))))


class TownBuilder:
    def __init__(self, name: str, split: str = "train", description: str = "") -> None:
        self.name = name
        self.split = split
        self.description = description
        self.records: list[LaneRecord] = []
        self.junctions: list[Junction] = []
        self.heads: list[SignalHead] = []
        self.plans: dict[int, SignalPlan] = {}
        self.crosswalks: list[Crosswalk] = []
        self.two_way = 0
        self._road_count: dict[tuple[str, str], int] = {}

    # -- lanes -------------------------------------------------------------------
    def _add_lane(self, key: tuple[str, str], lane: AbstractLane, junction: bool, priority: int = 0) -> int:
        k = self._road_count.get(key, 0)
        self._road_count[key] = k + 1
        rec = make_record(len(self.records), (key[0], key[1], k), lane, junction, tuple(lane.line_types), priority)
        self.records.append(rec)
        return rec.id

    def _make_lane(self, points: np.ndarray, width: float, line_types, speed: float, priority: int) -> AbstractLane:
        if len(points) == 2:
            return StraightLane(
                points[0], points[1], width=width, line_types=line_types, speed_limit=speed, priority=priority
            )
        return PolylineLane(points, width=width, line_types=line_types, speed_limit=speed, priority=priority)

    def road(
        self,
        a: str,
        b: str,
        ref: np.ndarray,
        lanes: int = 1,
        back: int = 0,
        speed_limit: float = URBAN_SPEED,
        width: float = LANE_WIDTH,
        priority: int = 0,
        junction: Junction | None = None,
    ) -> RoadHandle:
        """A road from node ``a`` to ``b`` along the reference polyline ``ref``.

        ``lanes`` forward lanes and ``back`` opposite lanes; with ``back > 0`` the
        reference is the centre line between the two directions, otherwise the middle
        of the road. Curved references get a curvature speed limit.
        """
        ref = np.asarray(ref, dtype=float)
        if back:
            self.two_way += 1
        fwd_offsets = (
            [-(lanes - i - 0.5) * width for i in range(lanes)]
            if back
            else [(i - (lanes - 1) / 2) * width for i in range(lanes)]
        )
        handle = RoadHandle([], [])
        in_junction = junction is not None and junction.kind != "merge"
        for i, off in enumerate(fwd_offsets):
            right = LineType.CONTINUOUS_LINE if i == 0 else LineType.STRIPED
            left = LineType.CONTINUOUS_LINE if i == lanes - 1 else LineType.NONE
            if in_junction:
                right = left = LineType.NONE
            pts = ref if off == 0 else (ref + off * _normal(ref) if len(ref) == 2 else geo.offset_polyline(ref, off))
            speed = curve_speed(pts, speed_limit)
            lane = self._make_lane(pts, width, (right, left), speed, priority)
            handle.fwd.append(self._add_lane((a, b), lane, in_junction, priority))
        rev = ref[::-1]
        for j in range(back):
            off = -(back - j - 0.5) * width
            right = LineType.CONTINUOUS_LINE if j == 0 else LineType.STRIPED
            if in_junction:
                right = LineType.NONE
            pts = rev + off * _normal(rev) if len(rev) == 2 else geo.offset_polyline(rev, off)
            speed = curve_speed(pts, speed_limit)
            lane = self._make_lane(pts, width, (right, LineType.NONE), speed, priority)
            handle.back.append(self._add_lane((b, a), lane, in_junction, priority))
        for ids in (handle.fwd, handle.back):
            for i in range(len(ids) - 1):
                self.records[ids[i]].left_neighbour = ids[i + 1]
                self.records[ids[i + 1]].right_neighbour = ids[i]
        if junction is not None:
            for lid in handle.fwd + handle.back:
                self.records[lid].junction_id = junction.id
                junction.connectors.append(lid)
        return handle

    def link(self, from_id: int, to_id: int) -> None:
        """Declare ``to_id`` a successor of ``from_id`` (their ends must meet)."""
        gap = np.linalg.norm(self.records[from_id].centre[-1] - self.records[to_id].centre[0])
        assert gap < 0.6, f"{self.name}: lanes {from_id}->{to_id} do not meet ({gap:.2f} m)"
        if to_id not in self.records[from_id].successors:
            self.records[from_id].successors.append(to_id)
            self.records[to_id].predecessors.append(from_id)

    def link_roads(self, a: list[int], b: list[int]) -> None:
        """Link two consecutive roads lane by lane (rightmost to rightmost)."""
        for x, y in zip(a, b, strict=False):
            self.link(x, y)

    def connect(
        self,
        from_id: int,
        to_id: int,
        junction: Junction | None,
        priority: int = 0,
        speed_limit: float | None = None,
    ) -> int:
        """A connector lane from the end of one lane to the start of another.

        A Hermite curve tangent to both lanes; inside ``junction`` it has no markings
        and ``junction`` = True (except for ramp merges).
        """
        src, dst = self.records[from_id], self.records[to_id]
        p0, p1 = src.centre[-1], dst.centre[0]
        h0 = src.lane.heading_at(src.length)
        h1 = dst.lane.heading_at(0.0)
        pts = geo.hermite(p0, h0, p1, h1, step=1.0)
        cap = speed_limit if speed_limit is not None else min(src.speed_limit, dst.speed_limit)
        in_junction = junction is not None and junction.kind != "merge"
        lane = PolylineLane(
            pts,
            width=src.width,
            line_types=(LineType.NONE, LineType.NONE),
            speed_limit=curve_speed(pts, cap),
            priority=priority,
        )
        cid = self._add_lane((f"c{from_id}", f"c{to_id}"), lane, in_junction, priority)
        self.link(from_id, cid)
        self.link(cid, to_id)
        if junction is not None:
            self.records[cid].junction_id = junction.id
            junction.connectors.append(cid)
            if from_id not in junction.approaches:
                junction.approaches.append(from_id)
        return cid

    # -- junction furniture -------------------------------------------------------
    def junction(self, kind: str, centre: np.ndarray, radius: float) -> Junction:
        assert kind in ("signalised", "priority", "roundabout", "merge"), kind
        j = Junction(len(self.junctions), kind, np.asarray(centre, float), float(radius))
        self.junctions.append(j)
        return j

    def signal(self, junction: Junction, lanes: list[int], group: int) -> SignalHead:
        """A light at the common stop line where ``lanes`` end (one approach)."""
        ends = np.array([self.records[i].centre[-1] for i in lanes])
        rec = self.records[lanes[0]]
        head = SignalHead(
            id=len(self.heads),
            junction=junction.id,
            lanes=list(lanes),
            position=ends.mean(axis=0),
            heading=float(rec.lane.heading_at(rec.length)),
            width=float(sum(self.records[i].width for i in lanes)),
            group=group,
        )
        for i in lanes:
            self.records[i].signal = head.id
            if i not in junction.approaches:
                junction.approaches.append(i)
        self.heads.append(head)
        return head

    def plan(self, junction: Junction, groups: int, **timing: float) -> SignalPlan:
        p = SignalPlan(junction=junction.id, groups=groups, **timing)
        self.plans[junction.id] = p
        return p

    def crosswalk(
        self,
        junction: Junction,
        start: np.ndarray,
        end: np.ndarray,
        lanes: list[int],
        group: int | None,
        width: float = 3.0,
    ) -> Crosswalk:
        cw = Crosswalk(
            len(self.crosswalks),
            junction.id,
            np.asarray(start, float),
            np.asarray(end, float),
            width,
            list(lanes),
            group,
        )
        self.crosswalks.append(cw)
        return cw

    def build(self, route_length: tuple[float, float], traffic_density: float | None = None) -> Town:
        for rec in self.records:
            if rec.junction_id is not None and self.junctions[rec.junction_id].kind == "roundabout":
                rec.roundabout = True
        town = Town(
            name=self.name,
            split=self.split,
            network=TownNetwork(self.records),
            junctions=self.junctions,
            signal_heads=self.heads,
            signal_plans=self.plans,
            crosswalks=self.crosswalks,
            route_length=route_length,
            description=self.description,
            two_way_roads=self.two_way,
        )
        if traffic_density is not None:
            town.traffic_density = traffic_density
        return town


def _normal(points: np.ndarray) -> np.ndarray:
    d = points[-1] - points[0]
    d = d / np.linalg.norm(d)
    return np.array([-d[1], d[0]])
