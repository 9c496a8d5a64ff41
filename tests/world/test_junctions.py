"""Junctions entered by reservation: no gridlock, no merge into ring traffic, exclusive zones."""

from __future__ import annotations

import pytest

from php_cli.world.conflicts import conflicts_of
from php_cli.world.driver import LanePath
from php_cli.world.reservations import Reservations
from php_cli.world.routes import RoutePlanner
from php_cli.world.sim import Episode

from .conftest import add_car, connector, empty_episode


def crossing_pairs(ep: Episode) -> list[tuple[object, object]]:
    """Pairs of vehicles whose centres are both inside the zone of one crossing of their lanes.

    Worked out from the conflict geometry (zone start and end on each lane), not from the
    reservations: two bodies in the same crossing zone at once is what reservation prevents.
    """
    cmap = ep.conflicts
    vehicles = [*ep.traffic.cars, ep.ego]
    out = []
    for i, a in enumerate(vehicles):
        for b in vehicles[i + 1 :]:
            for c in cmap.by_lane.get(a.path.lanes[0], ()):
                if c.other == b.path.lanes[0] and not c.merge:
                    if c.s <= a.path.s <= c.s_exit and c.other_s <= b.path.s <= c.other_exit:
                        out.append((a, b))
    return out


def t_triangle(town, offsets: tuple[float, float, float], speed: float = 8.0) -> tuple[Episode, list]:
    """The ego from the south turning left, a car from the east turning left (into the south arm)
    and one from the west going straight: each of the three paths crosses the other two.
    ``offsets`` [m] hold each vehicle back from 30 m before its stop line."""
    south_left = connector(town, (1.75, -12.0), (-12.0, 1.75))
    east_left = connector(town, (12.0, 1.75), (-1.75, -12.0))
    west_straight = connector(town, (-12.0, -1.75), (12.0, -1.75))
    lane = town.lane
    before, after = (lambda c: lane(c).predecessors[0]), (lambda c: lane(c).successors[0])
    start = lane(before(south_left)).length - 30.0 - offsets[0]
    route = RoutePlanner(town).build([before(south_left), south_left, after(south_left)], start, 40.0)
    ep = empty_episode(town, route=route)
    ep.ego.speed = speed
    cars = [
        add_car(ep, [before(c), c, after(c)], lane(before(c)).length - 30.0 - off, speed)
        for c, off in ((east_left, offsets[1]), (west_straight, offsets[2]))
    ]
    return ep, cars


@pytest.mark.parametrize("offsets", [(0.0, 0.0, 0.0), (0.0, 3.0, 6.0), (6.0, 0.0, 3.0), (3.0, 6.0, 0.0)])
def test_three_vehicles_on_crossing_paths_all_get_through_a_t_junction(t_junction, offsets):
    # The gridlock found in `tjunctions`: the ego and two cars each inside a conflict zone on
    # another's path, nobody able to move. Arriving together, they now go one after another.
    ep, cars = t_triangle(t_junction, offsets)
    connectors = [c.path.lanes[1] for c in cars]
    for _ in range(400):
        ep.step()
        assert not crossing_pairs(ep), f"two vehicles inside one crossing zone at t={ep.t:.1f}"
        assert not standing_inside(ep), f"a vehicle stands inside the junction at t={ep.t:.1f}"
        if ep.done:
            break
    assert ep.reason == "completed"
    assert all(lane not in c.path.lanes for c, lane in zip(cars, connectors, strict=True)), "both cars are through"
    assert ep.traffic.crash_events == 0 and sum(ep.monitor.inf.collisions.values()) == 0


def standing_inside(ep: Episode) -> list:
    """Vehicles standing (under 0.3 m/s) with their centre on a junction lane: the start of every
    gridlock, since a vehicle waiting inside is in someone's way."""
    return [v for v in (*ep.traffic.cars, ep.ego) if v.speed < 0.3 and ep.town.lane(v.path.lanes[0]).junction]


def test_a_roundabout_entry_waits_for_the_ring_car(small_roundabout):
    town = small_roundabout
    # The east arm's entry (westbound lane, north side of the road) merges into the ring, which
    # runs counter-clockwise: ring cars arrive from the south, on the ring lane ending there.
    entry = connector(town, (26.0, 1.75), (12.2, 6.9))
    ring_in = town.lane(entry).successors[0]
    ring_before = next(r.id for r in town.lanes if ring_in in r.successors and r.id != entry)
    ring_back = town.lane(ring_before).predecessors[0]
    approach = town.lane(entry).predecessors[0]
    exit_north = next(s for s in town.lane(ring_in).successors if not town.lane(town.lane(s).successors[0]).junction)
    route = RoutePlanner(town).build(
        [approach, entry, ring_in, exit_north, town.lane(exit_north).successors[0]],
        town.lane(approach).length - 25.0,
        10.0,
    )
    ep = empty_episode(town, route=route)
    ep.ego.speed = 6.0
    # Both reach the merge about 6 s from now: the ring has way.
    ring = add_car(ep, [ring_back, ring_before, ring_in, town.lane(ring_in).successors[0]], 0.0, 7.0)
    merge = next(c for c in ep.conflicts.by_lane[entry] if c.other == ring_before and c.merge)
    ring_through_first = None
    for _ in range(300):
        ep.step()
        if ring_through_first is None and ep.ego.path.lanes[0] == entry and ep.ego.path.s > merge.s:
            ring_through_first = ring_before not in ring.path.lanes
        assert not standing_inside(ep)
        if ep.done:
            break
    assert ring_through_first, "the ego reached the merge zone only once the ring car had left it"
    assert ep.traffic.crash_events == 0 and sum(ep.monitor.inf.collisions.values()) == 0
    assert ep.reason == "completed"


class Body:
    """What the reservations look at: a lane path, a length and a speed."""

    LENGTH = 4.6

    def __init__(self, lanes: list[int], s: float, speed: float = 5.0) -> None:
        self.path = LanePath(lanes, s)
        self.speed = speed


def test_a_reserved_crossing_zone_is_exclusive_until_the_holders_rear_has_left_it(t_junction):
    town = t_junction
    south_left = connector(town, (1.75, -12.0), (-12.0, 1.75))
    east_left = connector(town, (12.0, 1.75), (-1.75, -12.0))
    res = Reservations(town, conflicts_of(town))
    zone = next(c for c in conflicts_of(town).by_lane[east_left] if c.other == south_left)
    a = Body([east_left, town.lane(east_left).successors[0]], 1.0)
    follower = Body([town.lane(east_left).predecessors[0], east_left], 5.0)
    b = Body([town.lane(south_left).predecessors[0], south_left], 5.0)
    res.reserve(a, (east_left,))
    assert res.blocker(b, (south_left,)) is a
    assert res.blocker(follower, (east_left,)) is None, "a car behind on the same lane may follow"
    a.path.s = zone.s_exit + a.LENGTH / 2 - 0.5  # the rear still 0.5 m inside the zone
    res.update([a, b, follower], t=1.0)
    assert res.blocker(b, (south_left,)) is a
    a.path.s = zone.s_exit + a.LENGTH / 2 + 2.0
    res.update([a, b, follower], t=1.1)
    assert res.blocker(b, (south_left,)) is None
    # A reservation made before the entry is given back after standing there for 2 s, and
    # everything of a vehicle that has gone.
    res.reserve(b, (south_left,))
    b.speed = 0.0
    res.update([a, b], t=2.0)
    assert res.blocker(a, (east_left,)) is b
    res.update([a, b], t=4.2)
    assert res.blocker(a, (east_left,)) is None
    res.reserve(b, (south_left,))
    res.update([a], t=4.3)
    assert res.blocker(a, (east_left,)) is None and b not in res.holds
