"""A cycle of the turn order with right of way at a T-junction (route tjunctions 500011 of the
expert benchmark, which ended 'blocked'; mixed 300004 closed the same cycle at another junction).

A, on the major road from the east, waits to turn left into the south arm. C, from the west
turning right into the same arm, arrived after A and stands at its entry: by the turn order A
goes first. B follows C and has right of way over A's left turn. If A gives way to B, nobody
moves: A waits for B, B is queued behind C, and C waits for A. B cannot reach the zone before C
has gone, so A must go.

The turn also counted while the driver who had it stood refused by something else (route
tjunctions 300004, 'blocked' at the minor arm's left turn): the minor road waited for each left
turn of the major road, which was itself waiting for the traffic from the west, and every gap
that let the minor road go went to it; so it counts only while that driver could go but for us.
"""

from __future__ import annotations

from .conftest import add_car, connector, decide, empty_episode


def approach(ep, conn: int, front_to_entry: float, speed: float):
    """A car driving through ``conn``, its front ``front_to_entry`` m short of its entry, at ``speed`` [m/s]."""
    lane = ep.town.lane
    before = lane(conn).predecessors[0]
    return add_car(ep, [before, conn, lane(conn).successors[0]], lane(before).length - front_to_entry - 2.3, speed)


def test_a_driver_waiting_first_goes_before_a_car_queued_behind_the_one_waiting_for_it(t_junction):
    ep = empty_episode(t_junction)
    east_left = connector(t_junction, (12.0, 1.75), (-1.75, -12.0))
    west_right = connector(t_junction, (-12.0, -1.75), (-1.75, -12.0))
    assert ep.conflicts.must_yield(east_left, west_right), "the right turn from the west has way"
    a = approach(ep, east_left, 3.5, 0.0)
    c = approach(ep, west_right, 20.0, 8.0)
    assert decide(ep, a) < float("inf"), "a car with way and a clear path is given way"
    # C has come up to its entry and stops there: A was refused first, so A's turn comes first.
    c.path.s += 16.5
    c.speed = 0.0
    ep.t += 1.0
    assert decide(ep, c) < float("inf") and c not in ep.reservations.holds
    approach(ep, west_right, 15.0, 5.0)  # B closes up behind C
    ep.t += 1.0
    decide(ep, a)
    assert a in ep.reservations.holds, "it gave way to a car queued behind the driver waiting for it"
    assert decide(ep, c) < float("inf") and c not in ep.reservations.holds


def test_the_turn_of_a_driver_refused_by_another_car_does_not_hold_us(t_junction):
    ep = empty_episode(t_junction)
    east_left = connector(t_junction, (12.0, 1.75), (-1.75, -12.0))
    west_right = connector(t_junction, (-12.0, -1.75), (-1.75, -12.0))
    south_left = connector(t_junction, (1.75, -12.0), (-12.0, 1.75))
    assert ep.conflicts.must_yield(south_left, east_left), "the minor road gives way to the left turn"
    a = approach(ep, east_left, 3.5, 0.0)  # the major road's left turn, at its entry
    m = approach(ep, south_left, 3.5, 0.0)  # the minor road's left turn, at its entry
    assert decide(ep, m) < float("inf") and m not in ep.reservations.holds, "A could go: its turn comes first"
    # A car from the west turning right into the south arm comes up: A gives way to it; it does
    # not cross M's way, so M may take the gap it has.
    approach(ep, west_right, 15.0, 8.0)
    ep.t += 1.0
    assert decide(ep, a) < float("inf") and a not in ep.reservations.holds
    decide(ep, m)
    assert m in ep.reservations.holds, "it waited for the turn of a driver refused by a car that does not cross it"
