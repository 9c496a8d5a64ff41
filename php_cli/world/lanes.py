"""Lanes: a polyline lane class for highway-env and the per-lane record the project keeps.

highway-env's lanes know geometry only. A :class:`LaneRecord` adds what the project
needs of every lane: a stable integer id, ``junction``, ``speed_limit`` [m/s], its
neighbours and successors, and its centre and edges sampled as polylines (the
labeller, the renderer and the traffic all use those, vectorised).
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass, field

import numpy as np
from highway_env.road.lane import AbstractLane, LineType

from php_cli.world import geometry as geo

URBAN_SPEED = 13.9  # the urban speed limit, 50 km/h [m/s]

LaneIndex = tuple[str, str, int]

SAMPLE_STEP = 1.0  # spacing of the stored centre/edge polylines [m]


class PolylineLane(AbstractLane):
    """A lane of constant width along an arbitrary centre polyline.

    Unlike highway-env's ``PolyLane`` its ``local_coordinates`` is a vectorised
    projection (no spline search), and ``position`` extrapolates straight past the ends.
    """

    def __init__(
        self,
        centre: np.ndarray,
        width: float = AbstractLane.DEFAULT_WIDTH,
        line_types: tuple[int, int] | None = None,
        forbidden: bool = False,
        speed_limit: float = URBAN_SPEED,
        priority: int = 0,
    ) -> None:
        self.centre = np.asarray(centre, dtype=float)
        self._cum = geo.cumulative_length(self.centre)
        self._cum_list: list[float] = self._cum.tolist()  # for bisect: scalar look-ups, no numpy call
        self.length = float(self._cum[-1])
        self._heading = geo.headings(self.centre)
        self._seg = np.diff(self.centre, axis=0)  # segment vectors (S, 2), for local_coordinates_near
        self._seg_len2 = np.maximum(np.einsum("ij,ij->i", self._seg, self._seg), 1e-12)
        self.width = width
        self.line_types = list(line_types or (LineType.NONE, LineType.NONE))
        self.forbidden = forbidden
        self.speed_limit = speed_limit
        self.priority = priority

    def _base(self, longitudinal: float) -> tuple[np.ndarray, float]:
        s = float(longitudinal)
        if s < 0:
            h = self._heading[0]
            return self.centre[0] + s * np.array([np.cos(h), np.sin(h)]), h
        if s > self.length:
            h = self._heading[-1]
            return self.centre[-1] + (s - self.length) * np.array([np.cos(h), np.sin(h)]), h
        i = int(np.clip(np.searchsorted(self._cum, s) - 1, 0, len(self._cum) - 2))
        t = (s - self._cum[i]) / max(self._cum[i + 1] - self._cum[i], 1e-9)
        p = self.centre[i] + t * (self.centre[i + 1] - self.centre[i])
        d = self.centre[i + 1] - self.centre[i]
        return p, float(np.arctan2(d[1], d[0]))

    def position(self, longitudinal: float, lateral: float) -> np.ndarray:
        p, h = self._base(longitudinal)
        return p + lateral * np.array([-np.sin(h), np.cos(h)])

    def heading_at(self, longitudinal: float) -> float:
        return self._base(longitudinal)[1]

    def width_at(self, longitudinal: float) -> float:
        return self.width

    def local_coordinates(self, position: np.ndarray) -> tuple[float, float]:
        s, lat = geo.project(self.centre, np.asarray(position, dtype=float)[None, :2])
        s0 = float(s[0])
        # Past the ends, continue the end segments straight so s runs negative / beyond length.
        if s0 <= 0.0 or s0 >= self.length:
            end = 0 if s0 <= 0.0 else -1
            h = self._heading[end]
            rel = np.asarray(position, float)[:2] - self.centre[end]
            along = rel[0] * np.cos(h) + rel[1] * np.sin(h)
            across = -rel[0] * np.sin(h) + rel[1] * np.cos(h)
            return (along if end == 0 else self.length + along), float(across)
        return s0, float(lat[0])

    def local_coordinates_near(
        self, position: np.ndarray, s_hint: float, back: float = 5.0, ahead: float = 30.0
    ) -> tuple[float, float]:
        """``local_coordinates`` searching only the part of the lane near ``s_hint`` [m].

        A vehicle moves a metre or two per step, so its new ``s`` lies close to the old
        one; this keeps the cost of tracking a vehicle independent of the lane's length.
        """
        last = len(self._cum) - 1
        # bisect_left is np.searchsorted's default side.
        i0 = max(bisect_left(self._cum_list, s_hint - back) - 1, 0)
        i1 = min(bisect_left(self._cum_list, s_hint + ahead) + 1, last)
        # geo.project for one point, on the lane's own segment vectors and arc lengths.
        d, len2 = self._seg[i0:i1], self._seg_len2[i0:i1]
        rel = np.asarray(position, dtype=float)[:2] - self.centre[i0:i1]  # (S, 2)
        t = ((rel[:, 0] * d[:, 0] + rel[:, 1] * d[:, 1]) / len2).clip(0.0, 1.0)
        off = rel - t[:, None] * d
        dist2 = off[:, 0] * off[:, 0] + off[:, 1] * off[:, 1]
        k = int(dist2.argmin())
        s0 = float(self._cum[i0 + k] + t[k] * math.sqrt(len2[k]))
        if (i0 == 0 and s0 <= 1e-9) or (i1 == last and s0 >= self.length - 1e-9):
            return self.local_coordinates(position)  # past an end: extrapolate straight
        cross = d[k, 0] * rel[k, 1] - d[k, 1] * rel[k, 0]
        return s0, math.copysign(math.sqrt(dist2[k]), cross) if cross else 0.0

    def to_config(self) -> dict:
        return {"centre": self.centre.tolist(), "width": self.width, "speed_limit": self.speed_limit}


def sample_lane(lane: AbstractLane, step: float = SAMPLE_STEP) -> np.ndarray:
    """Centre polyline of any highway-env lane, every ``step`` m along ``s``."""
    if isinstance(lane, PolylineLane):
        return geo.resample_step(lane.centre, step)
    n = max(2, int(np.ceil(lane.length / step)) + 1)
    s = np.linspace(0.0, lane.length, n)
    # lane.position takes scalars only (an array of 2 silently returns a wrong answer).
    return np.array([lane.position(float(si), 0.0) for si in s])


@dataclass
class LaneRecord:
    """Everything the project knows of one lane.

    Polylines are in the world frame [m], ordered in the lane's driving direction,
    ``left``/``right`` being the lane's edges seen in that direction.
    """

    id: int  # stable: the lane's position in the town's build order
    index: LaneIndex  # highway-env (from, to, k)
    lane: AbstractLane
    junction: bool
    speed_limit: float  # [m/s]
    width: float  # [m]
    centre: np.ndarray
    left: np.ndarray
    right: np.ndarray
    line_types: tuple[int, int]  # (right side, left side), highway-env LineType
    road: tuple[str, str]
    successors: list[int] = field(default_factory=list)
    predecessors: list[int] = field(default_factory=list)
    left_neighbour: int | None = None  # same-direction lane to the left, if changing is allowed
    right_neighbour: int | None = None
    priority: int = 0  # higher has right of way at unsignalised junctions
    signal: int | None = None  # signal head governing the stop line at this lane's end
    junction_id: int | None = None  # junction this connector belongs to
    roundabout: bool = False

    @property
    def length(self) -> float:
        return float(self.lane.length)

    @property
    def name(self) -> str:
        return f"{self.road[0]}>{self.road[1]}:{self.index[2]}"


def make_record(
    lane_id: int,
    index: LaneIndex,
    lane: AbstractLane,
    junction: bool,
    line_types: tuple[int, int],
    priority: int = 0,
) -> LaneRecord:
    """Build a record from a highway-env lane, sampling its centre and edges."""
    centre = sample_lane(lane)
    width = float(lane.width_at(0.0))
    return LaneRecord(
        id=lane_id,
        index=index,
        lane=lane,
        junction=junction,
        speed_limit=float(lane.speed_limit),
        width=width,
        centre=centre,
        left=geo.offset_polyline(centre, width / 2),
        right=geo.offset_polyline(centre, -width / 2),
        line_types=(int(line_types[0]), int(line_types[1])),
        road=(index[0], index[1]),
        priority=priority,
    )
