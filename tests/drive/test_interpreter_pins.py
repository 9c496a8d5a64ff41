"""Interpreter behaviours no other test pins (issue 21): a section occupied by either end, the nearer
of two stops, the chain's lateral weight, and the stopping horizon measured from the front bumper.

Expected values are worked out by hand from the lane geometry (see ``test_interpreter``): a
straight lane from x = -20 to 40 m has its 10 cross-sections every 6.67 m (x = 0, 6.67, 13.33,
20, 26.67, ...); the ego's front bumper is 2.4 m ahead of its centre, the standoff 1.5 m, the
stopping horizon ``v^2 / 6 + 5`` m ahead of the front bumper.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from php_cli.drive.interpreter import InterpreterConfig, chain, interpret
from php_cli.world.scene import SIGNAL_RED
from tests.drive.helpers import NH, make_label, sections_x, straight

AHEAD = (sections_x() >= 0).astype(np.uint8)  # the sections from the ego on are planned


@pytest.mark.parametrize("end", ["left", "right"])
def test_a_section_is_occupied_when_either_end_is(end):
    # Only one end of section 6 (x = 20) is occupied: the section is, and the car stops before the
    # free section at x = 13.33: 13.33 - 2.4 - 1.5 = 9.43 m ahead (inside the 21.67 m horizon at 10 m/s).
    label = make_label([{"centre": straight(0.0), "plan": AHEAD}])
    label.occ[0, 6 if end == "left" else NH + 6] = 0
    traj = interpret(label, 10.0)
    assert traj.stop and traj.reason == "occupied"
    assert traj.stop_distance == pytest.approx(40.0 / 3 - 2.4 - 1.5, abs=1e-6)


def _junction_with_a_car(lane: int, k: int):
    """A red light at x = 20 (approach lane x in [-20, 20], sections every 4.44 m, planned from x >= 0;
    junction lane x in [20, 40], sections every 2.22 m) and a car on section ``k`` of ``lane``."""
    approach = (np.linspace(-20, 20, NH) >= 0).astype(np.uint8)
    label = make_label(
        [{"centre": straight(0.0, -20.0, 20.0), "plan": approach}, {"centre": straight(0.0, 20.0, 40.0), "int": 1}],
        signal=SIGNAL_RED,
    )
    label.occ[lane, [k, NH + k]] = 0
    return label


def test_of_two_stops_the_nearer_wins_an_occupied_section_before_the_line():
    # A car on the approach's section 7 (x = 11.11); the free one before it is at x = 6.67:
    # the occupied stop is at 6.67 - 2.4 - 1.5 = 2.77 m, the red light's at 20 - 2.4 - 0.5 = 17.1 m.
    traj = interpret(_junction_with_a_car(0, 7), 10.0)
    assert traj.stop and traj.reason == "occupied"
    assert traj.stop_distance == pytest.approx(20.0 / 3 - 2.4 - 1.5, abs=1e-3)


def test_of_two_stops_the_nearer_wins_the_line_before_an_occupied_section():
    # A car on the junction lane's section 5 (x = 31.11); the free one before it is at x = 28.89:
    # occupied stop at 28.89 - 3.9 = 24.99 m, inside the horizon at 15 m/s (225 / 6 + 5 = 42.5 m
    # ahead of the front; the rear estimate is 26.49 m ahead of it). The red light stops at 17.1 m first.
    traj = interpret(_junction_with_a_car(1, 5), 15.0)
    assert traj.stop and traj.reason == "red_light"
    assert traj.stop_distance == pytest.approx(20.0 - 2.4 - 0.5, abs=1e-3)


@pytest.mark.parametrize(
    ("lateral", "order"),
    [
        # From the ego (0, 0) heading +x: A at (6, 0) costs 6; B at (4, d) costs hypot(4, 2 d).
        (2.0, [0, 1]),  # hypot(4, 4) = 5.66 < 6: B first, then A from B (hypot(2, 2 * 2) = 4.47)
        (2.5, [1]),  # hypot(4, 5) = 6.40 > 6: A first, and B (behind A) is never picked
    ],
)
def test_the_chain_weights_lateral_offsets_twice(lateral, order):
    # Unweighted, B would come first in both cases (4.47 and 4.72 < 6); weighted three times, in neither
    # (hypot(4, 6) = 7.2 > 6): the two cases hold the weight between 1.79 and 2.24.
    points = np.array([[4.0, lateral], [6.0, 0.0]])
    tangents = np.array([[1.0, 0.0], [1.0, 0.0]])
    assert chain(points, tangents, InterpreterConfig()).tolist() == order


def test_the_chain_lateral_term_keeps_the_path_on_the_ego_lane_between_two_planned_lanes():
    # Two planned lanes 2.5 m apart: the ego's (y = 0, sections at x = 0, 6, 12, ...) and one beside it
    # (y = 2.5, sections at x = -2, 4, 10, ...). From each ego-lane section the next one on the ego lane
    # costs 6 and the one beside hypot(4, 2 * 2.5) = 6.40: the chain stays on y = 0. (Without the
    # lateral weight it would cost hypot(4, 2.5) = 4.72 and the chain would zig-zag between the lanes.)
    label = make_label([{"centre": straight(0.0, -6.0, 48.0)}, {"centre": straight(2.5, -8.0, 46.0)}])
    traj = interpret(label, 5.0)
    assert not traj.stop
    np.testing.assert_allclose(traj.path[:, 1], 0.0, atol=1e-6)
    assert traj.path[-1, 0] == pytest.approx(48.0)


@pytest.mark.parametrize(
    ("speed", "stops"),
    [
        # A car on section 7 (x = 26.67), the free section before it at x = 20: 17.6 m ahead of the front.
        (9.0, True),  # horizon 81 / 6 + 5 = 18.5 m >= 17.6 (from the centre, 20 m, it would not stop)
        (8.0, False),  # horizon 64 / 6 + 5 = 15.67 m < 17.6
    ],
)
def test_the_stopping_horizon_is_measured_from_the_front_bumper(speed, stops):
    occ = np.ones(NH, np.uint8)
    occ[7] = 0
    traj = interpret(make_label([{"centre": straight(0.0), "plan": AHEAD, "occ": occ}]), speed)
    assert traj.stop is stops
    if stops:
        assert traj.reason == "occupied"
        assert traj.stop_distance == pytest.approx(20.0 - 2.4 - 1.5, abs=1e-6)
    else:
        assert traj.stop_distance == math.inf
