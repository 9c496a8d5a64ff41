"""Turn order at a roundabout entry with two lanes merging into the ring (route short-017).

Two entry connectors side by side (from the two lanes of one arm) merge into the same ring
lane: their cars reserve the shared merge zone. A driver waiting at its entry is skipped by
the other lane's drivers ("standing: it must reserve first"), so the other lane's cars took
the zone in front of it whatever the right of way, and each follower joined the hold of the
car ahead (any number may hold one pair): a queue on one entry lane starved the other.
"""

from __future__ import annotations

import pytest

from php_cli.world.builder import TownBuilder
from php_cli.world.towns.kit import Layout

from .conftest import add_car, decide, empty_episode


@pytest.fixture(scope="module")
def two_lane_roundabout():
    """A one-lane ring (radius 16 m) with three 2+2 arms, each ending in a U-turn."""
    b = TownBuilder("two_lane_roundabout")
    lay = Layout(b)
    lay.node("R", (0.0, 0.0), "roundabout", 30.0, ring=16.0)
    for name, xy in (("UE", (140.0, 0.0)), ("UN", (0.0, 140.0)), ("UW", (-140.0, 0.0))):
        lay.node(name, xy, "uturn")
        lay.edge("R", name, lanes=2, back=2)
    lay.build()
    return b.build(route_length=(100.0, 200.0))


def twin_entries(ep):
    """(first, second): the two entry connectors merging into one ring lane; ``second`` gives way
    to ``first`` (the lane-id rule: both turn, both minor)."""
    town = ep.town
    for ring in (r for r in town.lanes if r.junction):
        entries = [p for p in ring.predecessors if not town.lane(town.lane(p).predecessors[0]).junction]
        if len(entries) == 2:
            a, b = entries
            return (a, b) if ep.conflicts.must_yield(b, a) else (b, a)
    raise AssertionError("no ring lane with two entries")


def entry_car(ep, entry: int, front_to_entry: float, speed: float):
    """A car on the approach of ``entry``, its front ``front_to_entry`` m short of it, going through."""
    town = ep.town
    approach = town.lane(entry).predecessors[0]
    ring = town.lane(entry).successors[0]
    lanes = [approach, entry, ring]
    while town.lane(lanes[-1]).junction:  # leave at the first exit
        succ = town.lane(lanes[-1]).successors
        lanes.append(next((s for s in succ if not town.lane(town.lane(s).successors[0]).junction), succ[0]))
    return add_car(ep, lanes, town.lane(approach).length - front_to_entry - 2.3, speed)


def holds(ep, car) -> bool:
    return car in ep.reservations.holds


def test_a_driver_waiting_with_right_of_way_is_not_overtaken_at_the_merge_of_twin_entries(two_lane_roundabout):
    ep = empty_episode(two_lane_roundabout)
    first, second = twin_entries(ep)
    waiting = entry_car(ep, first, 3.5, 0.0)  # stands at its entry (it was held by ring traffic)
    other = entry_car(ep, second, 5.0, 3.0)  # arrives beside it, at its reserve point
    decide(ep, other)
    assert not holds(ep, other), "the car giving way reserved past the standing driver with right of way"
    decide(ep, waiting)
    assert holds(ep, waiting)


def test_a_queue_on_one_entry_lane_does_not_starve_the_twin_lane(two_lane_roundabout):
    ep = empty_episode(two_lane_roundabout)
    first, second = twin_entries(ep)
    # A car of the lane with right of way is through its entry, holding the merge zone; the
    # twin lane's driver is refused and waits; then the next car of the first lane arrives.
    ahead = entry_car(ep, first, -6.0, 4.0)
    assert decide(ep, ahead) == float("inf") and holds(ep, ahead)
    waiting = entry_car(ep, second, 3.5, 0.0)
    assert decide(ep, waiting) < float("inf") and not holds(ep, waiting)
    ep.t += 1.0
    follower = entry_car(ep, first, 5.0, 3.0)
    decide(ep, follower)
    assert not holds(ep, follower), "the follower joined the hold in front of the driver waiting beside it"
    # The follower stops at its entry; once the first car has left the zone, the driver that
    # waited first goes, and the follower waits for it.
    follower.speed = 0.0
    ahead.path.lanes = ahead.path.lanes[2:]
    ahead.path.s = 5.0
    ep.t += 1.0
    decide(ep, waiting)
    assert holds(ep, waiting)
    decide(ep, follower)
    assert not holds(ep, follower)


def test_the_queue_behind_a_driver_that_waits_for_us_does_not_hold_us(two_lane_roundabout):
    """A cycle of the turn order (routes tjunctions 500011 and mixed 300004 of the expert benchmark):
    the driver of the first lane waits for the twin lane's driver, who waited first; that one gave
    way to the first lane's moving follower, queued behind the waiting driver: nobody went until
    the follower stood still, and each car arriving at the end of the queue closed the wait again."""
    ep = empty_episode(two_lane_roundabout)
    first, second = twin_entries(ep)
    ahead = entry_car(ep, first, -6.0, 4.0)
    assert decide(ep, ahead) == float("inf") and holds(ep, ahead)
    waiting = entry_car(ep, second, 3.5, 0.0)  # refused while `ahead` holds the merge zone
    assert decide(ep, waiting) < float("inf") and not holds(ep, waiting)
    ep.t += 1.0
    follower = entry_car(ep, first, 3.5, 0.0)  # stands at its entry: its turn comes after `waiting`
    decide(ep, follower)
    assert not holds(ep, follower)
    entry_car(ep, first, 12.0, 3.0)  # closes up behind `follower`, heading for the same zone
    ahead.path.lanes = ahead.path.lanes[2:]
    ahead.path.s = 5.0
    ep.t += 1.0
    decide(ep, waiting)
    assert holds(ep, waiting), "it gave way to a car that cannot pass the driver waiting for it"
    decide(ep, follower)
    assert not holds(ep, follower)
