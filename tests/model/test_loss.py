"""Matching (Eq. 11-13) and the loss (Eq. 14-15) against values computed by hand."""

from __future__ import annotations

import math

import numpy as np
import torch

from php_cli.model.config import preset
from php_cli.model.loss import PHPLoss, plan_loss, point_to_segment_distance
from php_cli.model.matching import hungarian_match, match_cost, normalise_points

BEV = (-20.0, -30.0, 40.0, 30.0)  # extents 60 m x 60 m


def _two_lane_example():
    """q0: p(exist) 0.5, p(int) 0.5, points at (0, 0); q1: p(exist) 0.75, p(int) 0.75, points at (6, 0).
    g0: int 1, points at (6, 0); g1: int 0, points at (0, 6). Four points per lane."""
    outputs = {
        "exist": torch.tensor([[0.0, math.log(3.0)]]),
        "int": torch.tensor([[0.0, math.log(3.0)]]),
        "points": torch.stack([torch.zeros(4, 2), torch.tensor([6.0, 0.0]).expand(4, 2)])[None],
    }
    gt = {
        "valid": torch.tensor([[True, True]]),
        "int": torch.tensor([[1, 0]]),
        "points": torch.stack([torch.tensor([6.0, 0.0]).expand(4, 2), torch.tensor([0.0, 6.0]).expand(4, 2)])[None],
    }
    return outputs, gt


def test_matching_cost_equals_the_hand_computed_values():
    outputs, gt = _two_lane_example()
    cost = match_cost(
        outputs["exist"][0], outputs["int"][0], normalise_points(outputs["points"][0], BEV), gt["int"][0],
        normalise_points(gt["points"][0], BEV), 5.0, 2.0,
    )  # fmt: skip
    # L_lane(q0, .) = ln 2 + ln 2; L_point(q0, g0) = L_point(q0, g1) = 4 * 6/60
    # L_lane(q1, g0) = 2 (-ln 0.75); L_lane(q1, g1) = -ln 0.75 - ln 0.25; L_point(q1, g1) = 4 * 12/60
    ln2, l75, l25 = math.log(2), -math.log(0.75), -math.log(0.25)
    expected = [[5 * 2 * ln2 + 2 * 0.4, 5 * 2 * ln2 + 2 * 0.4], [5 * 2 * l75, 5 * (l75 + l25) + 2 * 0.8]]
    assert np.allclose(cost.numpy(), expected, atol=1e-5)
    ((q, g),) = hungarian_match(outputs, gt, BEV)
    assert dict(zip(q.tolist(), g.tolist(), strict=True)) == {1: 0, 0: 1}  # 2.877 + 7.731 beats 7.731 + 9.970


def test_matching_does_not_depend_on_the_order_of_the_ground_truth():
    torch.manual_seed(0)
    q, nd, n = 6, 4, 4
    outputs = {"exist": torch.randn(1, q), "int": torch.randn(1, q), "points": torch.rand(1, q, n, 2) * 40 - 10}
    gt = {"valid": torch.tensor([[True, True, True, False]]), "int": torch.tensor([[1, 0, 1, 0]]),
          "points": torch.rand(1, nd, n, 2) * 40 - 10}  # fmt: skip
    perm = torch.tensor([2, 0, 3, 1])
    shuffled = {k: v[:, perm] for k, v in gt.items()}
    ((q1, g1),) = hungarian_match(outputs, gt, BEV)
    ((q2, g2),) = hungarian_match(outputs, shuffled, BEV)
    pairs1 = {(int(a), int(b)) for a, b in zip(q1, g1, strict=True)}
    pairs2 = {(int(a), int(perm[b])) for a, b in zip(q2, g2, strict=True)}  # back to the original gt numbering
    assert pairs1 == pairs2 and len(pairs1) == 3


def test_plan_loss_is_eq_15_by_hand():
    # target vector from (0, 0) to (10, 0); three points, every logit 0 so CE = ln 2 and e^-CE = 1/2
    points = torch.tensor([[5.0, 3.0], [-4.0, 0.0], [5.0, 0.2]])
    d = point_to_segment_distance(points, torch.tensor([10.0, 0.0]))
    assert torch.allclose(d, torch.tensor([3.0, 4.0, 0.2]))
    d = d.clamp_min(1.0)
    loss = plan_loss(torch.zeros(3), torch.tensor([1, 0, 1]), d, rho=0.25)
    numerator = (0.25 * 0.5) ** 2 * math.log(2)  # (rho (1 - e^-CE))^2 CE
    assert math.isclose(float(loss), numerator / 3 + numerator / 4 + numerator / 1, rel_tol=1e-5)


def _gt_frame(nd=5, n=4, lanes=2):
    gt = {
        "points": torch.zeros(1, nd, n, 2),
        "valid": torch.zeros(1, nd, dtype=torch.bool),
        "int": torch.zeros(1, nd, dtype=torch.long),
        "dir": torch.zeros(1, nd, dtype=torch.long),
        "occ": torch.zeros(1, nd, n, dtype=torch.long),
        "plan": torch.zeros(1, nd, n, dtype=torch.long),
        "speed": torch.tensor([13.9]),
        "signal": torch.tensor([3]),
        "target_point": torch.tensor([[25.0, 4.0]]),
    }
    for i in range(lanes):
        gt["points"][0, i] = torch.stack([torch.linspace(0, 30, n), torch.full((n,), 3.5 * i)], 1)
        gt["valid"][0, i] = True
        gt["int"][0, i] = i % 2
        gt["dir"][0, i] = 1
        gt["occ"][0, i] = torch.tensor([1, 0, 1, 1])
        gt["plan"][0, i] = 1 - i
    return gt


def _perfect(gt, big=30.0):
    sign = lambda t: (t.float() * 2 - 1) * big  # noqa: E731
    return {
        "points": gt["points"].clone(),
        "exist": sign(gt["valid"]),
        "int": sign(gt["int"]),
        "dir": sign(gt["dir"]),
        "occ": sign(gt["occ"]),
        "plan": sign(gt["plan"]),
        "speed": gt["speed"].clone(),
        "signal": torch.nn.functional.one_hot(gt["signal"], 4).float() * big,
    }


def test_a_perfect_prediction_has_a_loss_near_zero():
    cfg = preset("tiny", nd=5, np=4)
    gt = _gt_frame()
    terms = PHPLoss(cfg)(_perfect(gt), gt)
    assert float(terms["loss"]) < 1e-6
    assert float(terms["edge_error_m"]) == 0.0
    # and a wrong one is not: shift the points by 0.6 m in x -> edge = 4 points * 0.6/60 per lane
    bad = _perfect(gt)
    bad["points"] = bad["points"] + torch.tensor([0.6, 0.0])
    terms = PHPLoss(cfg)(bad, gt)
    assert math.isclose(float(terms["edge"]), 4 * 0.6 / 60, rel_tol=1e-4)
    assert math.isclose(float(terms["edge_error_m"]), 0.6, rel_tol=1e-4)


def test_a_frame_with_no_valid_lane_gives_a_finite_loss_and_gradient():
    cfg = preset("tiny", nd=5, np=4)
    gt = _gt_frame(lanes=0)
    out = {k: v.clone().requires_grad_(True) for k, v in _perfect(_gt_frame()).items()}
    terms = PHPLoss(cfg)(out, gt)
    assert torch.isfinite(terms["loss"])
    terms["loss"].backward()
    assert all(torch.isfinite(v.grad).all() for v in out.values() if v.grad is not None)
    assert float(terms["edge"].detach()) == 0.0 and float(terms["plan"].detach()) == 0.0
    assert float(terms["exist"].detach()) > 0  # the queries predicted lanes that are not there
