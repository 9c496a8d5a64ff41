"""The ego and its privileged autopilot (the expert that records the dataset's controls).

The ego is a plain kinematic ``Vehicle`` driven by ``{'steering' [rad], 'acceleration'
[m/s^2]}``; highway-env clips nothing, so :class:`EgoVehicle` clips steering to ±pi/4,
acceleration to [-6, 3] m/s^2 and never lets speed go below 0.

The expert follows the route's explicit lane sequence with the shared
:class:`~php_cli.world.driver.Driver` (IDM, pure pursuit, yielding, lights, walkers)
and changes lanes where the route says, once the gap in the target lane is safe
(MOBIL's safety criterion: the new follower never has to brake harder than
``SAFE_DECEL``). It never leaves the route's lanes, so it never takes an opposite lane.
"""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from php_cli.world.driver import ACC_MAX, ACC_MIN, STEER_MAX, Driver, DriverParams, LanePath, Occupancy, idm
from php_cli.world.routes import Route
from php_cli.world.town import Town

SAFE_DECEL = 2.0  # MOBIL safety: the new follower's braking stays under this [m/s^2]
MERGE_REQUEST_DISTANCE = 200.0  # a due lane change is signalled to the target lane this far before the lane ends [m]


def path_record(network, path: LanePath):
    return network.records[path.lanes[0]]


class EgoVehicle(Vehicle):
    """The ego: kinematic bicycle with the project's actuator limits."""

    LENGTH = 4.8
    WIDTH = 2.0
    HEIGHT = 1.5

    def clip_actions(self) -> None:
        super().clip_actions()
        self.action["steering"] = float(np.clip(self.action["steering"], -STEER_MAX, STEER_MAX))
        acc = float(np.clip(self.action["acceleration"], ACC_MIN, ACC_MAX))
        # Braking can bring the car to a stop within the step, never into reverse.
        self.action["acceleration"] = max(acc, -self.speed / self._dt)

    def on_state_update(self) -> None:
        # The expert tracks the ego's lane along its route; highway-env's closest-lane scan
        # (a spatial-index look-up here) is only needed before an expert is attached.
        path = getattr(self, "path", None)
        if path is None:
            super().on_state_update()
            return
        rec = path_record(self.road.network, path)
        self.lane_index, self.lane = rec.index, rec.lane

    def step(self, dt: float) -> None:
        self._dt = dt
        super().step(dt)
        self.speed = max(self.speed, 0.0)

    _dt = 0.1


class Expert:
    """Drives the ego along a :class:`Route`."""

    def __init__(self, town: Town, route: Route, driver: Driver) -> None:
        self.town = town
        self.route = route
        self.driver = driver
        self.i = 0  # index in route.lanes of the lane the ego follows
        self.path = LanePath(self._segment(0), route.start_s)
        self.changing_from: list[int] = []  # lanes being left during a lane change (two for a double change)
        self.merge_request: tuple[int, float] | None = None  # (target lane, s there) while a change is due

    def _segment(self, i: int) -> list[int]:
        """Route lanes from ``i`` up to the lane where the next lane change happens."""
        lanes = self.route.lanes
        out = [lanes[i]]
        for k in range(i + 1, len(lanes)):
            prev = self.town.lane(lanes[k - 1])
            if lanes[k] in (prev.left_neighbour, prev.right_neighbour):
                break
            out.append(lanes[k])
        return out

    def _sync(self, ego) -> None:
        """Advance the route index as the path steps onto the next lanes."""
        before = self.path.lanes[0]
        self.path.update(self.town, ego.position)
        while self.route.lanes[self.i] != self.path.lanes[0] and self.i < len(self.route.lanes) - 1:
            self.i += 1
        if before != self.path.lanes[0]:
            self.path.lanes = self._segment(self.i)

    def pending_change(self) -> int | None:
        """Target lane of the lane change due on the current lane, if any."""
        lanes = self.route.lanes
        if self.i + 1 >= len(lanes):
            return None
        cur = self.town.lane(lanes[self.i])
        nxt = lanes[self.i + 1]
        return nxt if nxt in (cur.left_neighbour, cur.right_neighbour) else None

    def _corridor(self, target: int) -> list[tuple[int, float]]:
        """Lanes around ``target`` with the offset [m] of their start in ``target``'s coordinate."""
        town = self.town
        out = [(target, 0.0)]
        back = [(target, 0.0)]
        for _ in range(2):  # two lanes back catches fast followers
            nxt = []
            for lane, off in back:
                for p in town.lane(lane).predecessors:
                    item = (p, off - town.lane(p).length)
                    out.append(item)
                    nxt.append(item)
            back = nxt
        rec = town.lane(target)
        out += [(s, rec.length) for s in rec.successors]
        return out

    def gap_is_safe(self, ego, target: int, occ: Occupancy) -> bool:
        """MOBIL safety on ``target``: neither the new leader nor the new follower would brake harder
        than ``SAFE_DECEL``. Cars are looked up by lane on the target and the lanes leading into and
        out of it, so a follower still on the previous lane of the target counts."""
        s_me = float(self.town.lane(target).lane.local_coordinates(ego.position)[0])
        v = ego.speed
        for lane, off in self._corridor(target):
            for s_j, hl_j, v_j, other in occ.on_lane.get(lane, ()):
                if other is ego:
                    continue
                ds = off + s_j - s_me
                half = hl_j + ego.LENGTH / 2
                # Room grows with speed; in a standing queue a couple of metres is enough.
                if ds >= 0:  # the new leader
                    gap = ds - half
                    if gap < 2.0 + 0.5 * v or idm(v, v + 5.0, gap, v - v_j, self.driver.p) < -SAFE_DECEL:
                        return False
                else:  # the new follower
                    gap = -ds - half
                    if gap < 2.0 + 0.5 * v_j or idm(v_j, v_j + 5.0, gap, v_j - v, DriverParams()) < -SAFE_DECEL:
                        return False
        return True

    def act(self, ego, occ: Occupancy, claims) -> dict:
        self._sync(ego)
        target = self.pending_change()
        if self.changing_from:
            lat = self.town.lane(self.path.lanes[0]).lane.local_coordinates(ego.position)[1]
            if abs(lat) < 0.8:
                self.changing_from = []
        if target is not None and self.path.s > 2.0 and self.gap_is_safe(ego, target, occ):
            # A second change started mid-change: the body still covers both lanes it leaves.
            self.changing_from.append(self.path.lanes[0])
            self.i += 1
            self.path = LanePath(
                self._segment(self.i), float(self.town.lane(target).lane.local_coordinates(ego.position)[0])
            )
        target = self.pending_change()
        self.merge_request = None
        if target is not None and self.path.remaining(self.town) < MERGE_REQUEST_DISTANCE:
            # Signal the change: followers on the target lane open a gap (see traffic.build_occupancy).
            s_t = float(self.town.lane(target).lane.local_coordinates(ego.position)[0])
            self.merge_request = (target, s_t)
        end_stop = np.inf
        if self.i + len(self.path.lanes) >= len(self.route.lanes):
            # The destination: stop where the route ends on its last lane.
            last = self.town.lane(self.route.lanes[-1])
            end_stop = self.path.remaining(self.town) - (last.length - self.route.end_s) + 5.0
        steer, acc = self.driver.controls(ego, self.path, occ, claims, extra_stop=end_stop)
        return {"steering": steer, "acceleration": acc}
