"""The interpreter on hand-built double-edges: Path (Eq. 9), DLF (Eq. 10), lights, speed.

Expected values are worked out by hand from the lane geometry: a straight lane from
x = -20 to 40 m has its 10 cross-sections every 60/9 = 6.67 m (x = 0, 6.67, 13.33, 20, ...
ahead of the ego); the stopping horizon at 10 m/s is 10^2 / (2 * 3) + 5 = 21.67 m ahead of
the front bumper (2.4 m ahead of the ego's centre).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from php_cli.drive.interpreter import InterpreterConfig, interpret
from php_cli.world import geometry as geo
from php_cli.world.scene import SIGNAL_GREEN, SIGNAL_RED, SIGNAL_YELLOW
from tests.drive.helpers import NH, arc, make_label, sections_x, straight

AHEAD = (sections_x() >= 0).astype(np.uint8)  # the sections from the ego on are planned, as the labeller marks them


def test_straight_lane_gives_a_straight_path_on_the_lane_centre():
    traj = interpret(make_label([{"centre": straight(0.8), "plan": AHEAD}]), 5.0)
    assert not traj.stop and traj.reason == ""
    np.testing.assert_allclose(traj.path[:, 1], 0.8, atol=1e-6)
    np.testing.assert_allclose(np.diff(traj.path[:, 0]), 1.0, atol=1e-6)  # ordered ahead, every 1 m
    np.testing.assert_allclose(traj.path[0], [0.0, 0.8], atol=1e-6)  # from the ego's foot on the path
    assert traj.path[-1, 0] == pytest.approx(40.0)  # to the last planned section
    assert traj.speed == pytest.approx(10.0 * 0.9)  # the limit times speed_factor, no curve


def test_only_planned_sections_of_valid_lanes_make_the_path():
    label = make_label(
        [{"centre": straight(0.0), "plan": AHEAD}, {"centre": straight(3.5), "plan": 0}, {"centre": straight(-3.5)}]
    )
    label.valid[2] = False  # a padded slot's leftovers never count
    np.testing.assert_allclose(interpret(label, 5.0).path[:, 1], 0.0, atol=1e-6)


def test_a_turning_path_is_ordered_along_the_turn():
    # A 180-degree left turn of radius 12 m: x rises then falls, so sorting by x would interleave the two halves.
    radius = 12.0
    traj = interpret(make_label([{"centre": arc(radius, 180.0)}]), 3.0)
    angle = np.unwrap(np.arctan2(traj.path[:, 0], radius - traj.path[:, 1]))  # around the centre (0, 12)
    assert np.all(np.diff(angle) > 0)
    assert angle[-1] == pytest.approx(math.pi, abs=0.05)
    np.testing.assert_allclose(np.hypot(traj.path[:, 0], traj.path[:, 1] - radius), radius, atol=0.4)
    steps = np.linalg.norm(np.diff(traj.path, axis=0), axis=1)
    np.testing.assert_allclose(steps[:-1], 1.0, atol=0.01)  # chords of 1 m arcs; the last one is what remains
    assert 0 < steps[-1] <= 1.0 + 1e-9
    # speed for 2.5 m/s^2 of lateral acceleration on a 12 m radius: sqrt(2.5 * 12) = 5.48 m/s
    assert traj.speed == pytest.approx(math.sqrt(2.5 * radius), rel=0.15)


def test_a_lane_change_path_runs_from_the_old_lane_to_the_new():
    x = sections_x()
    old = ((x >= 0) & (x <= 14)).astype(np.uint8)
    new = (x >= 19).astype(np.uint8)
    traj = interpret(make_label([{"centre": straight(0.0), "plan": old}, {"centre": straight(3.5), "plan": new}]), 5.0)
    assert np.all(np.diff(traj.path[:, 0]) > 0)
    assert traj.path[0, 1] == pytest.approx(0.0, abs=0.05)
    assert traj.path[-1, 1] == pytest.approx(3.5, abs=0.05)


@pytest.mark.parametrize(
    ("occupied", "speed", "stops"),
    [
        (6, 10.0, True),  # section at x = 20: rear estimate 13.33 (the free one before), 10.9 m ahead of the front
        (9, 10.0, False),  # x = 40: rear estimate 33.3, 30.9 m ahead, beyond the 21.67 m horizon
        (9, 20.0, True),  # at 20 m/s the horizon is 400 / 6 + 5 = 71.7 m
    ],
)
def test_an_occupied_planned_section_stops_inside_the_horizon_only(occupied, speed, stops):
    occ = np.ones(NH, np.uint8)
    occ[occupied] = 0
    traj = interpret(make_label([{"centre": straight(0.0), "plan": AHEAD, "occ": occ}]), speed)
    assert traj.stop is stops
    assert traj.reason == ("occupied" if stops else "")


def test_the_stop_point_is_before_the_last_free_section():
    occ = np.ones(NH, np.uint8)
    occ[6] = 0  # x = 20; free at 13.33: the centre stops 13.33 - 2.4 (front) - 1.5 (standoff) = 9.43 m ahead
    traj = interpret(make_label([{"centre": straight(0.0), "plan": AHEAD, "occ": occ}]), 10.0)
    assert traj.stop_distance == pytest.approx(40.0 / 3 - 2.4 - 1.5, abs=1e-6)


def test_dlf_ignores_occupancy_on_opposite_direction_lanes():
    occ = np.ones(NH, np.uint8)
    occ[5] = 0  # x = 13.3, well inside the horizon
    label = make_label([{"centre": straight(0.0), "plan": AHEAD, "occ": occ, "dir": 0}])
    assert not interpret(label, 10.0, dlf=True).stop
    assert interpret(label, 10.0, dlf=False).reason == "occupied"  # the plain Eq. 10 has no direction filter


def test_without_dlf_any_occupied_planned_section_stops_however_far():
    occ = np.ones(NH, np.uint8)
    occ[9] = 0
    label = make_label([{"centre": straight(0.0), "plan": AHEAD, "occ": occ}])
    assert not interpret(label, 10.0, dlf=True).stop
    assert interpret(label, 10.0, dlf=False).stop


def test_occupied_sections_that_are_not_planned_never_stop():
    occ = np.zeros(NH, np.uint8)
    label = make_label([{"centre": straight(0.0), "plan": AHEAD}, {"centre": straight(3.5), "plan": 0, "occ": occ}])
    assert not interpret(label, 10.0, dlf=False).stop


def test_one_planned_point_or_none_stops():
    one = np.zeros(NH, np.uint8)
    one[5] = 1
    for plan in (one, np.zeros(NH, np.uint8)):
        traj = interpret(make_label([{"centre": straight(0.0), "plan": plan}]), 5.0)
        assert traj.stop and traj.reason == "short_path"
        assert len(traj.path) >= 2  # something to hold the wheel straight on while braking


def _junction(signal: int) -> object:
    # Approach lane x in [-20, 20] (sections every 4.44 m, the last at 20), junction lane x in [20, 40].
    approach = (np.linspace(-20, 20, NH) >= 0).astype(np.uint8)
    return make_label(
        [
            {"centre": straight(0.0, -20.0, 20.0), "plan": approach},
            {"centre": straight(0.0, 20.0, 40.0), "int": 1},
        ],
        signal=signal,
    )


def test_a_red_light_stops_at_the_line():
    traj = interpret(_junction(SIGNAL_RED), 10.0)
    assert traj.stop and traj.reason == "red_light"
    assert traj.stop_distance == pytest.approx(20.0 - 2.4 - 0.5)  # the line at x = 20, front 0.5 m before it


def test_a_green_light_does_not_stop():
    assert not interpret(_junction(SIGNAL_GREEN), 10.0).stop


def test_a_yellow_stops_only_when_the_car_can_stop_before_the_line():
    # Room 17.1 m: from 10 m/s that needs 100 / 34.2 = 2.9 m/s^2 (<= 4: stop); from 15 m/s 6.6 m/s^2 (go on).
    assert interpret(_junction(SIGNAL_YELLOW), 10.0).reason == "yellow_light"
    assert not interpret(_junction(SIGNAL_YELLOW), 15.0).stop


def test_a_red_light_behind_the_front_bumper_does_not_stop():
    label = _junction(SIGNAL_RED)
    label.points[..., 0] -= 19.0  # the line now 1 m ahead of the ego's centre, behind its front
    assert not interpret(label, 5.0).stop


def test_the_stopping_horizon_has_its_units():
    from php_cli.drive.interpreter import stopping_horizon

    cfg = InterpreterConfig(a_comfort=2.0, horizon_margin=3.0)
    assert stopping_horizon(8.0, cfg) == pytest.approx(64 / 4 + 3)


def _junction_at(line: float, approach_from: float = -20.0, junction_first: bool = True) -> object:
    """A red light at a line ``line`` m ahead of the ego's centre: an approach lane from ``approach_from``
    to the line (planned from the ego on) and a 20 m junction lane from it. ``junction_first`` puts
    the junction lane in the label's first slot, so that of the two sections on the line (the
    approach's last, the junction's first, duplicates of each other) the chain keeps the junction's."""
    approach = {
        "centre": straight(0.0, approach_from, line),
        "plan": (np.linspace(approach_from, line, NH) >= 0).astype(np.uint8),
    }
    junction = {"centre": straight(0.0, line, line + 20.0), "int": 1}
    return make_label([junction, approach] if junction_first else [approach, junction], signal=SIGNAL_RED)


@pytest.mark.parametrize("junction_first", [True, False])
def test_a_red_light_stops_at_the_line_whichever_duplicate_section_the_chain_keeps(junction_first):
    # Line 12 m ahead of the front (14.4 m ahead of the centre): the centre stops 14.4 - 2.4 - 0.5 = 11.5 m on.
    # Placing the line at the approach section before the chain's first junction one put it at
    # x = 10.58 (approach sections every 34.4 / 9 = 3.82 m) when the chain kept the junction's duplicate.
    traj = interpret(_junction_at(14.4, junction_first=junction_first), 10.0)
    assert traj.stop and traj.reason == "red_light"
    assert traj.stop_distance == pytest.approx(14.4 - 2.4 - 0.5, abs=1e-6)


def test_a_red_light_stops_when_the_line_is_the_first_planned_section():
    # Approach sections every 54 / 9 = 6 m from x = -50: the one before the line lies at x = -2, more than
    # start_behind (1 m) behind the ego, so the chain starts on the line, on the junction's duplicate.
    # The line 4 m ahead, the front 1.6 m before it: stop 4 - 2.4 - 0.5 = 1.1 m on. Before, no stop at all.
    traj = interpret(_junction_at(4.0, approach_from=-50.0), 5.0)
    assert traj.reason == "red_light"
    assert traj.stop_distance == pytest.approx(1.1, abs=1e-6)


def test_a_red_light_for_the_next_junction_does_not_stop_the_car_inside_this_one():
    # The ego in a junction lane from x = -10 to 3 (sections every 13 / 9 = 1.44 m, its first behind the
    # ego, so not planned), its exit lane from x = 3: the exit is no line, whatever the signal says.
    x = np.linspace(-10.0, 3.0, NH)
    label = make_label(
        [
            {"centre": straight(0.0, -10.0, 3.0), "int": 1, "plan": (x >= 0).astype(np.uint8)},
            {"centre": straight(0.0, 3.0, 40.0)},
        ],
        signal=SIGNAL_RED,
    )
    assert not interpret(label, 8.0).stop


def test_sections_far_apart_on_a_ring_chain_along_it():
    # A 15 m ring lane whose 10 sections lie 12 m apart (108 m of lane over 412 degrees; the first 6 planned,
    # 229 degrees). Each chord turns 46 degrees from the last: measured along the last link the next
    # section lay 8.3 m ahead and 8.6 m aside, a cost of hypot(8.3, 2 * 8.6) = 19 m over the 14 m link,
    # and the chain stopped at its first point (a short_path stop). Along the bisector of the two
    # sections' directions the chord has no lateral offset.
    radius = 15.0
    plan = (np.arange(NH) < 6).astype(np.uint8)
    traj = interpret(make_label([{"centre": arc(radius, np.rad2deg(108.0 / radius)), "plan": plan}]), 5.0)
    assert not traj.stop
    length = geo.cumulative_length(traj.path)[-1]
    assert length == pytest.approx(60.0, abs=1.0)  # along the ring to the last planned section at 60 m of arc
    # On the ring, not on its chords (which cut 15 (1 - cos 23 deg) = 1.2 m inside it).
    np.testing.assert_allclose(np.hypot(traj.path[:, 0], traj.path[:, 1] - radius), radius, atol=0.35)


def test_the_route_end_beyond_the_last_planned_section_is_driven_to():
    # The route ends at x = 6 on a lane with sections every 6.67 m: only the one at x = 0 is planned.
    # Eq. 10's one-point path stopped the car there, 6 m short of the end (a route completes 3 m before
    # it). The target point, 6 m ahead, is the route's end (others lie 10 m ahead or more): the path
    # goes on to it.
    label = make_label([{"centre": straight(0.0), "plan": (np.abs(sections_x()) < 1e-6).astype(np.uint8)}])
    label.target_point = np.array([6.0, 0.0], np.float32)
    traj = interpret(label, 5.0)
    assert not traj.stop
    np.testing.assert_allclose(traj.path[-1], [6.0, 0.0], atol=1e-6)
    label.target_point = np.array([30.0, 0.0], np.float32)  # a waypoint on the way: Eq. 10 stops as before
    assert interpret(label, 5.0).reason == "short_path"


def test_a_one_point_path_is_driven_up_to_the_point():
    # One planned section at x = 6.67: the front stops at it, the centre 6.67 - 2.4 = 4.27 m on, and the
    # speed profile is the lane's (0.9 * 10 m/s), so the MPC brakes to that point instead of standing
    # still short of it (a zero profile held the car 2.2 m before its stop point for good).
    one = np.zeros(NH, np.uint8)
    one[4] = 1
    traj = interpret(make_label([{"centre": straight(0.0), "plan": one}]), 5.0)
    assert traj.reason == "short_path"
    assert traj.stop_distance == pytest.approx(20.0 / 3 - 2.4, abs=1e-6)
    np.testing.assert_allclose(traj.speed_profile, 9.0)


@pytest.mark.parametrize(
    ("car", "reason"),
    [
        (3, "lane_change"),  # beside the ego (x = 0): wait at the change's start
        (2, "lane_change"),  # x = -6.67, within the 10 m behind the ego
        (1, ""),  # x = -13.3, beyond them
    ],
)
def test_a_lane_change_waits_while_a_car_is_beside_the_ego_on_the_target_lane(car, reason):
    # The lane change of the test above, to the right lane. The car beside the ego occupies no planned
    # section (the path reaches the target lane at x = 20, ahead of it), so Eq. 10 alone drove into its
    # side. The change starts at the old lane's last planned section, x = 13.33: the centre waits there.
    x = sections_x()
    occ = np.ones(NH, np.uint8)
    occ[car] = 0
    label = make_label(
        [
            {"centre": straight(0.0), "plan": ((x >= 0) & (x <= 14)).astype(np.uint8)},
            {"centre": straight(-3.5), "plan": (x >= 19).astype(np.uint8), "occ": occ},
        ]
    )
    traj = interpret(label, 5.0)
    assert traj.reason == reason
    if reason:
        assert traj.stop_distance == pytest.approx(40.0 / 3, abs=0.1)  # arc length on the smoothed S-curve
    assert interpret(label, 5.0, dlf=False).reason == ""  # row C: Eq. 10 as the paper writes it


@pytest.mark.parametrize(
    ("car", "speed", "reason"),
    [
        (2, 10.0, "crossing"),  # y = -11.1, on its way to the crossing: stop before it
        (4, 10.0, "crossing"),  # y = -2.2, in it (not on a planned section)
        (8, 10.0, ""),  # y = 15.6, across already
        (2, 5.0, ""),  # the crossing's start, 17.6 m ahead of the front, lies beyond the 9.17 m horizon at 5 m/s
    ],
)
def test_a_car_on_a_junction_lane_that_crosses_the_path_stops_the_car_before_the_crossing(car, speed, reason):
    # A junction lane along +y at x = 20 (y from -20 to 20, sections every 40/9 = 4.44 m, k = 2 at
    # y = -11.1, k = 8 at y = 15.6) crosses the planned lane. Its centre lies within 2.5 m of the path
    # for |y| <= 2.5 (up to k = 22.5 / 4.44 = 5.06), all at arc length 20: the car's front stops
    # 1.5 m (standoff) + 2.5 m (a crossing car's half length) before it, its centre at
    # 20 - 2.4 - 1.5 - 2.5 = 13.6. Eq. 10 sees that car only once it covers a planned section (long-002).
    occ = np.ones(NH, np.uint8)
    occ[car] = 0
    cross = {"centre": [[20.0, -20.0], [20.0, 20.0]], "int": 1, "dir": 0, "plan": 0, "occ": occ}
    label = make_label([{"centre": straight(0.0), "plan": AHEAD}, cross])
    traj = interpret(label, speed)
    assert traj.reason == reason
    if reason:
        assert traj.stop_distance == pytest.approx(13.6, abs=1e-6)
    assert interpret(label, speed, dlf=False).reason == ""  # row C: Eq. 10 as the paper writes it
    cross["plan"] = (np.linspace(-20, 20, NH) >= 0).astype(np.uint8)  # a route lane: Eq. 10's own business
    assert interpret(make_label([{"centre": straight(0.0), "plan": AHEAD}, cross]), speed).reason == ""


@pytest.mark.parametrize(("car", "reason"), [(3, "lane_change"), (1, "")])
def test_a_chain_that_starts_on_the_lane_beside_the_ego_is_a_lane_change_from_where_the_ego_is(car, reason):
    # The plan has left the ego's lane (y = 0, no planned section) for the left one (y = 3.5) from
    # x = 6.67 on, as when the route's change lies behind the ego's progress (routes42-028, where the
    # car steered into the car beside it). The first section lies 3.5 m across from the ego along
    # the bisector of the two headings (+x): a change, waited for at the ego (stop distance 0) while
    # the target lane has a car from 10 m behind the ego to that section (x = 0 is; x = -13.3 is not).
    x = sections_x()
    occ = np.ones(NH, np.uint8)
    occ[car] = 0
    label = make_label(
        [{"centre": straight(0.0), "plan": 0}, {"centre": straight(3.5), "plan": (x >= 6).astype(np.uint8), "occ": occ}]
    )
    traj = interpret(label, 5.0)
    assert (traj.reason, traj.stop_distance) == ((reason, 0.0) if reason else ("", math.inf))


def test_the_first_section_of_a_turn_is_not_a_lane_change():
    # A left turn of radius 10 m over 180 degrees: sections every 31.4 / 9 = 3.49 m (0.349 rad). The
    # first planned one, k = 2 at (6.43, 2.34), lies 2.34 m left of the ego's heading but on the
    # chord of the arc, which is the bisector of the two headings: 0 m across, no change, and the
    # car at k = 1 (on no planned section) does not stop it.
    occ = np.ones(NH, np.uint8)
    occ[1] = 0
    plan = (np.arange(NH) >= 2).astype(np.uint8)
    traj = interpret(make_label([{"centre": arc(10.0, 180.0), "plan": plan, "occ": occ}]), 5.0)
    assert traj.reason == ""


def test_a_junction_lane_that_ends_on_the_path_merges_and_does_not_stop_the_car():
    # The crossing lane of the test above cut at the path: from y = -20 to 0 at x = 20, its end on
    # the path. It merges into the path (its cars become leaders on planned sections); waiting for
    # a stream of them held the car inside a junction, where cars crossing behind its front drove
    # into it (routes42-029). The car at k = 2 (y = -20 + 2 * 20 / 9 = -15.6) does not stop it.
    occ = np.ones(NH, np.uint8)
    occ[2] = 0
    merge = {"centre": [[20.0, -20.0], [20.0, 0.0]], "int": 1, "dir": 0, "plan": 0, "occ": occ}
    assert interpret(make_label([{"centre": straight(0.0), "plan": AHEAD}, merge]), 10.0).reason == ""


def test_a_chain_that_starts_ahead_on_a_curve_is_extended_back_along_the_lane():
    # The labeller plans from the ego's progress on, so the first planned section can lie a section
    # spacing ahead. On the 10 m left turn above, with k = 2 at (6.43, 2.34) the first planned one,
    # the straight extension back along its direction (40 degrees) passes 6.43 sin 40 - 2.34 cos 40
    # = 2.34 m from the ego, and the car steered towards it (long-008, into the car beside). The
    # lane's own sections k = 1 at (10 sin 20, 10 (1 - cos 20)) = (3.42, 0.60) and k = 0 at the ego
    # carry the path back: it starts at the ego and passes within 0.6 m of k = 1 (the 2 m Gaussian
    # smoothing cuts the 10 m curve, 0.49 m here).
    plan = (np.arange(NH) >= 2).astype(np.uint8)
    traj = interpret(make_label([{"centre": arc(10.0, 180.0), "plan": plan}]), 5.0)
    assert np.hypot(*traj.path[0]) < 0.05
    assert np.hypot(*(traj.path - [3.42, 0.60]).T).min() < 0.6


@pytest.mark.parametrize(("car", "reason"), [(7, "occupied"), (8, "")])
def test_a_car_just_past_the_end_of_the_plan_stops_the_car(car, reason):
    # The plan ends at x = 20 (sections k = 3..6 at x = 0 .. 20 planned), as at the route's end; a car
    # past it is on no planned section, and the car drove into the queue standing there (long-005).
    # An occupied section of the planned lane within 8 m past the path's end counts: k = 7 at x = 26.7
    # (6.7 m past) stops the car behind the last free planned section, x = 20, its centre at
    # 20 - 2.4 - 1.5 = 16.1 (17.6 m from the front, within the 21.7 m horizon at 10 m/s); k = 8 at
    # x = 33.3 (13.3 m past) does not.
    x = sections_x()
    occ = np.ones(NH, np.uint8)
    occ[car] = 0
    label = make_label([{"centre": straight(0.0), "plan": ((x >= 0) & (x <= 21)).astype(np.uint8), "occ": occ}])
    traj = interpret(label, 10.0)
    assert traj.reason == reason
    if reason:
        assert traj.stop_distance == pytest.approx(16.1, abs=1e-6)
    assert interpret(label, 10.0, dlf=False).reason == ""


def _prediction(label, plan_prob: np.ndarray):
    """``label`` as the network's prediction, with ``plan_prob`` (nd, np) beside its plan decisions."""
    from dataclasses import fields

    from php_cli.model.prediction import Prediction

    return Prediction(**{f.name: getattr(label, f.name) for f in fields(label)}, plan_prob=plan_prob)


def _plan_prob(label, lanes: dict[int, float]) -> np.ndarray:
    """P(plan) of ``value`` on the sections ahead of the ego (both edges) of each lane in ``lanes``, 0 elsewhere."""
    prob = np.zeros(label.plan.shape, np.float32)
    for i, value in lanes.items():
        prob[i] = value * np.concatenate([AHEAD, AHEAD])
    return prob


def test_the_plan_fallback_reads_plan_again_at_the_lower_cut_off_only_when_the_plan_chains_to_no_path():
    label = make_label([{"centre": straight(0.8), "plan": 0}])
    pred = _prediction(label, _plan_prob(label, {0: 0.35}))  # no section reaches P(plan) 0.5
    assert interpret(pred, 5.0).reason == "short_path"  # off by default: the paper's interpreter
    assert interpret(pred, 5.0, config=InterpreterConfig(plan_fallback=0.4)).reason == "short_path"  # 0.35 < 0.4
    traj = interpret(pred, 5.0, config=InterpreterConfig(plan_fallback=0.3))
    assert not traj.stop and traj.reason == ""
    np.testing.assert_allclose(traj.path[:, 1], 0.8, atol=1e-6)  # on the lane read again
    assert traj.path[-1, 0] == pytest.approx(40.0)
    # Ground truth has no probabilities: the fallback cannot apply.
    assert interpret(label, 5.0, config=InterpreterConfig(plan_fallback=0.3)).reason == "short_path"


def test_the_plan_fallback_leaves_a_plan_that_chains_to_a_path_alone():
    x = sections_x()
    near = ((x >= 0) & (x <= 20)).astype(np.uint8)  # planned up to 20 m ahead
    label = make_label([{"centre": straight(0.0), "plan": near}])
    prob = np.where(np.concatenate([near, near]) > 0, 0.9, 0.35 * np.concatenate([AHEAD, AHEAD]))
    pred = _prediction(label, prob[None].repeat(label.plan.shape[0], 0).astype(np.float32))
    traj = interpret(pred, 5.0, config=InterpreterConfig(plan_fallback=0.3))
    assert traj.path[-1, 0] == pytest.approx(x[x <= 20].max())  # the sections beyond, at 0.35, are not added
