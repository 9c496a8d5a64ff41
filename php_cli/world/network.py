"""A highway-env ``RoadNetwork`` with lane records and a spatial index.

highway-env's ``get_closest_lane_index`` is a linear scan over every lane, called on
every vehicle step; here it is a grid look-up over the lanes' sampled segments, so a
query costs the same in a big town as in a small one.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from highway_env.road.road import RoadNetwork

from php_cli.world.geometry import wrap_to_pi
from php_cli.world.lanes import LaneIndex, LaneRecord

CELL = 16.0  # grid cell size of the lane index [m]


class TownNetwork(RoadNetwork):
    """Road network of a town: highway-env graph plus :class:`LaneRecord` s by id."""

    def __init__(self, records: list[LaneRecord]) -> None:
        super().__init__()
        self.records = records
        self.by_index: dict[LaneIndex, int] = {}
        for rec in records:
            self.add_lane(rec.index[0], rec.index[1], rec.lane)
            self.by_index[rec.index] = rec.id
        self._build_index()

    # -- spatial index -------------------------------------------------------------
    def _build_index(self) -> None:
        a, d, lane_of, s0 = [], [], [], []
        for rec in self.records:
            c = rec.centre
            seg = np.diff(c, axis=0)
            cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])[:-1]
            # Scale arc length so segment sums equal the lane's own length.
            scale = rec.length / max(float(np.sum(np.linalg.norm(seg, axis=1))), 1e-9)
            a.append(c[:-1])
            d.append(seg)
            lane_of.append(np.full(len(seg), rec.id))
            s0.append(cum * scale)
        self.seg_a = np.concatenate(a)
        self.seg_d = np.concatenate(d)
        self.seg_len2 = np.maximum(np.einsum("ij,ij->i", self.seg_d, self.seg_d), 1e-12)
        self.seg_lane = np.concatenate(lane_of)
        self.seg_s0 = np.concatenate(s0)
        self.lane_width = np.array([r.width for r in self.records])
        self._max_half_width = float(self.lane_width.max()) / 2 if len(self.records) else 0.0
        # Plain lists: scalar look-ups in the drivers' inner loops are faster than numpy's.
        self.lengths: list[float] = [float(r.length) for r in self.records]
        self.limits: list[float] = [float(r.speed_limit) for r in self.records]
        self.lane_length = np.array([r.length for r in self.records])
        cells: dict[tuple[int, int], list[int]] = defaultdict(list)
        lo = np.minimum(self.seg_a, self.seg_a + self.seg_d) - 6.0
        hi = np.maximum(self.seg_a, self.seg_a + self.seg_d) + 6.0
        ilo, ihi = np.floor(lo / CELL).astype(int), np.floor(hi / CELL).astype(int)
        for k in range(len(self.seg_a)):
            for i in range(ilo[k, 0], ihi[k, 0] + 1):
                for j in range(ilo[k, 1], ihi[k, 1] + 1):
                    cells[(i, j)].append(k)
        self._cells = {key: np.array(v, dtype=np.int64) for key, v in cells.items()}
        # Each cell's segments gathered once (start, vector, squared length, lane, s at start):
        # a query then slices nothing.
        self._cell_segs = {
            key: (segs, self.seg_a[segs], self.seg_d[segs], self.seg_len2[segs], self.seg_lane[segs])
            for key, segs in self._cells.items()
        }
        self.bounds = (self.seg_a.min(axis=0), self.seg_a.max(axis=0))

    def lanes_within(self, point: np.ndarray, radius: float) -> np.ndarray:
        """Ids of lanes with a segment start within ``radius`` m of ``point`` (sorted), through the grid."""
        lo = np.floor((np.asarray(point[:2], float) - radius) / CELL).astype(int)
        hi = np.floor((np.asarray(point[:2], float) + radius) / CELL).astype(int)
        parts = [
            self._cells[(i, j)]
            for i in range(lo[0], hi[0] + 1)
            for j in range(lo[1], hi[1] + 1)
            if (i, j) in self._cells
        ]
        if not parts:
            return np.zeros(0, dtype=self.seg_lane.dtype)
        segs = np.unique(np.concatenate(parts))
        near = np.linalg.norm(self.seg_a[segs] - np.asarray(point[:2], float)[None], axis=1) < radius
        return np.unique(self.seg_lane[segs[near]])

    def locate(
        self, point: np.ndarray, within: float = np.inf
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lanes near a world point, one entry per lane; with ``within`` [m], only the lanes
        that come that close to it (their entries are the same as without).

        :return: lane ids, longitudinal ``s`` [m], lateral offset [m] (left positive),
            heading of the lane there [rad]; empty arrays far from every lane.
        """
        empty = np.zeros(0)
        cell = self._cell_segs.get((int(np.floor(point[0] / CELL)), int(np.floor(point[1] / CELL))))
        if cell is None:
            return np.zeros(0, dtype=np.int64), empty, empty, empty
        segs, a, d, len2, lanes = cell
        rel = point[None, :2] - a
        # np.clip(., 0, 1) and np.sum(., axis=1), the same numbers at a fraction of the call cost.
        t = np.minimum(np.maximum(np.einsum("ij,ij->i", rel, d) / len2, 0.0), 1.0)
        sq = (point[None, :2] - (a + t[:, None] * d)) ** 2
        dist2 = sq[:, 0] + sq[:, 1]
        if within < np.inf:
            # A lane's nearest segment is among those this close, so its entry does not change.
            near = np.flatnonzero(dist2 <= within * within * (1.0 + 1e-9))
            if len(near) == 0:
                return np.zeros(0, dtype=np.int64), empty, empty, empty
            segs, d, rel, t, dist2, lanes = segs[near], d[near], rel[near], t[near], dist2[near], lanes[near]
        order = np.lexsort((dist2, lanes))
        first = np.ones(len(order), dtype=bool)
        first[1:] = lanes[order][1:] != lanes[order][:-1]
        best = order[first]
        seg = segs[best]
        cross = d[best, 0] * rel[best, 1] - d[best, 1] * rel[best, 0]
        lateral = np.sign(cross) * np.sqrt(dist2[best])
        s = self.seg_s0[seg] + t[best] * np.sqrt(self.seg_len2[seg])
        heading = np.arctan2(d[best, 1], d[best, 0])
        return lanes[best], s, lateral, heading

    def lanes_under(self, point: np.ndarray, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lanes whose surface contains ``point`` (within ``margin`` m of the edges).

        :return: lane ids, ``s`` [m], lane heading there [rad].
        """
        ids, s, lat, h = self.locate(point, within=self._max_half_width + margin)
        inside = np.abs(lat) <= self.lane_width[ids] / 2 + margin
        inside &= (s >= -margin) & (s <= self.lane_length[ids] + margin)
        return ids[inside], s[inside], h[inside]

    def closest_lane(self, point: np.ndarray, heading: float | None = None) -> int | None:
        """Id of the closest lane, preferring lanes aligned with ``heading``; None if none near."""
        ids, s, lat, h = self.locate(point)
        if len(ids) == 0:
            return None
        cost = np.abs(lat)
        if heading is not None:
            cost = cost + 4.0 * np.abs(wrap_to_pi(h - heading))
        return int(ids[int(np.argmin(cost))])

    # -- highway-env overrides -------------------------------------------------------
    def get_closest_lane_index(self, position: np.ndarray, heading: float | None = None) -> LaneIndex:
        lane_id = self.closest_lane(np.asarray(position, dtype=float), heading)
        if lane_id is None:
            return super().get_closest_lane_index(position, heading)
        return self.records[lane_id].index

    def record(self, index: LaneIndex) -> LaneRecord:
        return self.records[self.by_index[index]]
