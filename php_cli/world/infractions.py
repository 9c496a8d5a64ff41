"""The project's own infraction detectors and route progress (CARLA leaderboard 1.0 rules).

Not highway-env's ``crashed``/``on_road`` flags: ``on_road`` looks at the closest lane
only. Here:

- **collisions** by kind (vehicle, pedestrian, static) from footprint overlap; the same
  actor counts once within ``REPEAT_WINDOW`` s;
- **red light**: the ego's front crosses a stop line, in its direction, while it is red;
- **off-lane**: no lane surface under the ego's centre; **wrong-way**: lanes under it,
  none within 90 degrees of its heading; both accumulate metres driven;
- **route progress** along the dense route polyline (monotone, windowed so loops do not
  jump), **deviation** beyond ``DEVIATION`` m, **blocked** and **timeout**.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field

import numpy as np

from php_cli.world import geometry as geo
from php_cli.world.geometry import bodies_overlap
from php_cli.world.pedestrians import body_kind
from php_cli.world.routes import Route
from php_cli.world.scene import SIGNAL_RED
from php_cli.world.town import Town

REPEAT_WINDOW = 5.0  # [s]
DEVIATION = 30.0  # [m]
BLOCKED_SPEED, BLOCKED_TIME = 0.1, 90.0  # [m/s], [s]
RED_REACH = 20.0  # stop lines are checked for a red-light crossing within this of the ego's front [m]
# The leaderboard's stop-sign penalty (0.80) is left out: no town has stop signs (docs/deviations.md).
PENALTY = {"pedestrian": 0.50, "vehicle": 0.60, "static": 0.65, "red_light": 0.70}


@dataclass
class Infractions:
    collisions: dict[str, int] = field(default_factory=lambda: {"vehicle": 0, "pedestrian": 0, "static": 0})
    red_light: int = 0
    off_lane_m: float = 0.0
    wrong_way_m: float = 0.0
    driven_m: float = 0.0
    events: list[dict] = field(default_factory=list)

    def score(self) -> float:
        """Infraction score IS: product of penalties, times the share of distance driven in lane."""
        s = 1.0
        for kind, n in self.collisions.items():
            s *= PENALTY[kind] ** n
        s *= PENALTY["red_light"] ** self.red_light
        if self.driven_m > 0:
            pct = 100.0 * min(1.0, (self.off_lane_m + self.wrong_way_m) / self.driven_m)
            s *= 1.0 - pct / 100.0
        return s


def _segments_cross(p0, p1, q0, q1) -> bool:
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return orient(p0, p1, q0) != orient(p0, p1, q1) and orient(q0, q1, p0) != orient(q0, q1, p1)


class InfractionMonitor:
    """Watches the ego over one route."""

    def __init__(self, town: Town, route: Route, ego) -> None:
        self.town = town
        self.route = route
        self.inf = Infractions()
        self.progress = 0.0  # metres along route.polyline
        self._route_cum = geo.cumulative_length(route.polyline)
        self._cum_list: list[float] = self._route_cum.tolist()
        self._last_hit: dict[int, float] = {}
        self._prev_front = self._front(ego)
        # Signal heads by RED_REACH-sized grid cell: (index, x, y) [m].
        self._heads_in: dict[tuple[int, int], list[tuple[int, float, float]]] = {}
        for k, h in enumerate(town.signal_heads):
            x, y = float(h.position[0]), float(h.position[1])
            self._heads_in.setdefault((math.floor(x / RED_REACH), math.floor(y / RED_REACH)), []).append((k, x, y))
        self._prev_xy = ego.position.copy()
        self._still_since: float | None = None
        self.deviated = False
        self.blocked = False

    @staticmethod
    def _front(ego) -> np.ndarray:
        return ego.position + ego.LENGTH / 2 * np.array([np.cos(ego.heading), np.sin(ego.heading)])

    def route_completion(self) -> float:
        """RC in percent of the route length."""
        return 100.0 * min(1.0, self.progress / max(self.route.length, 1e-6))

    def check_collisions(self, ego, others: list, t: float) -> list[str]:
        """Kinds the ego hit this step (each actor once per ``REPEAT_WINDOW``)."""
        hits = []
        for o in others:
            if (
                math.hypot(o.position[0] - ego.position[0], o.position[1] - ego.position[1])
                > (ego.LENGTH + o.LENGTH) / 2 + 2.5
            ):
                continue
            if not getattr(o, "collidable", True):
                continue
            if not bodies_overlap(ego, o):
                continue
            key = id(o)
            if key in self._last_hit and t - self._last_hit[key] < REPEAT_WINDOW:
                self._last_hit[key] = t
                continue
            self._last_hit[key] = t
            kind = collision_kind(o)
            self.inf.collisions[kind] += 1
            self.inf.events.append({"t": round(t, 2), "kind": f"collision_{kind}"})
            hits.append(kind)
        return hits

    def check_red_light(self, ego, lights, t: float) -> bool:
        front = self._front(ego)
        ran = False
        if len(self.town.signal_heads) == 0:
            self._prev_front = front
            return False
        # Red heads within RED_REACH of the front, found through the grid (a town has many heads,
        # few of them red and close).
        fx, fy = float(front[0]), float(front[1])
        i, j = math.floor(fx / RED_REACH), math.floor(fy / RED_REACH)
        state = lights.state
        close = sorted(
            k
            for a in (i - 1, i, i + 1)
            for b in (j - 1, j, j + 1)
            for k, hx, hy in self._heads_in.get((a, b), ())
            if state[k] == SIGNAL_RED and math.sqrt((hx - fx) * (hx - fx) + (hy - fy) * (hy - fy)) < RED_REACH
        )
        for k in close:
            h = self.town.signal_heads[k]
            if abs(geo.wrap_to_pi(ego.heading - h.heading)) > np.pi / 2:
                continue
            n = np.array([-np.sin(h.heading), np.cos(h.heading)]) * h.width / 2
            if _segments_cross(self._prev_front, front, h.position - n, h.position + n):
                self.inf.red_light += 1
                self.inf.events.append({"t": round(t, 2), "kind": "red_light", "head": h.id})
                ran = True
        self._prev_front = front
        return ran

    def check_lane(self, ego) -> str:
        """``"ok"``, ``"off_lane"`` or ``"wrong_way"`` for the ego's centre; accumulates metres."""
        step = math.hypot(ego.position[0] - self._prev_xy[0], ego.position[1] - self._prev_xy[1])
        self._prev_xy = ego.position.copy()
        self.inf.driven_m += step
        ids, _s, h = self.town.network.lanes_under(ego.position, margin=0.3)
        if len(ids) == 0:
            self.inf.off_lane_m += step
            return "off_lane"
        if np.all(np.abs(geo.wrap_to_pi(h - ego.heading)) > np.pi / 2):
            self.inf.wrong_way_m += step
            return "wrong_way"
        return "ok"

    def update_progress(self, ego) -> float:
        """Advance route progress; flag a deviation beyond ``DEVIATION`` m."""
        # The vertices with lo <= arc length <= hi (the arc lengths never decrease: bisect them).
        i0 = bisect_left(self._cum_list, self.progress - 5.0)
        i1 = bisect_right(self._cum_list, self.progress + 30.0)
        pts = self.route.polyline[i0:i1] if i1 - i0 >= 2 else self.route.polyline[-2:]
        s, lat = geo.project(pts, ego.position[None])
        base = self._route_cum[i0] if i1 - i0 >= 2 else self._route_cum[-2]
        self.progress = max(self.progress, float(base + s[0]))
        if abs(float(lat[0])) > DEVIATION:
            self.deviated = True
        return self.progress

    def check_blocked(self, ego, t: float) -> bool:
        if ego.speed < BLOCKED_SPEED:
            self._still_since = t if self._still_since is None else self._still_since
            self.blocked = t - self._still_since >= BLOCKED_TIME
        else:
            self._still_since = None
        return self.blocked


def collision_kind(obj) -> str:
    """``"vehicle"``, ``"pedestrian"`` or ``"static"`` (the leaderboard's collision classes)."""
    return ("vehicle", "pedestrian", "static")[body_kind(obj)]
