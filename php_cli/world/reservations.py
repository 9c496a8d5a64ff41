"""Junction reservations: a driver enters a junction only when it can also leave it.

A *passage* is the run of junction lanes (connectors of a crossing, a T-junction or a
roundabout, the ring included) that a driver's path takes from a junction's entry to its
exit. Before its front reaches the entry, the driver reserves the passage's conflict
zones, all at once: for every lane ``a`` of the passage and every lane ``b`` that
conflicts with ``a`` in that junction (:mod:`php_cli.world.conflicts`, crossings of
different signal groups included), the pair ``(a, b)``. Any number of vehicles may hold
``(a, b)`` (they follow each other on ``a``); none may take it while another holds
``(b, a)``. A pair is given back once the holder's rear has cleared the zone on ``a``.

So a vehicle inside a junction never waits for a conflict zone: every zone left on its
way is its own until it has passed it. The gridlock of vehicles each standing inside a
zone on another's path (found on the T-junctions) cannot form, and a roundabout entry
cannot merge into a ring car's zone. The driver (:meth:`Driver.junction_stop
<php_cli.world.driver.Driver.junction_stop>`) also checks that the lane past the exit has
room for it before reserving, so it does not stop inside either.

A reservation is not a parking place: one made by a driver that then stands before the
entry for ``STANDING_RELEASE`` seconds (a walker, a red light come on) is given back.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from php_cli.world.conflicts import Conflict, ConflictMap
from php_cli.world.town import Town

RESERVED_KINDS = ("signalised", "priority", "roundabout")  # junctions entered by reservation
RELEASE_MARGIN = 1.0  # a zone is given back once the holder's rear is this far past its end [m]
STANDING_RELEASE = 2.0  # a reservation held this long standing before the entry is given back [s]
STANDING_SPEED = 0.3  # [m/s]

Pair = tuple[int, int]  # (lane the holder drives on, the lane it conflicts with)


@dataclass
class Hold:
    """One vehicle's reservation of one passage."""

    lanes: tuple[int, ...]  # the passage's junction lanes, in driving order
    pairs: dict[Pair, float]  # pair -> end of its zone on the holder's lane [m]
    since: float  # when it was made [s]


class Reservations:
    """Who holds which conflict zones of the junctions, over one episode."""

    def __init__(self, town: Town, conflicts: ConflictMap) -> None:
        self.town = town
        kinds = {j.id: j.kind for j in town.junctions}
        # Per lane id; a plain list, as the drivers look lanes up one at a time.
        self.reserved: list[bool] = [
            bool(r.junction) and r.junction_id is not None and kinds[r.junction_id] in RESERVED_KINDS
            for r in town.lanes
        ]
        self.zones: dict[int, list[Conflict]] = defaultdict(list)
        for table in (conflicts.by_lane, conflicts.separated):
            for lane, cs in table.items():
                self.zones[lane] += [c for c in cs if self.reserved[c.lane] and self.reserved[c.other]]
        # Pairs that the signal plan keeps apart: only a car still inside at a phase change meets them.
        self.separated: set[Pair] = {(c.lane, c.other) for cs in conflicts.separated.values() for c in cs}
        self.holds: dict[object, list[Hold]] = {}
        self.holders: dict[Pair, list[object]] = defaultdict(list)
        # Vehicle -> when it was first refused at a junction's entry (see Driver.may_enter's turn order).
        self.waiting: dict[object, float] = {}
        self.t = 0.0

    def is_reserved(self, conflict: Conflict) -> bool:
        """Whether ``conflict`` is handled by reservation (both lanes in a reserved junction)."""
        return bool(self.reserved[conflict.lane] and self.reserved[conflict.other])

    def passage(self, lanes: list[int], start: int) -> tuple[int, ...]:
        """The run of reserved-junction lanes of ``lanes`` from index ``start`` on (each lane once)."""
        out: list[int] = []
        for lane in lanes[start:]:
            if not self.reserved[lane] or lane in out:
                break
            out.append(lane)
        return tuple(out)

    def held_lanes(self, vehicle) -> set[int]:
        return {lane for h in self.holds.get(vehicle, ()) for lane in h.lanes}

    def holds_pair(self, vehicle, pair: Pair) -> bool:
        return any(pair in h.pairs for h in self.holds.get(vehicle, ()))

    def blocker(self, vehicle, lanes: tuple[int, ...], beside: int | None = None) -> object | None:
        """A vehicle holding a zone that ``vehicle`` needs to drive ``lanes``, or None; holders of a
        passage through lane ``beside`` do not count (the driver's turn order asks who could go but
        for the traffic of one lane)."""
        for a in lanes:
            for c in self.zones.get(a, ()):
                for other in self.holders.get((c.other, a), ()):
                    if other is not vehicle and (beside is None or beside not in self.held_lanes(other)):
                        return other
        return None

    def reserve(self, vehicle, lanes: tuple[int, ...]) -> None:
        """Take every zone of the passage ``lanes`` for ``vehicle`` (check :meth:`blocker` first)."""
        pairs: dict[Pair, float] = {}
        for a in lanes:
            for c in self.zones.get(a, ()):
                pairs[(a, c.other)] = max(pairs.get((a, c.other), 0.0), c.s_exit)
        self.holds.setdefault(vehicle, []).append(Hold(lanes, pairs, self.t))
        self.waiting.pop(vehicle, None)
        for pair in pairs:
            self.holders[pair].append(vehicle)

    def update(self, vehicles: list, t: float) -> None:
        """Give back the zones that their holders have cleared, and everything of vehicles gone.

        ``vehicles`` have a ``path`` (:class:`~php_cli.world.driver.LanePath`), ``LENGTH`` [m]
        and ``speed`` [m/s]; ``t`` is the episode time [s].
        """
        self.t = t
        present = set(map(id, vehicles))
        for vehicle in list(self.waiting):
            if id(vehicle) not in present or self.reserved[vehicle.path.lanes[0]]:
                del self.waiting[vehicle]  # gone, or inside a junction (entered without a reservation)
        for vehicle in list(self.holds):
            if id(vehicle) not in present:
                self._drop(vehicle, list(self.holds[vehicle]))
                continue
            path = vehicle.path
            here = path.lanes[0]
            rear = path.s - vehicle.LENGTH / 2 - RELEASE_MARGIN
            done = []
            for h in self.holds[vehicle]:
                if here in h.lanes:
                    passed = set(h.lanes[: h.lanes.index(here)])
                    gone = [p for p, end in h.pairs.items() if p[0] in passed or (p[0] == here and rear > end)]
                elif h.lanes[0] in path.lanes:  # not entered yet
                    standing = vehicle.speed < STANDING_SPEED and t - h.since >= STANDING_RELEASE
                    gone = list(h.pairs) if standing else []
                else:  # through the junction
                    gone = list(h.pairs)
                for p in gone:
                    del h.pairs[p]
                    self.holders[p].remove(vehicle)
                if not h.pairs and here not in h.lanes:
                    done.append(h)
            self._drop(vehicle, done)

    def _drop(self, vehicle, holds: list[Hold]) -> None:
        for h in holds:
            for p in h.pairs:
                self.holders[p].remove(vehicle)
            h.pairs.clear()
            self.holds[vehicle].remove(h)
        if not self.holds[vehicle]:
            del self.holds[vehicle]
