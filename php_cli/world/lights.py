"""Traffic lights: fixed-time phase cycles and the stop-line objects that enforce them.

highway-env has no lights. Each signalised junction runs its :class:`SignalPlan`: the
phase groups get green in turn (green, yellow, all-red), and junctions with crosswalks
add a pedestrian phase in which every vehicle approach is red. While a head is red or
yellow a non-collidable ``Obstacle`` sits on its stop line (the traffic's leader search
sees objects), and a thin non-solid ``Landmark`` across the line lets the infraction
monitor catch a vehicle crossing it at red.
"""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.objects import Landmark, Obstacle

from php_cli.world.scene import SIGNAL_GREEN, SIGNAL_NONE, SIGNAL_RED, SIGNAL_YELLOW, LightSet
from php_cli.world.town import SignalHead, SignalPlan, Town

PED_WALK = 10.0  # pedestrian phase: walk signal [s]
PED_CLEAR = 6.0  # pedestrian phase: clearance after the walk signal, vehicles still red [s]


class _AcrossStopLine:
    """A thin object lying across a head's stop line, never collided with."""

    LENGTH = 0.2

    def _lay(self, road, head: SignalHead) -> None:
        super().__init__(road, head.position, head.heading, 0.0)
        self.WIDTH = head.width
        self.collidable = False
        self.head = head


class StopLine(_AcrossStopLine, Obstacle):
    """The invisible wall on a red stop line: seen by the traffic, never collided with."""

    def __init__(self, road, head: SignalHead) -> None:
        self._lay(road, head)


class StopLineMark(_AcrossStopLine, Landmark):
    """A thin landmark across a stop line, to detect who crosses it."""

    def __init__(self, road, head: SignalHead) -> None:
        self._lay(road, head)


def has_ped_phase(town: Town, junction: int) -> bool:
    return any(cw.junction == junction and cw.group is not None for cw in town.crosswalks)


def phase_state(plan: SignalPlan, group: int, t: float, ped_phase: bool) -> int:
    """Lamp of ``group`` at time ``t`` [s] under ``plan``."""
    slot = plan.green + plan.yellow + plan.all_red
    cycle = plan.groups * slot + (PED_WALK + PED_CLEAR if ped_phase else 0.0)
    u = (t + plan.offset) % cycle
    k = int(u // slot)
    if k != group:
        return SIGNAL_RED
    r = u - k * slot
    if r < plan.green:
        return SIGNAL_GREEN
    if r < plan.green + plan.yellow:
        return SIGNAL_YELLOW
    return SIGNAL_RED


def walk_state(plan: SignalPlan, t: float) -> tuple[bool, float]:
    """Whether the pedestrian walk signal is on at ``t``, and the seconds left of it."""
    slot = plan.green + plan.yellow + plan.all_red
    cycle = plan.groups * slot + PED_WALK + PED_CLEAR
    u = (t + plan.offset) % cycle - plan.groups * slot
    if 0.0 <= u < PED_WALK:
        return True, PED_WALK - u
    return False, 0.0


class LightController:
    """The light states of one episode, and the stop-line objects on the road."""

    def __init__(self, town: Town, road, rng: np.random.Generator) -> None:
        self.town = town
        self.road = road
        self.heads = town.signal_heads
        self.ped = {j: has_ped_phase(town, j) for j in town.signal_plans}
        # Each junction's cycle starts at a random point, seeded per episode.
        self.offsets = {j: float(rng.uniform(0.0, 60.0)) for j in town.signal_plans}
        self.walls = [StopLine(road, h) for h in self.heads]
        self.marks = [StopLineMark(road, h) for h in self.heads]
        self.state = np.zeros(len(self.heads), dtype=np.int8)
        # Per-head plan parameters, so a step's update is one vectorised expression.
        plans = [self._plan(h.junction) for h in self.heads]
        self._group = np.array([h.group for h in self.heads], float)
        self._green = np.array([p.green for p in plans])
        self._yellow = np.array([p.yellow for p in plans])
        self._slot = np.array([p.green + p.yellow + p.all_red for p in plans])
        self._cycle = np.array(
            [
                p.groups * (p.green + p.yellow + p.all_red) + (PED_WALK + PED_CLEAR if self.ped[h.junction] else 0.0)
                for p, h in zip(plans, self.heads, strict=True)
            ]
        )
        self._offset = np.array([p.offset for p in plans])
        self.head_xy = np.array([h.position for h in self.heads], float).reshape(-1, 2)
        # A head's lamp changes where u (its place in the cycle) reaches its group's slot, the end
        # of green or the end of yellow; until the first such point no lamp needs recomputing.
        start = self._group * self._slot
        self._changes = np.stack([start, start + self._green, start + self._green + self._yellow])
        self._fresh = (np.inf, -np.inf)  # [from, until) [s]: the times the lamps are known unchanged
        self.t = 0.0
        self.update(0.0)

    def _plan(self, junction: int) -> SignalPlan:
        p = self.town.signal_plans[junction]
        return SignalPlan(p.junction, p.groups, p.green, p.yellow, p.all_red, p.offset + self.offsets[junction])

    def update(self, t: float) -> None:
        """Set every head's lamp for time ``t`` [s] (vectorised :func:`phase_state`).

        The lamps are recomputed only once ``t`` leaves the span over which none of them changes
        (a microsecond short of the next change, far beyond the rounding of the phase arithmetic).
        """
        self.t = t
        self._walk: dict[int, tuple[bool, float]] = {}
        if not self.heads or self._fresh[0] <= t < self._fresh[1]:
            return
        u = (t + self._offset) % self._cycle
        ahead = (self._changes - u[None]) % self._cycle[None]  # [s] to each change point
        ahead = np.where(ahead <= 0.0, self._cycle[None], ahead)  # a change right now comes again a cycle on
        self._fresh = (t, t + float(ahead.min()) - 1e-6)
        mine = np.floor(u / self._slot) == self._group
        r = u - self._group * self._slot
        state = np.full(len(self.heads), SIGNAL_RED, np.int8)
        state[mine & (r < self._green)] = SIGNAL_GREEN
        state[mine & (r >= self._green) & (r < self._green + self._yellow)] = SIGNAL_YELLOW
        self.state = state

    def walk(self, junction: int) -> tuple[bool, float]:
        """(walk, seconds left of it) of ``junction``'s pedestrian phase now; memoised until the next
        :meth:`update` (a junction's crosswalks all ask)."""
        got = self._walk.get(junction)
        if got is None:
            if junction not in self.town.signal_plans or not self.ped.get(junction):
                got = (True, np.inf)
            else:
                got = walk_state(self._plan(junction), self.t)
            self._walk[junction] = got
        return got

    def lane_state(self, lane_id: int) -> int:
        """Lamp governing the stop line at the end of ``lane_id`` (SIGNAL_NONE if unsignalised)."""
        head = self.town.lane(lane_id).signal
        return SIGNAL_NONE if head is None else int(self.state[head])

    def light_set(self, centre: np.ndarray, radius: float) -> LightSet:
        if not self.heads:
            return LightSet.empty()
        xy = np.array([h.position for h in self.heads], dtype=np.float32)
        near = np.linalg.norm(xy - centre[None, :2], axis=1) <= radius
        return LightSet(
            xy=xy[near],
            heading=np.array([h.heading for h in self.heads], np.float32)[near],
            width=np.array([h.width for h in self.heads], np.float32)[near],
            state=self.state[near].copy(),
        )


__all__ = ["LightController", "StopLine", "StopLineMark", "phase_state", "walk_state", "SIGNAL_RED"]
