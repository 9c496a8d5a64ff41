"""The interpreter and the MPC on random and degenerate predictions (issue 18, item 8).

A weak network must give a bad driving score, never a traceback: a 50-step ``tiny`` model's
prediction once chained to two points 0.19 m apart that ran back behind the ego's foot, the
path from the foot had one point, and ``php eval`` ended in ``argmin of an empty sequence``.
Here any prediction (random points, lanes that run backward or fold onto themselves, one
point, duplicates, no lanes, all plan = 0, all occupied, coordinates far outside the BEV
range, scores at the cut-off) must give a :class:`Trajectory` that is a path to drive or a
stop, and the MPC on it controls that are finite and inside its bounds.

The arrays are drawn from a seed (hypothesis draws the seed and the kind of each part), as
the network gives them: :meth:`Prediction.from_arrays`, decisions thresholded from
probabilities, lanes valid from the existence cut-off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

from php_cli.drive.interpreter import MIN_PATH_LENGTH, InterpreterConfig, Trajectory, interpret
from php_cli.drive.mpc import MPC, MPCConfig
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.model.prediction import Prediction
from php_cli.world import geometry as geo
from tests.drive.helpers import NH, make_label, straight

LABEL = LabelConfig()
ND, NP = LABEL.nd, LABEL.np
X0, Y0, X1, Y1 = LABEL.bev_range
CUT = 0.5  # the existence cut-off the predictions are thresholded at
REASONS = {"occupied", "short_path", "red_light", "yellow_light", "lane_change", "crossing"}
MPC_CFG = MPCConfig()
finite = dict(allow_nan=False, allow_infinity=False)


def _box(rng: np.random.Generator, scale: float, shape: tuple[int, ...]) -> np.ndarray:
    """Points (shape, 2) uniform in the BEV range grown ``scale`` times about its centre [m]."""
    centre = np.array([(X0 + X1) / 2, (Y0 + Y1) / 2])
    half = np.array([(X1 - X0) / 2, (Y1 - Y0) / 2]) * scale
    return rng.uniform(centre - half, centre + half, (*shape, 2))


def _lane(rng: np.random.Generator, scale: float, kind: str) -> np.ndarray:
    """One double-edge's points (NP, 2) [m] of ``kind``."""
    nh = NP // 2
    if kind == "scatter":
        return _box(rng, scale, (NP,))
    if kind == "one_point":
        return np.repeat(_box(rng, scale, (1,)), NP, axis=0)
    if rng.random() < 0.5:  # anywhere
        start, heading = _box(rng, scale, ()), rng.uniform(-math.pi, math.pi)
    else:  # at the ego, about along its heading: what the chain starts from
        start, heading = rng.uniform([-2.0, -3.0], [10.0, 3.0]), rng.normal(0.0, 0.6)
    length = {"lane": rng.uniform(0.0, 90.0), "tiny": rng.uniform(0.0, 0.4)}.get(kind, rng.uniform(0.0, 10.0))
    curvature = rng.choice([0.0, rng.uniform(-0.2, 0.2)])
    s = np.linspace(0.0, length, nh)
    h = heading + curvature * s
    if curvature:
        centre = start + np.stack([np.sin(h) - np.sin(heading), np.cos(heading) - np.cos(h)], -1) / curvature
    else:
        centre = start + s[:, None] * np.array([np.cos(heading), np.sin(heading)])
    # Width 0 (left on right), negative (left and right swapped: the lane runs against its order).
    width = rng.choice([3.5, 0.0, -3.5, rng.uniform(-6.0, 6.0)])
    normal = np.stack([-np.sin(h), np.cos(h)], -1) * width / 2
    left, right = centre + normal, centre - normal
    if kind == "backward":  # the sections in the reverse order of their directions
        left, right = left[::-1], right[::-1]
    if kind == "folded":  # there and back: the second half retraces the first
        half = (nh + 1) // 2
        left = np.concatenate([left[:half], left[: nh - half][::-1]])
        right = np.concatenate([right[:half], right[: nh - half][::-1]])
    points = np.concatenate([left, right])
    noise = rng.choice([0.0, 0.05, 1.0])
    return points + rng.normal(0.0, noise, points.shape) if noise else points


def _probabilities(rng: np.random.Generator, kind: str, shape: tuple[int, ...]) -> np.ndarray:
    """Probabilities of ``shape``: uniform, all 0, all 1, all at a decision's cut-off, or 0/1 at random."""
    if kind == "uniform":
        return rng.uniform(0.0, 1.0, shape)
    if kind == "binary":
        return rng.integers(0, 2, shape).astype(float)
    return np.full(shape, {"zero": 0.0, "one": 1.0, "cut": 0.5, "below": np.nextafter(0.5, 0.0)}[kind])


PROBABILITY_KINDS = ["uniform", "binary", "zero", "one", "cut", "below"]
LANE_KINDS = ["lane", "scatter", "one_point", "tiny", "backward", "folded", "short"]


@st.composite
def predictions(draw) -> Prediction:
    """A prediction of ND double-edges drawn as the network's arrays (see the module docstring)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    # 1: the BEV range (where the network's sigmoid keeps its points); beyond it up to a few km.
    scale = draw(st.sampled_from([1.0, 1.0, 1.0, 0.1, 3.0, 100.0]))
    kinds = draw(st.lists(st.sampled_from(LANE_KINDS), min_size=1, max_size=4))
    points = np.stack([_lane(rng, scale, kinds[i % len(kinds)]) for i in range(ND)])
    if draw(st.booleans()):  # duplicates: some double-edges repeated exactly
        copies = rng.integers(0, ND, ND // 2)
        points[copies] = points[rng.integers(0, ND)]
    if draw(st.booleans()):  # on the edges of the BEV range
        points = np.clip(points, [X0, Y0], [X1, Y1])
    nh = NP // 2
    plan = _probabilities(rng, draw(st.sampled_from(PROBABILITY_KINDS)), (ND, nh))
    occ = _probabilities(rng, draw(st.sampled_from(PROBABILITY_KINDS)), (ND, nh))
    score_kind = draw(st.sampled_from(["uniform", "cut", "below", "one", "zero", "binary"]))
    score = {"cut": np.full(ND, CUT), "below": np.full(ND, np.nextafter(CUT, 0.0))}.get(
        score_kind, _probabilities(rng, score_kind, (ND,))
    )
    target = draw(st.sampled_from([(0.0, 0.0), (5.0, 0.5), (30.0, -4.0), (-8.0, 2.0)]))
    speed = draw(st.sampled_from([0.0, 8.3, 13.9, 40.0, 300.0]))  # the predicted limit [m/s], softplus >= 0
    return Prediction.from_arrays(
        points=points.astype(np.float32),
        score=score,
        int_prob=_probabilities(rng, draw(st.sampled_from(PROBABILITY_KINDS)), (ND,)),
        dir_prob=_probabilities(rng, draw(st.sampled_from(PROBABILITY_KINDS)), (ND,)),
        occ_prob=np.concatenate([occ, occ], axis=1),
        plan_prob=np.concatenate([plan, plan], axis=1),
        speed=speed,
        signal_prob=np.eye(4)[draw(st.integers(0, 3))],
        target_point=np.array(target),
        min_score=CUT,
    )


def check_trajectory(traj: Trajectory, cfg: InterpreterConfig) -> None:
    """A path to drive or a stop: finite, ordered ahead every ``spacing`` m or closer, a speed per point."""
    assert isinstance(traj, Trajectory)
    path = np.asarray(traj.path)
    assert path.ndim == 2 and path.shape[1] == 2 and len(path) >= 2
    assert np.all(np.isfinite(path))
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= cfg.spacing + 1e-6
    assert steps.sum() >= MIN_PATH_LENGTH - 1e-9
    assert traj.speed_profile.shape == (len(path),)
    assert np.all(np.isfinite(traj.speed_profile)) and np.all(traj.speed_profile >= 0)
    assert math.isfinite(traj.speed) and traj.speed == pytest.approx(float(traj.speed_profile[0]))
    if traj.stop:
        assert traj.reason in REASONS
        assert math.isfinite(traj.stop_distance) and traj.stop_distance >= 0
    else:
        assert traj.reason == "" and traj.stop_distance == math.inf


def check_controls(action: dict, prev: tuple[float, float], cfg: MPCConfig = MPC_CFG) -> None:
    """Finite controls inside the actuator bounds and within one step's rate of ``prev``."""
    steer, acc = action["steering"], action["acceleration"]
    assert math.isfinite(steer) and math.isfinite(acc)
    assert -cfg.steer_max <= steer <= cfg.steer_max
    assert cfg.acc_min <= acc <= cfg.acc_max
    assert abs(steer - prev[0]) <= cfg.steer_rate_max * cfg.dt + 1e-9
    assert abs(acc - prev[1]) <= cfg.jerk_max * cfg.dt + 1e-9


def drive(traj: Trajectory, ego_speed: float, prev: tuple[float, float], steps: int = 2) -> None:
    """The MPC on ``traj`` for ``steps`` solves (the second one warm-started from the first)."""
    mpc = MPC(MPC_CFG)
    for _ in range(steps):
        action = mpc.solve(traj.path, traj.speed_profile, ego_speed, traj.stop_distance if traj.stop else None, prev)
        check_controls(action, prev)
        prev = (action["steering"], action["acceleration"])


def _folding_lane() -> DoubleEdgeLabel:
    """The tiny model's frame, by hand: one lane whose planned sections 0 and 1 (x = 6.7 and 6.06 m)
    lie ahead in the reverse order of their index, 0.64 m apart. The chain takes 1 then 0; the
    lane's sections before section 1 (section 0) are put before it, so the line runs 6.7 -> 6.06 -> 6.7
    and nothing of it lies beyond the ego's foot."""
    label = make_label([{"centre": straight(0.0), "plan": 0}])
    xs = np.concatenate([[6.7, 6.06], np.linspace(14.0, 40.0, NH - 2)])
    label.points[0, :NH] = np.stack([xs, np.full(NH, 1.75)], -1)
    label.points[0, NH:] = np.stack([xs, np.full(NH, -1.75)], -1)
    label.plan[0, [0, 1, NH, NH + 1]] = 1
    return label


prev_actions = st.tuples(
    st.floats(-MPC_CFG.steer_max, MPC_CFG.steer_max, **finite), st.floats(MPC_CFG.acc_min, MPC_CFG.acc_max, **finite)
)
ego_speeds = st.one_of(st.sampled_from([0.0, 0.15, 40.0]), st.floats(0.0, 40.0, **finite))


@settings(max_examples=150, deadline=None)
@given(
    pred=predictions(),
    ego_speed=ego_speeds,
    dlf=st.booleans(),
    fallback=st.sampled_from([0.0, 0.3]),
    prev=prev_actions,
)
@example(pred=_folding_lane(), ego_speed=0.15, dlf=True, fallback=0.0, prev=(0.0, 0.0))  # the tiny model's crash
def test_any_prediction_gives_a_path_or_a_stop_and_bounded_controls(pred, ego_speed, dlf, fallback, prev):
    cfg = InterpreterConfig(plan_fallback=fallback)
    traj = interpret(pred, ego_speed, dlf=dlf, config=cfg)
    event(traj.reason or "drives")
    check_trajectory(traj, cfg)
    drive(traj, ego_speed, prev)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 40),
    kind=st.sampled_from(["walk", "duplicates", "behind", "far"]),
    limit=st.sampled_from([0.0, 10.0, 300.0]),
    stop=st.one_of(st.none(), st.floats(-20.0, 100.0, **finite)),
    ego_speed=ego_speeds,
    prev=prev_actions,
)
def test_the_mpc_gives_bounded_controls_on_any_path(seed, n, kind, limit, stop, ego_speed, prev):
    # The MPC's own input, as the agent hands it on (a held trajectory's stop may lie behind: negative).
    rng = np.random.default_rng(seed)
    if kind == "duplicates":
        path = np.repeat(rng.uniform(-5.0, 5.0, (1, 2)), n, axis=0)
    else:
        path = np.cumsum(rng.normal(0.0, 1.0, (n, 2)), axis=0)
        path += {"walk": 0.0, "behind": -30.0, "far": 5e3}[kind] * np.array([1.0, 0.3])
    profile = rng.uniform(0.0, limit, n)
    mpc = MPC(MPC_CFG)
    for _ in range(2):
        action = mpc.solve(path, profile, ego_speed, stop, prev)
        check_controls(action, prev)
        prev = (action["steering"], action["acceleration"])


def test_a_chain_that_folds_back_behind_the_ego_stops_on_the_one_point_rule():
    cfg = InterpreterConfig()
    traj = interpret(_folding_lane(), 0.15)
    check_trajectory(traj, cfg)
    assert traj.stop and traj.reason == "short_path"
    # The one point left is the line's end, section 0 at x = 6.7: the front stops there.
    assert traj.stop_distance == pytest.approx(6.7 - cfg.ego_front, abs=0.05)
    drive(traj, 0.15, (0.0, 0.0))


def test_no_lanes_at_all_stops_at_once():
    label = make_label([])
    for ego_speed in (0.0, 10.0):
        traj = interpret(label, ego_speed)
        check_trajectory(traj, InterpreterConfig())
        assert traj.stop and traj.reason == "short_path" and traj.stop_distance == 0.0
        drive(traj, ego_speed, (0.0, 0.0))


def test_the_mpc_on_a_path_of_no_length_keeps_its_bounds():
    path = np.zeros((2, 2))
    action = MPC(MPC_CFG).solve(path, np.zeros(2), 5.0, 0.0, (0.0, 0.0))
    check_controls(action, (0.0, 0.0))
    assert geo.cumulative_length(path)[-1] == 0.0
