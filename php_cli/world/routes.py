"""Routes: a metre-weighted lane-level planner, random route sampling, dense route polylines.

highway-env's ``RoadNetwork.shortest_path`` counts edges and returns node names; here
a route is an explicit list of lane ids (lane changes included as steps between
neighbouring lanes), found by Dijkstra over lane lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from php_cli.world import geometry as geo
from php_cli.world.town import Town

LANE_CHANGE_COST = 15.0  # planner penalty for one lane change [m]
MIN_CHANGE_ROOM = 25.0  # a lane change needs this much lane ahead [m]


@dataclass
class Route:
    """A route: explicit lane sequence, start offset on the first lane, dense polyline.

    ``lanes[i+1]`` is either a successor of ``lanes[i]`` or its left/right neighbour
    (a lane change). ``start_s`` is the ego's start on ``lanes[0]`` [m], ``end_s`` the
    destination on ``lanes[-1]`` [m]. ``polyline`` runs from the start to the
    destination through lane centres, every 1 m; ``length`` is its length [m].
    """

    lanes: list[int]
    start_s: float
    end_s: float
    polyline: np.ndarray
    length: float

    def waypoints(self, spacing: float = 50.0) -> np.ndarray:
        """Sparse waypoints every ``spacing`` m plus the destination (the target points)."""
        cum = geo.cumulative_length(self.polyline)
        s = np.append(np.arange(spacing, cum[-1], spacing), cum[-1])
        return geo.interpolate(self.polyline, s)


class RoutePlanner:
    """Dijkstra over the town's lanes; edge costs are metres driven."""

    def __init__(self, town: Town) -> None:
        self.town = town
        recs = town.lanes
        n = len(recs)
        rows, cols, cost = [], [], []
        for r in recs:
            for s in r.successors:
                rows.append(r.id)
                cols.append(s)
                cost.append(max(r.length, 0.1))
            for nb in (r.left_neighbour, r.right_neighbour):
                if nb is not None and not r.junction and r.length >= MIN_CHANGE_ROOM:
                    rows.append(r.id)
                    cols.append(nb)
                    cost.append(LANE_CHANGE_COST)
        self.graph = csr_matrix((cost, (rows, cols)), shape=(n, n))
        self.length = np.array([r.length for r in recs])

    def plan(self, start_lane: int, goal_lane: int, start_s: float = 0.0, end_s: float | None = None) -> Route | None:
        """Shortest route in metres from ``start_lane`` to ``goal_lane``; None if unreachable."""
        dist, pred = dijkstra(self.graph, indices=start_lane, return_predecessors=True)
        if not np.isfinite(dist[goal_lane]):
            return None
        lanes = [goal_lane]
        while lanes[-1] != start_lane:
            lanes.append(int(pred[lanes[-1]]))
        lanes.reverse()
        end_s = self.length[goal_lane] if end_s is None else end_s
        return self.build(lanes, start_s, end_s)

    def build(self, lanes: list[int], start_s: float, end_s: float) -> Route:
        """Route object (with its dense polyline) for an explicit lane sequence."""
        recs = self.town.lanes
        pieces: list[np.ndarray] = []
        s_in = start_s
        i = 0
        while i < len(lanes):
            rec = recs[lanes[i]]
            # Consecutive lane changes on one road share its length evenly.
            j = i
            while j + 1 < len(lanes) and lanes[j + 1] in (
                recs[lanes[j]].left_neighbour,
                recs[lanes[j]].right_neighbour,
            ):
                j += 1
            last = j == len(lanes) - 1
            s_out = end_s if last else rec.length
            if j > i:
                cuts = np.linspace(s_in, min(s_out, rec.length - 5.0), j - i + 2)
                for k in range(i, j + 1):
                    pieces.append(_cut(recs[lanes[k]].centre, cuts[k - i], cuts[k - i + 1]))
            else:
                pieces.append(_cut(rec.centre, s_in, s_out))
            s_in = 0.0
            i = j + 1
        poly = np.concatenate(pieces)
        keep = np.ones(len(poly), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-6
        poly = geo.resample_step(poly[keep], 1.0)
        return Route(
            lanes=list(lanes),
            start_s=start_s,
            end_s=end_s,
            polyline=poly,
            length=float(geo.cumulative_length(poly)[-1]),
        )

    def sample(
        self, rng: np.random.Generator, length_range: tuple[float, float] | None = None, tries: int = 200
    ) -> Route:
        """A random route whose length lies in ``length_range`` [m] (the town's default if None).

        Starts on a non-junction lane, at least 10 m from its ends where it can.
        """
        lo, hi = length_range or self.town.route_length
        starts = [r.id for r in self.town.lanes if not r.junction and r.length > 20.0]
        best: Route | None = None
        for _ in range(tries):
            start = int(rng.choice(starts))
            start_s = float(rng.uniform(5.0, max(5.0, self.length[start] - 15.0)))
            dist = dijkstra(self.graph, indices=start)
            reach = dist - start_s
            ok = np.flatnonzero((reach >= lo) & (reach <= hi) & np.isfinite(dist))
            ok = [g for g in ok if not self.town.lanes[g].junction and g != start]
            if not ok:
                continue
            goal = int(rng.choice(ok))
            end_s = float(rng.uniform(0.3, 0.8) * self.length[goal])
            route = self.plan(start, goal, start_s, end_s)
            if route is not None and lo <= route.length <= hi + self.length[goal]:
                return route
            best = best or route
        if best is None:
            raise RuntimeError(f"town {self.town.name}: no route of {lo:.0f}-{hi:.0f} m found")
        return best

    def longest_route_length(self) -> float:
        """Longest shortest-route length over the town's lanes [m] (what a route can reach)."""
        dist = dijkstra(self.graph)
        finite = dist[np.isfinite(dist)]
        return float(finite.max()) if finite.size else 0.0


def _cut(points: np.ndarray, s0: float, s1: float) -> np.ndarray:
    cum = geo.cumulative_length(points)
    s0, s1 = float(np.clip(s0, 0, cum[-1])), float(np.clip(s1, 0, cum[-1]))
    inner = points[(cum > s0) & (cum < s1)]
    return np.concatenate([geo.interpolate(points, [s0]), inner, geo.interpolate(points, [s1])])
