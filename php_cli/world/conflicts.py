"""Where lanes conflict: crossing connectors inside a junction and lanes merging into one.

Computed once per town. A :class:`Conflict` says that a vehicle on ``lane`` reaching
``s`` [m] may meet one on ``other`` at ``other_s``; :func:`must_yield` applies the
right-of-way rules (priority, then straight before turning, then lane id) and the
traffic uses it before entering the lane. Connectors of a signalised junction that the
phase plan never lets go together are kept apart, in ``separated``: only the junction
reservations (:mod:`php_cli.world.reservations`) look at them.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import shapely

from php_cli.world import geometry as geo
from php_cli.world.town import Town


@dataclass(frozen=True)
class Conflict:
    """Two lanes whose cars can touch: on ``lane`` between ``s`` and ``s_exit`` [m], on
    ``other`` between ``other_s`` and ``other_exit`` [m] (where the centre lines are closer
    than ``MERGE_CLEARANCE``, i.e. two car bodies could overlap)."""

    lane: int
    s: float  # start of the conflict zone on ``lane`` [m]
    other: int
    other_s: float  # start of the zone on ``other`` [m]
    merge: bool = False  # the lanes merge (share a successor) rather than cross
    s_exit: float = 0.0  # end of the zone on ``lane`` [m]
    other_exit: float = 0.0  # end of the zone on ``other`` [m]


def _turn_angle(rec) -> float:
    h = geo.headings(rec.centre)
    return float(abs(geo.wrap_to_pi(h[-1] - h[0])))


class ConflictMap:
    """All conflicts of a town, by lane."""

    def __init__(self, town: Town) -> None:
        self.town = town
        self.by_lane: dict[int, list[Conflict]] = defaultdict(list)
        # Crossings of connectors in different signal groups of a junction.
        self.separated: dict[int, list[Conflict]] = defaultdict(list)
        recs = town.lanes
        self.turning = np.array([_turn_angle(r) > np.radians(30) for r in recs])
        # Crossings among the connectors of one junction.
        for j in town.junctions:
            ids = list(j.connectors)
            lines = [shapely.LineString(recs[i].centre) for i in ids]
            for a in range(len(ids)):
                for b in range(a + 1, len(ids)):
                    ra, rb = recs[ids[a]], recs[ids[b]]
                    if set(ra.predecessors) & set(rb.predecessors) or set(ra.successors) & set(rb.successors):
                        continue  # diverging or merging: handled below / by following
                    if ids[b] in ra.successors or ids[a] in rb.successors:
                        continue  # one leads into the other: they touch at the joint, nothing crosses
                    if not lines[a].intersects(lines[b]):
                        continue
                    # The zone starts where the bodies could first touch, not at the crossing of
                    # the centre lines: at a shallow angle that is several metres earlier.
                    (sa, ea), (sb, eb) = zone(ra, rb), zone(rb, ra)
                    # Never green together: the phase plan separates them, and only a car still
                    # inside when the lights change can meet the other (see reservations.py).
                    separated = j.kind == "signalised" and self._group(ra) != self._group(rb)
                    self._add(
                        ids[a], sa, ids[b], sb, exits=(ea, eb), into=self.separated if separated else self.by_lane
                    )
        # Merges: lanes sharing a successor meet at their ends.
        preds: dict[int, list[int]] = defaultdict(list)
        for r in recs:
            for s in r.successors:
                preds[s].append(r.id)
        for _succ, ps in preds.items():
            for a in range(len(ps)):
                for b in range(a + 1, len(ps)):
                    sa, sb = merge_point(recs[ps[a]], recs[ps[b]])
                    self._add(ps[a], sa, ps[b], sb, merge=True, exits=(recs[ps[a]].length, recs[ps[b]].length))
        # The merges alone, in by_lane's order: the leader search looks at nothing else.
        self.merging: dict[int, list[Conflict]] = {
            lane: [c for c in cs if c.merge] for lane, cs in self.by_lane.items() if any(c.merge for c in cs)
        }

    def _group(self, rec) -> int | None:
        """Signal group of the approach feeding a connector."""
        for p in rec.predecessors:
            head = self.town.lane(p).signal
            if head is not None:
                return self.town.signal_heads[head].group
        return None

    def _add(
        self,
        a: int,
        sa: float,
        b: int,
        sb: float,
        merge: bool = False,
        exits: tuple[float, float] = (0.0, 0.0),
        into: dict | None = None,
    ) -> None:
        ea, eb = max(exits[0], sa), max(exits[1], sb)
        into = self.by_lane if into is None else into
        into[a].append(Conflict(a, sa, b, sb, merge, ea, eb))
        into[b].append(Conflict(b, sb, a, sa, merge, eb, ea))

    def must_yield(self, lane: int, other: int) -> bool:
        """Right of way between two conflicting lanes: True if ``lane`` gives way."""
        ra, rb = self.town.lane(lane), self.town.lane(other)
        if ra.priority != rb.priority:
            return ra.priority < rb.priority
        ta, tb = bool(self.turning[lane]), bool(self.turning[other])
        if ta != tb:
            return ta  # turning gives way to straight-on
        return lane > other

    def upstream(self, lane: int, distance: float) -> list[tuple[int, float]]:
        """Lanes leading into ``lane`` within ``distance`` m, with the metres from their start to ``lane``'s start."""
        out: list[tuple[int, float]] = []
        frontier = [(lane, 0.0)]
        seen = {lane}
        while frontier:
            cur, off = frontier.pop()
            for p in self.town.lane(cur).predecessors:
                if p in seen:
                    continue
                seen.add(p)
                length = self.town.lane(p).length
                out.append((p, off + length))
                if off + length < distance:
                    frontier.append((p, off + length))
        return out


MERGE_CLEARANCE = 2.6  # lanes whose centres are closer than this overlap for a car [m]


def zone(x, y) -> tuple[float, float]:
    """Arc lengths on ``x`` [m] between which ``x``'s centre is within ``MERGE_CLEARANCE`` of ``y``'s."""
    _s, lat = geo.project(y.centre, x.centre)
    close = np.flatnonzero(np.abs(lat) < MERGE_CLEARANCE)
    cum = geo.cumulative_length(x.centre) * x.length / max(geo.cumulative_length(x.centre)[-1], 1e-9)
    if len(close) == 0:
        return x.length, x.length
    return float(cum[close[0]]), float(cum[close[-1]])


def merge_point(a, b) -> tuple[float, float]:
    """Where two merging lanes start to overlap: the first point of ``a`` (and of ``b``) that lies
    within ``MERGE_CLEARANCE`` of the other's centre; their ends if they only meet there.

    A ramp that runs alongside the lane it joins overlaps it long before the lanes' common end.
    """
    out = []
    for x, y in ((a, b), (b, a)):
        _s, lat = geo.project(y.centre, x.centre)
        close = np.flatnonzero(np.abs(lat) < MERGE_CLEARANCE)
        cum = geo.cumulative_length(x.centre)
        out.append(float(cum[close[0]] * x.length / max(cum[-1], 1e-9)) if len(close) else x.length)
    return out[0], out[1]


def conflicts_of(town: Town) -> ConflictMap:
    """The town's conflict map, built once and kept on the town.

    (Not in a dict keyed by ``id(town)``: ids are reused once a town is garbage collected,
    and a new town would silently get an old town's conflicts.)
    """
    cmap = getattr(town, "_conflicts", None)
    if cmap is None:
        cmap = ConflictMap(town)
        town._conflicts = cmap
    return cmap
