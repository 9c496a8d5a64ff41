"""Each infraction detector on a constructed scene."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from highway_env.vehicle.objects import Obstacle

from php_cli.world.driver import DriverParams, LanePath
from php_cli.world.expert import EgoVehicle
from php_cli.world.infractions import PENALTY, InfractionMonitor, Infractions
from php_cli.world.pedestrians import Pedestrian
from php_cli.world.routes import Route, RoutePlanner
from php_cli.world.scene import SIGNAL_GREEN, SIGNAL_RED, SIGNAL_YELLOW
from php_cli.world.town import SignalHead
from php_cli.world.traffic import Car
from tests.world.conftest import empty_episode, place


def straight_lane(town):
    """A long non-junction lane of the town and a point 40 m along it."""
    rec = max((r for r in town.lanes if not r.junction), key=lambda r: r.length)
    return rec, rec.lane.position(40.0, 0.0), rec.lane.heading_at(40.0)


def test_collision_kinds_and_repeat_window(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    car = Car(ep.road, small_grid, LanePath([rec.id], 42.0), speed=0.0, params=DriverParams())
    walker = Pedestrian(ep.road, xy + np.array([0.5, 0.0]), xy + np.array([10.0, 0.0]), 1.0, None)
    post = Obstacle(ep.road, xy + np.array([-1.0, 0.5]))
    assert mon.check_collisions(ep.ego, [car, walker, post], t=0.0) == ["vehicle", "pedestrian", "static"]
    assert mon.inf.collisions == {"vehicle": 1, "pedestrian": 1, "static": 1}
    # The same actors again within the window count once.
    assert mon.check_collisions(ep.ego, [car, walker, post], t=1.0) == []
    # Touching on every step keeps renewing the window: one collision however long it lasts.
    for k in range(1, 80):
        assert mon.check_collisions(ep.ego, [car], t=1.0 + 0.1 * k) == []
    # The walker again 4.5 s after its last touch (t = 1): still the same collision (5 s window).
    assert mon.check_collisions(ep.ego, [walker], t=5.5) == []
    # The car again 5.05 s after its last touch (t = 8.9): a second collision.
    assert mon.check_collisions(ep.ego, [car], t=8.9 + 5.05) == ["vehicle"]
    assert mon.inf.collisions["vehicle"] == 2


def test_no_collision_when_apart(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    car = Car(ep.road, small_grid, LanePath([rec.id], 40.0 + 5.0), speed=0.0, params=DriverParams())  # 0.2 m gap
    assert mon.check_collisions(ep.ego, [car], t=0.0) == []


def front_path(head, lateral: float = 0.0, reverse: bool = False) -> list[np.ndarray]:
    """Front-bumper points in 1 m steps from 2.5 m before ``head``'s stop line to 3.5 m beyond it,
    ``lateral`` metres left of the line's centre; ``reverse``: from beyond to before."""
    along = np.array([np.cos(head.heading), np.sin(head.heading)])  # the approach's driving direction
    left = np.array([-along[1], along[0]])
    fronts = [head.position + lateral * left + (k - 2.5) * along for k in range(7)]
    return fronts[::-1] if reverse else fronts


def drive_fronts(town, route, ego, lights, fronts, heading: float) -> int:
    """Red lights counted while ``ego``, facing ``heading``, moves its front bumper through ``fronts``."""
    facing = np.array([np.cos(heading), np.sin(heading)])
    half = ego.LENGTH / 2
    place(ego, fronts[0] - half * facing, heading, speed=5.0)
    mon = InfractionMonitor(town, route, ego)
    for k, front in enumerate(fronts[1:], start=1):
        place(ego, front - half * facing, heading, speed=5.0)
        mon.check_red_light(ego, lights, t=0.1 * k)
    return mon.inf.red_light


def drive_across(
    town,
    state: int,
    lateral: float = 0.0,
    reverse: bool = False,
    head: int = 0,
    others: int = SIGNAL_GREEN,
    yaw_deg: float = 0.0,
) -> int:
    """Red lights counted while the ego's front bumper drives straight across ``head``'s stop line.

    The front follows :func:`front_path`. ``reverse``: the ego faces the other way and crosses
    from beyond to before (driving the approach the wrong way). ``yaw_deg``: the ego's heading
    is turned this far from the direction its front moves in. Every other head shows ``others``.
    """
    ep = empty_episode(town)
    h = town.signal_heads[head]
    ep.lights.state[:] = others
    ep.lights.state[h.id] = state
    heading = h.heading + (np.pi if reverse else 0.0) + np.radians(yaw_deg)
    return drive_fronts(town, ep.route, ep.ego, ep.lights, front_path(h, lateral, reverse), heading)


def test_red_light_needs_red_a_forward_crossing_and_the_line_itself(small_grid):
    head = small_grid.signal_heads[0]
    assert head.width == 3.5  # one 3.5 m lane: the line reaches 1.75 m either side of its centre
    assert drive_across(small_grid, SIGNAL_RED) == 1
    assert drive_across(small_grid, SIGNAL_GREEN) == 0
    assert drive_across(small_grid, SIGNAL_YELLOW) == 0  # yellow is not red (leaderboard 1.0)
    # Over the stop line the wrong way (from the junction side, facing the approach): not running it.
    assert drive_across(small_grid, SIGNAL_RED, reverse=True) == 0
    # Across the line near its end (1.5 m from the centre) counts; beside it (2.25 m) does not.
    assert drive_across(small_grid, SIGNAL_RED, lateral=1.5) == 1
    assert drive_across(small_grid, SIGNAL_RED, lateral=-1.5) == 1
    assert drive_across(small_grid, SIGNAL_RED, lateral=2.25) == 0
    assert drive_across(small_grid, SIGNAL_RED, lateral=-2.25) == 0


def test_red_light_event_names_the_head(small_grid):
    ep = empty_episode(small_grid)
    head = small_grid.signal_heads[0]
    ep.lights.state[:] = SIGNAL_RED
    along = np.array([np.cos(head.heading), np.sin(head.heading)])
    half = ep.ego.LENGTH / 2
    place(ep.ego, head.position - 0.5 * along - half * along, head.heading)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    place(ep.ego, head.position + 0.5 * along - half * along, head.heading)
    assert mon.check_red_light(ep.ego, ep.lights, t=1.234) is True
    assert mon.inf.events == [{"t": 1.23, "kind": "red_light", "head": head.id}]
    # Standing beyond the line afterwards is no second run.
    assert mon.check_red_light(ep.ego, ep.lights, t=1.5) is False
    assert mon.inf.red_light == 1


def test_off_lane_and_wrong_way(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    # Drive 10 m along the lane: fine.
    for k in range(1, 11):
        place(ep.ego, rec.lane.position(40.0 + k, 0.0), h)
        assert mon.check_lane(ep.ego) == "ok"
    # The same lane, driven against its direction: wrong way (one-lane-each-way road, so the
    # lane to the left runs the other way, but the ego is on this lane's surface only).
    for k in range(1, 6):
        place(ep.ego, rec.lane.position(50.0 - k, 0.0), h + np.pi)
        assert mon.check_lane(ep.ego) == "wrong_way"
    # Far from every lane: off-lane.
    far = np.array(small_grid.network.bounds[1]) + 200.0
    place(ep.ego, far, h)
    assert mon.check_lane(ep.ego) == "off_lane"
    assert np.isclose(mon.inf.wrong_way_m, 5.0, atol=0.05)
    assert mon.inf.off_lane_m > 100.0
    score = mon.inf.score()
    expected = 1.0 - (mon.inf.off_lane_m + mon.inf.wrong_way_m) / mon.inf.driven_m
    assert np.isclose(score, expected)


def test_route_progress_and_deviation(small_grid):
    ep = empty_episode(small_grid, seed=3)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    poly = ep.route.polyline
    for k in range(0, min(80, len(poly)), 5):
        place(ep.ego, poly[k], 0.0)
        mon.update_progress(ep.ego)
    assert 70.0 <= mon.progress <= 80.5
    assert not mon.deviated
    # Jumping back along the route never lowers progress.
    place(ep.ego, poly[10], 0.0)
    mon.update_progress(ep.ego)
    assert mon.progress >= 70.0
    place(ep.ego, poly[80] + np.array([0.0, 45.0]), 0.0)
    mon.update_progress(ep.ego)
    assert mon.deviated


@pytest.mark.parametrize(
    ("kind", "count", "expected"),
    [("pedestrian", 1, 0.50), ("vehicle", 1, 0.60), ("static", 1, 0.65), ("static", 2, 0.4225), ("vehicle", 3, 0.216)],
)
def test_each_collision_penalty(kind, count, expected):
    """CARLA leaderboard 1.0 (docs/evaluation.md): pedestrian 0.50, vehicle 0.60, static 0.65, per collision."""
    inf = Infractions()
    inf.collisions[kind] = count
    assert inf.score() == pytest.approx(expected, abs=1e-12)


def test_red_light_and_lane_penalties():
    assert Infractions().score() == 1.0
    assert Infractions(red_light=1).score() == pytest.approx(0.70)
    assert Infractions(red_light=2).score() == pytest.approx(0.49)
    # x (1 - pct/100) for the share of distance off-lane or wrong-way: 30 of 200 m is 15 %, 50 of 200 m 25 %.
    assert Infractions(off_lane_m=30.0, driven_m=200.0).score() == pytest.approx(0.85)
    assert Infractions(wrong_way_m=30.0, driven_m=200.0).score() == pytest.approx(0.85)
    assert Infractions(off_lane_m=30.0, wrong_way_m=20.0, driven_m=200.0).score() == pytest.approx(0.75)
    assert Infractions(off_lane_m=250.0, driven_m=200.0).score() == 0.0  # at most 100 %
    assert Infractions(off_lane_m=0.0, driven_m=0.0).score() == 1.0  # nothing driven: no lane factor
    assert Infractions(off_lane_m=0.25, driven_m=0.5).score() == pytest.approx(0.5)  # under 1 m driven too


def test_penalties_multiply():
    inf = Infractions(red_light=1, off_lane_m=50.0, driven_m=200.0)
    inf.collisions.update(pedestrian=1, vehicle=1, static=1)
    assert inf.score() == pytest.approx(0.50 * 0.60 * 0.65 * 0.70 * 0.75)  # 0.102375


def test_no_stop_sign_penalty():
    """No town has stop signs (priority junctions and lights instead), so the leaderboard's
    0.80 stop-sign penalty has nothing to detect and is not defined (docs/deviations.md)."""
    assert set(PENALTY) == {"pedestrian", "vehicle", "static", "red_light"}


@pytest.mark.parametrize(("offset_deg", "expected"), [(0, "ok"), (85, "ok"), (-85, "ok"), (95, "wrong_way"),
                                                        (-95, "wrong_way"), (180, "wrong_way")])  # fmt: skip
def test_wrong_way_is_more_than_90_degrees_from_the_lane(small_grid, offset_deg, expected):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, rec.lane.position(38.0, 0.0), h + np.radians(offset_deg))
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    place(ep.ego, xy, h + np.radians(offset_deg))  # 2 m along the lane
    assert mon.check_lane(ep.ego) == expected
    assert mon.inf.wrong_way_m == pytest.approx(2.0 if expected == "wrong_way" else 0.0, abs=1e-3)
    assert mon.inf.off_lane_m == 0.0 and mon.inf.driven_m == pytest.approx(2.0, abs=1e-3)


def test_one_agreeing_lane_under_the_ego_is_enough(small_grid):
    """On the centre line of a 1+1 road both lanes lie under the ego; facing either one is fine."""
    ep = empty_episode(small_grid)
    rec, _xy, h = straight_lane(small_grid)
    boundary = rec.lane.position(40.0, 1.75)  # the opposite lane lies left of this one
    ids, _s, _h = small_grid.network.lanes_under(boundary, margin=0.3)
    assert len(ids) == 2
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    for heading in (h, h + np.pi):
        place(ep.ego, boundary, heading)
        assert mon.check_lane(ep.ego) == "ok"


def test_off_lane_just_beyond_the_margin(small_grid):
    """The ego's centre counts as on the lane up to 0.3 m beyond its edge; the road here is 1+1 lanes."""
    ep = empty_episode(small_grid)
    rec, _xy, h = straight_lane(small_grid)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    place(ep.ego, rec.lane.position(40.0, -1.75 - 0.2), h)  # right edge + 0.2 m
    assert mon.check_lane(ep.ego) == "ok"
    place(ep.ego, rec.lane.position(40.0, -1.75 - 0.5), h)
    assert mon.check_lane(ep.ego) == "off_lane"


def test_lanes_within_matches_a_scan_of_every_segment(small_grid):
    """The grid look-up finds exactly the lanes a scan of all segments finds."""
    net = small_grid.network
    rng = np.random.default_rng(0)
    lo, hi = net.bounds
    for _ in range(100):
        p = rng.uniform(lo - 30.0, hi + 30.0)
        r = float(rng.uniform(1.0, 150.0))
        scan = np.unique(net.seg_lane[np.linalg.norm(net.seg_a - p[None], axis=1) < r])
        assert np.array_equal(net.lanes_within(p, r), scan)


def test_collision_kind_of_each_body(small_grid):
    from php_cli.world.infractions import collision_kind

    ep = empty_episode(small_grid)
    rec, xy, _h = straight_lane(small_grid)
    car = Car(ep.road, small_grid, LanePath([rec.id], 42.0), speed=0.0, params=DriverParams())
    walker = Pedestrian(ep.road, xy, xy + np.array([5.0, 0.0]), 1.0, None)
    assert [collision_kind(o) for o in (car, ep.ego, walker, Obstacle(ep.road, xy))] == [
        "vehicle",
        "vehicle",
        "pedestrian",
        "static",
    ]


def test_blocked_after_90_s_under_0_1_m_per_s(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    place(ep.ego, xy, h, speed=0.09)
    assert mon.check_blocked(ep.ego, t=10.0) is False
    assert mon.check_blocked(ep.ego, t=99.9) is False  # 89.9 s still
    assert mon.check_blocked(ep.ego, t=100.0) is True  # 90 s still: blocked
    # Moving again at 0.1 m/s (not under it) restarts the clock.
    mon.blocked = False
    place(ep.ego, xy, h, speed=0.1)
    assert mon.check_blocked(ep.ego, t=101.0) is False
    place(ep.ego, xy, h, speed=0.0)
    assert mon.check_blocked(ep.ego, t=102.0) is False
    assert mon.check_blocked(ep.ego, t=191.9) is False
    assert mon.check_blocked(ep.ego, t=192.0) is True


@pytest.mark.parametrize(("lateral", "deviated"), [(29.0, False), (31.0, True), (-31.0, True)])
def test_deviation_beyond_30_m_of_the_route(small_grid, lateral, deviated):
    # A route along one straight lane, so that nothing else of it lies near the ego.
    rec = next(r for r in small_grid.lanes if not r.junction and r.length > 80.0
               and abs(np.linalg.norm(r.centre[-1] - r.centre[0]) - r.length) < 0.01)  # fmt: skip
    route = RoutePlanner(small_grid).build([rec.id], 0.0, rec.length)
    ep = empty_episode(small_grid, route=route)
    mon = InfractionMonitor(small_grid, route, ep.ego)
    for s in range(0, 21, 2):  # drive 20 m along it
        place(ep.ego, rec.lane.position(float(s), 0.0), 0.0)
        mon.update_progress(ep.ego)
    assert not mon.deviated and mon.progress == pytest.approx(20.0, abs=0.01)
    place(ep.ego, rec.lane.position(20.0, lateral), 0.0)
    mon.update_progress(ep.ego)
    assert mon.deviated is deviated
    assert mon.progress == pytest.approx(20.0, abs=0.01)  # a step sideways makes no progress


def test_route_completion_in_percent(small_grid):
    ep = empty_episode(small_grid, seed=3)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    assert mon.route_completion() == 0.0
    mon.progress = ep.route.length / 4
    assert mon.route_completion() == pytest.approx(25.0)
    mon.progress = ep.route.length + 3.0
    assert mon.route_completion() == 100.0  # never over 100


def test_non_collidable_bodies_are_never_hit(small_grid):
    """The stop-line walls of red lights lie across lanes; driving through one is no collision."""
    from php_cli.world.lights import StopLine

    ep = empty_episode(small_grid)
    head = small_grid.signal_heads[0]
    place(ep.ego, head.position, head.heading)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    wall = StopLine(ep.road, head)
    assert mon.check_collisions(ep.ego, [wall], t=0.0) == []
    assert mon.inf.collisions == {"vehicle": 0, "pedestrian": 0, "static": 0} and mon.inf.events == []


def test_collision_events_say_when_and_what(small_grid):
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    post = Obstacle(ep.road, xy + np.array([-1.0, 0.5]))
    assert mon.check_collisions(ep.ego, [post], t=12.345) == ["static"]
    assert mon.inf.events == [{"t": 12.35, "kind": "collision_static"}]


def unit(heading: float) -> np.ndarray:
    return np.array([np.cos(heading), np.sin(heading)])


def stub_signals(heads: list[SignalHead], states: list[int]):
    """A town and a light set holding only ``heads``, showing ``states``: stop lines placed by hand."""
    town = SimpleNamespace(signal_heads=list(heads))
    xy = np.array([h.position for h in heads], float).reshape(-1, 2)
    return town, SimpleNamespace(head_xy=xy, state=np.array(states, np.int8))


def stub_ego() -> SimpleNamespace:
    return SimpleNamespace(position=np.zeros(2), heading=0.0, speed=0.0, LENGTH=EgoVehicle.LENGTH)


def hand_route(points) -> Route:
    """A route along ``points`` (vertices 1 m apart, as the planner makes them)."""
    poly = np.asarray(points, float)
    return Route(lanes=[], start_s=0.0, end_s=0.0, polyline=poly, length=float(len(poly) - 1))


STRAIGHT = [(float(x), 0.0) for x in range(101)]  # 100 m along +x


@pytest.mark.parametrize("others", [SIGNAL_GREEN, SIGNAL_YELLOW, SIGNAL_RED])
def test_red_light_on_every_approach_whatever_the_other_heads_show(small_grid, others):
    """A junction's heads lie within 20 m of each other, each facing its own approach: running one
    red counts once, however the heads before it in the list are set or face."""
    for k in range(len(small_grid.signal_heads)):
        assert drive_across(small_grid, SIGNAL_RED, head=k, others=others) == 1
        assert drive_across(small_grid, SIGNAL_GREEN, head=k, others=others) == 0


@pytest.mark.parametrize(("yaw_deg", "expected"), [(70, 1), (-70, 1), (100, 0), (-100, 0)])
def test_red_light_counts_facing_within_90_degrees_of_the_approach(small_grid, yaw_deg, expected):
    """Leaderboard 1.0 counts a crossing whose forward vector has a positive dot product with the
    lane's direction: under 90 degrees from it."""
    assert drive_across(small_grid, SIGNAL_RED, yaw_deg=yaw_deg) == expected


def test_red_light_on_a_diagonal_stop_line():
    """One head on an approach heading 30 degrees (the grid's stop lines all lie on the axes): the
    line runs across the approach, 1.75 m either side of its centre."""
    head = SignalHead(0, 0, [], np.array([10.0, 5.0]), float(np.radians(30.0)), 3.5, 0)
    town, lights = stub_signals([head], [SIGNAL_RED])

    def run(lateral: float = 0.0, reverse: bool = False) -> int:
        heading = head.heading + (np.pi if reverse else 0.0)
        fronts = front_path(head, lateral, reverse)
        return drive_fronts(town, hand_route(STRAIGHT), stub_ego(), lights, fronts, heading)

    assert run() == 1
    assert run(1.5) == 1 and run(-1.5) == 1
    assert run(2.25) == 0 and run(-2.25) == 0
    assert run(reverse=True) == 0


def test_each_red_light_run_counts():
    """Two red stop lines 30 m apart on one road, driven across in 1 m steps: two runs."""
    along = unit(np.radians(30.0))
    heads = [SignalHead(k, k, [], np.array([10.0, 5.0]) + 30.0 * k * along, float(np.radians(30.0)), 3.5, 0)
             for k in range(2)]  # fmt: skip
    town, lights = stub_signals(heads, [SIGNAL_RED, SIGNAL_RED])
    fronts = [heads[0].position + (k - 2.5) * along for k in range(37)]  # to 3.5 m beyond the second line
    assert drive_fronts(town, hand_route(STRAIGHT), stub_ego(), lights, fronts, heads[0].heading) == 2


def test_no_red_light_in_a_town_without_lights(t_junction):
    assert t_junction.signal_heads == []  # one priority junction
    ep = empty_episode(t_junction)
    mon = InfractionMonitor(t_junction, ep.route, ep.ego)
    assert mon.check_red_light(ep.ego, ep.lights, t=0.1) is False
    assert mon.inf.red_light == 0


def test_nose_to_tail_overlap_is_a_collision(small_grid):
    """Ego 4.8 m and car 4.6 m long, one behind the other: centres under 4.7 m apart overlap."""
    ep = empty_episode(small_grid)
    rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    car = Car(ep.road, small_grid, LanePath([rec.id], 40.0), speed=0.0, params=DriverParams())
    place(car, xy + 4.9 * unit(h), h)
    assert mon.check_collisions(ep.ego, [car], t=0.0) == []  # 0.2 m apart
    place(car, xy + 4.5 * unit(h), h)
    assert mon.check_collisions(ep.ego, [car], t=0.0) == ["vehicle"]  # 0.2 m into each other


def test_every_body_is_checked_whatever_comes_before_it(small_grid):
    """A car 50 m off, a non-collidable stop-line wall under the ego and a car 0.2 m short of it come
    first in the list; the post the ego stands on still counts."""
    from php_cli.world.lights import StopLine

    ep = empty_episode(small_grid)
    head = small_grid.signal_heads[0]
    place(ep.ego, head.position, head.heading)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    rec = straight_lane(small_grid)[0]
    far, near = (Car(ep.road, small_grid, LanePath([rec.id], 40.0), speed=0.0, params=DriverParams()) for _ in range(2))
    place(far, head.position + 50.0 * unit(head.heading), head.heading)
    place(near, head.position + 4.9 * unit(head.heading), head.heading)
    post = Obstacle(ep.road, head.position + np.array([-1.0, 0.5]))
    assert mon.check_collisions(ep.ego, [far, StopLine(ep.road, head), near, post], t=0.0) == ["static"]


def test_not_blocked_while_moving(small_grid):
    ep = empty_episode(small_grid)
    _rec, xy, h = straight_lane(small_grid)
    place(ep.ego, xy, h, speed=5.0)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    assert mon.blocked is False
    assert mon.check_blocked(ep.ego, t=200.0) is False


def test_route_completion_of_a_route_under_1_m(small_grid):
    rec = straight_lane(small_grid)[0]
    route = RoutePlanner(small_grid).build([rec.id], 10.0, 10.5)
    assert route.length == pytest.approx(0.5, abs=0.01)
    ep = empty_episode(small_grid, route=route)
    mon = InfractionMonitor(small_grid, route, ep.ego)
    mon.progress = route.length / 2
    assert mon.route_completion() == pytest.approx(50.0)


def test_off_lane_metres_add_up(small_grid):
    ep = empty_episode(small_grid)
    far = np.array(small_grid.network.bounds[1]) + 200.0
    place(ep.ego, far, 0.0)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    for k in range(1, 4):
        place(ep.ego, far + np.array([float(k), 0.0]), 0.0)
        assert mon.check_lane(ep.ego) == "off_lane"
    assert mon.inf.off_lane_m == pytest.approx(3.0) and mon.inf.driven_m == pytest.approx(3.0)


def test_exactly_90_degrees_from_the_lane_is_not_wrong_way(small_grid):
    """Wrong-way is no lane within 90 degrees: at exactly 90 degrees the lane is within."""
    xy = np.array([100.0, -1.75])  # on the east-bound lane between the two junctions
    ids, _s, h = small_grid.network.lanes_under(xy, margin=0.3)
    assert len(ids) == 1 and h[0] == 0.0
    ep = empty_episode(small_grid)
    place(ep.ego, xy, np.pi / 2)
    mon = InfractionMonitor(small_grid, ep.route, ep.ego)
    assert mon.check_lane(ep.ego) == "ok"


def test_progress_looks_30_m_ahead(small_grid):
    """Progress projects onto the route from 5 m behind to 30 m ahead of where it stands."""
    ego = stub_ego()
    mon = InfractionMonitor(small_grid, hand_route(STRAIGHT), ego)
    place(ego, (0.5, 0.0), 0.0)
    assert mon.update_progress(ego) == pytest.approx(0.5)
    place(ego, (31.0, 0.0), 0.0)
    assert mon.update_progress(ego) == pytest.approx(30.0)  # the route up to 0.5 + 30 m: its vertex at 30 m
    assert mon.update_progress(ego) == pytest.approx(31.0)  # caught up on the next step


def test_progress_keeps_to_the_leg_of_a_hairpin_it_is_on(small_grid):
    """Out 60 m along y = 0, 4 m across, back along y = 4 (124 m, vertices 1 m apart): at (12, 3) the
    return leg, 112 m along the route, is nearer than the outward leg, but it is not where the ego is."""
    out = [(float(x), 0.0) for x in range(61)]
    across = [(60.0, float(y)) for y in range(1, 5)]
    back = [(float(x), 4.0) for x in range(59, -1, -1)]
    route = hand_route(out + across + back)
    assert route.length == 124.0
    ego = stub_ego()
    mon = InfractionMonitor(small_grid, route, ego)
    place(ego, (10.0, 0.0), 0.0)
    assert mon.update_progress(ego) == pytest.approx(10.0)
    place(ego, (12.0, 3.0), 0.0)
    assert mon.update_progress(ego) == pytest.approx(12.0)
