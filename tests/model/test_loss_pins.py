"""Loss and matching behaviours no other test pins (issue 21): the Hungarian weights training reads
(``LossConfig``'s, not a value a test passes in), and every term of the loss on an imperfect
prediction, worked out by hand, with its normalisation; the existence term's gradient.

Logits are 0, ln 3 or -ln 3, so every probability is 1/2, 3/4 or 1/4 and every focal term
``a_t (1 - p_t)^2 CE`` has a closed form (alpha 0.25 for positives, 0.75 for negatives).
The BEV range is the default (-20, -30, 40, 30): 60 m by 60 m, so 1 m is 1/60 normalised.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from php_cli.model.config import LossConfig, preset
from php_cli.model.loss import PHPLoss, sigmoid_focal

L3 = math.log(3.0)
LN2 = math.log(2.0)
L43 = math.log(4.0 / 3.0)


def _lanes(*points: tuple[float, float]) -> torch.Tensor:
    """(len(points), 4, 2): a double-edge of 4 points all at each of ``points``."""
    return torch.tensor(points, dtype=torch.float32)[:, None, :].expand(-1, 4, 2).clone()


def _crossed(y: float) -> tuple[dict, dict]:
    """q0: p(exist) 1/2, p(int) 3/4, points at (0, y); q1: p(exist) 1/2, p(int) 1/2, points at (0, 0).
    g0: int 1, points at (0, 0); g1: int 0, points at (0, y). The lane cost pairs q0 with g0, the
    point cost q0 with g1."""
    outputs = {
        "points": _lanes((0.0, y), (0.0, 0.0))[None],
        "exist": torch.zeros(1, 2),
        "int": torch.tensor([[L3, 0.0]]),
        "dir": torch.zeros(1, 2),
        "occ": torch.zeros(1, 2, 4),
        "plan": torch.zeros(1, 2, 4),
        "speed": torch.tensor([10.0]),
        "signal": torch.zeros(1, 4),
    }
    gt = {
        "points": _lanes((0.0, 0.0), (0.0, y))[None],
        "valid": torch.tensor([[True, True]]),
        "int": torch.tensor([[1, 0]]),
        "dir": torch.ones(1, 2, dtype=torch.long),
        "occ": torch.ones(1, 2, 4, dtype=torch.long),
        "plan": torch.zeros(1, 2, 4, dtype=torch.long),
        "speed": torch.tensor([10.0]),
        "signal": torch.tensor([0]),
        "target_point": torch.tensor([[10.0, 0.0]]),
    }
    return outputs, gt


# Matching cost alpha * L_lane + beta * L_point:
#   L_lane(q0, g0) = ln 2 + ln(4/3), L_lane(q0, g1) = ln 2 + ln 4, L_lane(q1, .) = 2 ln 2:
#     the diagonal (q0-g0, q1-g1) is ln 3 cheaper in L_lane;
#   L_point: the diagonal costs 2 lanes x 4 points x y/60, the crossed pairing 0.
# The diagonal wins iff alpha ln 3 > beta 8 y / 60. At 5:2: y = 18 m (2 * 2.4 = 4.8 < 5.49) diagonal,
# y = 24 m (2 * 3.2 = 6.4 > 5.49) crossed: together they hold alpha / beta between 2.18 and 2.91.
# The edge term tells which: the diagonal gives (8 y / 60) / 2 lanes = 4 y / 60, the crossed pairing 0.


@pytest.mark.parametrize(("y", "edge"), [(18.0, 4 * 18.0 / 60), (24.0, 0.0)])
def test_training_matches_with_the_loss_configs_weights_5_and_2(y, edge):
    cfg = preset("tiny", nd=2, np=4)
    terms = PHPLoss(cfg)(*_crossed(y))
    assert float(terms["edge"]) == pytest.approx(edge, abs=1e-6)
    assert float(terms["edge_error_m"]) == pytest.approx(y if edge else 0.0, abs=1e-5)


def test_training_matches_with_the_weights_a_config_sets():
    # 1:1 at y = 18: ln 3 = 1.10 < 2.4, crossed (edge 0); 5:0 at y = 24: points ignored, diagonal (edge 1.6).
    cfg = replace(preset("tiny", nd=2, np=4), loss=LossConfig(match_lane=1.0, match_point=1.0))
    assert float(PHPLoss(cfg)(*_crossed(18.0))["edge"]) == pytest.approx(0.0, abs=1e-6)
    cfg = replace(preset("tiny", nd=2, np=4), loss=LossConfig(match_lane=5.0, match_point=0.0))
    assert float(PHPLoss(cfg)(*_crossed(24.0))["edge"]) == pytest.approx(4 * 24.0 / 60, abs=1e-6)


def test_focal_loss_weights_positives_by_alpha_and_negatives_by_one_minus_alpha():
    # logit 0 (p = 1/2, CE = ln 2, (1 - p_t)^2 = 1/4): positive 0.25 / 4 ln 2, negative 0.75 / 4 ln 2.
    # logit ln 3 (p = 3/4): positive 0.25 (1/16) ln(4/3); negative 0.75 (9/16) ln 4.
    out = sigmoid_focal(torch.tensor([0.0, 0.0, L3, L3]), torch.tensor([1, 0, 1, 0]), alpha=0.25, gamma=2.0)
    expected = [LN2 / 16, 3 * LN2 / 16, L43 / 64, 0.75 * 9 / 16 * math.log(4.0)]
    assert out.tolist() == pytest.approx(expected, rel=1e-5)


def _imperfect() -> tuple[dict, dict]:
    """One frame, 3 queries, 2 valid lanes of 4 points (2 per edge); target point (10, 0).

    g0: (0, 2), (10, 2) | (0, -2), (10, -2); int 1, dir 1, occ [1, 0, 1, 1], plan [1, 1, 0, 0].
    g1: (0, 4), (10, 4) | (0, 0.5), (10, 0.5); int 0, dir 1, occ all 1, plan all 0. Slot 2 invalid.
    q0: g0 shifted 0.6 m in x; exist ln 3, int ln 3, dir -ln 3, occ 0, plan [ln 3, ln 3, 0, 0].
    q1: g1 shifted 1.2 m in -y; exist 0, int 0, dir 0, occ 0, plan 0.
    q2: every point at (30, -25); exist -ln 3, the rest 0.
    Speed 12 against 14 m/s; signal logits (0, 0, 0, ln 3) for red.
    """
    g0 = torch.tensor([[0.0, 2.0], [10.0, 2.0], [0.0, -2.0], [10.0, -2.0]])
    g1 = torch.tensor([[0.0, 4.0], [10.0, 4.0], [0.0, 0.5], [10.0, 0.5]])
    gt = {
        "points": torch.stack([g0, g1, torch.zeros(4, 2)])[None],
        "valid": torch.tensor([[True, True, False]]),
        "int": torch.tensor([[1, 0, 0]]),
        "dir": torch.tensor([[1, 1, 0]]),
        "occ": torch.tensor([[[1, 0, 1, 1], [1, 1, 1, 1], [1, 1, 1, 1]]]),
        "plan": torch.tensor([[[1, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]]),
        "speed": torch.tensor([14.0]),
        "signal": torch.tensor([3]),
        "target_point": torch.tensor([[10.0, 0.0]]),
    }
    far = torch.tensor([30.0, -25.0]).expand(4, 2)
    outputs = {
        "points": torch.stack([g0 + torch.tensor([0.6, 0.0]), g1 + torch.tensor([0.0, -1.2]), far])[None],
        "exist": torch.tensor([[L3, 0.0, -L3]]),
        "int": torch.tensor([[L3, 0.0, 0.0]]),
        "dir": torch.tensor([[-L3, 0.0, 0.0]]),
        "occ": torch.zeros(1, 3, 4),
        "plan": torch.tensor([[[L3, L3, 0.0, 0.0], [0.0] * 4, [0.0] * 4]]),
        "speed": torch.tensor([12.0]),
        "signal": torch.tensor([[0.0, 0.0, 0.0, L3]]),
    }
    return outputs, gt


# Matching (5:2): L_lane q0-g0 = 0.29 + 0.29, q0-g1 = 0.29 + 1.39, q1-. = 1.39, q2-. = 2.08;
# L_point q0-g0 = 0.04, q0-g1 = 0.19, q1-g0 = 0.07, q1-g1 = 0.08, q2-. > 3: q0-g0 and q1-g1
# (10.0 against 15.8 crossed; q2 costs 10.4 in L_lane alone). N_gt = 2, one frame.
EDGE = (4 * 0.6 / 60 + 4 * 1.2 / 60) / 2  # L1 over the matched points, / N_gt: 0.06
# exist, over all 3 queries / N_gt: q0 (1, p 3/4) 0.25/16 ln(4/3); q1 (1, p 1/2) 0.25/4 ln 2;
# q2 (0, p 1/4: p_t 3/4) 0.75/16 ln(4/3)
EXIST = (L43 / 64 + LN2 / 16 + 3 * L43 / 64) / 2
# int, mean over the 2 matched lanes: q0 (1, p 3/4) 0.25/16 ln(4/3); q1 (0, p 1/2) 0.75/4 ln 2
INT = (L43 / 64 + 3 * LN2 / 16) / 2
# dir: q0 (1, p 1/4: p_t 1/4, CE ln 4) 0.25 (9/16) ln 4; q1 (1, p 1/2) 0.25/4 ln 2
DIR = (9 / 64 * math.log(4.0) + LN2 / 16) / 2
# occ, mean over the 8 matched points, all at p 1/2: seven 1s at ln 2 / 16, one 0 at 3 ln 2 / 16
OCC = (7 * LN2 / 16 + 3 * LN2 / 16) / 8
# plan, sum over matched points of (rho (1 - e^-CE))^2 CE / D, D from the gt point to the segment
# (0, 0)-(10, 0) clamped to >= 1: g0's points all 2 m off; g1's 4, 4, 0.5 -> 1, 0.5 -> 1.
#   q0 points 0, 1 (p 3/4, target 1: CE ln(4/3), e^-CE 3/4): (0.25 / 4)^2 ln(4/3) / 2 each;
#   q0 points 2, 3 and all of q1 (p 1/2: CE ln 2, e^-CE 1/2): (0.25 / 2)^2 ln 2 = ln 2 / 64, / D;
#   summed in the frame, / 1 frame.
PLAN = 2 * L43 / 256 / 2 + 2 * LN2 / 64 / 2 + LN2 / 64 * (1 / 4 + 1 / 4 + 1 + 1)
SPEED = 2.0 - 0.5  # SmoothL1 (beta 1) of a 2 m/s error
SIGNAL = LN2  # softmax of (0, 0, 0, ln 3): p(red) = 3 / 6


def test_every_term_of_an_imperfect_prediction_by_hand():
    terms = PHPLoss(preset("tiny", nd=3, np=4))(*_imperfect())
    expected = {"edge": EDGE, "exist": EXIST, "int": INT, "dir": DIR, "occ": OCC, "plan": PLAN, "speed": SPEED,
                "signal": SIGNAL}  # fmt: skip
    assert {k: float(terms[k]) for k in expected} == pytest.approx(expected, rel=1e-5)
    # Matched points are 0.6 m and 1.2 m off: the mean distance 0.9 m.
    assert float(terms["edge_error_m"]) == pytest.approx(0.9, rel=1e-5)
    # The paper's weights 5:2:1:3:4:1:0.1 and exist 2.
    total = 5 * EDGE + 2 * INT + 1 * DIR + 3 * OCC + 4 * PLAN + 1 * SPEED + 0.1 * SIGNAL + 2 * EXIST
    assert float(terms["loss"]) == pytest.approx(total, rel=1e-5)


def test_the_existence_term_pushes_unmatched_queries_down_and_matched_ones_up():
    # Only the existence term reads the exist logits with a gradient (the matching runs without one).
    # Unmatched q2 (target 0, p = 1/4): d/dx [0.75 p^2 (-ln(1 - p))] = 0.75 (2 p ln(4/3) + p^2 / (1 - p)) p (1 - p)
    #   = 0.75 (0.5 ln(4/3) + 1/12) (3/16) = 0.0319, times the weight 2 / N_gt 2 = 1.
    # Matched q1 (target 1, p = 1/2): d/dx [0.25 (1 - p)^2 (-ln p)] = 0.25 (2 (1 - p) ln p - (1 - p)^2 / p) p (1 - p)
    #   = 0.25 (-ln 2 - 0.5) / 4 = -0.0746.
    outputs, gt = _imperfect()
    outputs = {k: v.clone().requires_grad_(True) for k, v in outputs.items()}
    PHPLoss(preset("tiny", nd=3, np=4))(outputs, gt)["loss"].backward()
    grad = outputs["exist"].grad[0]
    assert float(grad[2]) == pytest.approx(0.75 * (0.5 * L43 + 1 / 12) * 3 / 16, rel=1e-4)
    assert float(grad[1]) == pytest.approx(0.25 * (-LN2 - 0.5) / 4, rel=1e-4)
    assert float(grad[0]) < 0


def test_a_preset_takes_a_loss_config_override():
    # preset()'s overrides are ModelConfig field names, and loss is one of them.
    cfg = preset("tiny", nd=2, np=4, loss=LossConfig(match_lane=1.0))
    assert cfg.loss.match_lane == 1.0 and cfg.loss.match_point == 2.0
