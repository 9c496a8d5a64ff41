"""Open-loop behaviours no other test pins (issue 21): nearest-match, the pruning bound, the match
threshold of the operating points, and the red-light operating point at exactly 9 of 10.

Expected values are worked out by hand in the comments. Lanes are ``test_open_loop``'s straight
double-edges along +x, 3.5 m wide; two such lanes shifted sideways by ``d`` have a Chamfer
distance of exactly ``d`` (every sample's nearest sample on the other lane is straight across).
"""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.evaluate.open_loop import OpenLoopConfig, OpenLoopMetrics, chamfer_matrix, open_loop_metrics
from tests.evaluate.test_open_loop import ND, NP, along_x, as_prediction, frame, red_frames


def _prediction(gt: dict, lanes: list[np.ndarray], scores: list[float]) -> dict:
    """One frame's prediction: ``lanes`` in the first slots with ``scores``, the rest score 0."""
    points = np.zeros((1, ND, NP, 2), np.float32)
    score = np.zeros((1, ND), np.float32)
    for i, (lane, s) in enumerate(zip(lanes, scores, strict=True)):
        points[0, i], score[0, i] = lane, s
    return as_prediction(gt, score=score, points=points)


def test_a_prediction_takes_the_nearest_ground_truth_within_the_threshold_not_the_first():
    # gt A at y = 0 (slot 0, int 0) and B at y = 0.6 (slot 1, int 1).
    # p0 (0.9) at y = 0.45: 0.45 from A, 0.15 from B; p1 (0.8) at y = 0: 0 from A, 0.6 from B.
    # Nearest: p0 takes B (0.15), p1 takes A (0): two hits at 0.5 m -> AP@0.5 = 100.
    # (Taking the first gt within 0.5 m, p0 would take A and p1 miss B (0.6 > 0.5): AP@0.5 = 50.)
    gt = frame([along_x(0.0), along_x(0.6)], int_=[0, 1])
    pred = _prediction(gt, [along_x(0.45), along_x(0.0)], [0.9, 0.8])
    pred["int_prob"][0, :2] = [1.0, 0.0]  # p0 says junction (as B is), p1 not (as A)
    r = open_loop_metrics(pred, gt)
    assert r["ap"]["0.5"] == pytest.approx(100.0)
    # Pairs at the 1.0 m match threshold: (p0, B) int 1 = 1 and (p1, A) 0 = 0: tp 1, fp 0, fn 0.
    # (First-match pairs (p0, A), (p1, B) would give one false positive and one false negative.)
    assert (r["attributes"]["int"]["tp"], r["attributes"]["int"]["fp"], r["attributes"]["int"]["fn"]) == (1, 0, 0)
    assert (r["lane"]["tp"], r["lane"]["fp"], r["lane"]["fn"]) == (2, 0, 0)


def _wide_right_edge() -> np.ndarray:
    """along_x(0) with its left edge in place and its right edge 2.5 m further out (y = -4.25)."""
    lane = along_x(0.0).copy()
    lane[NP // 2 :, 1] -= 2.5
    return lane


def test_the_pruning_bound_keeps_a_match_with_one_good_edge_and_one_2_5_m_out():
    # Left edges equal: 0; right edges 2.5 m apart: 2.5; the double-edge's distance is the mean, 1.25 m.
    gt = frame([along_x(0.0)])
    pred = _prediction(gt, [_wide_right_edge()], [0.9])
    assert chamfer_matrix(pred["points"][0, :1], gt["points"][0, :1])[0, 0] == pytest.approx(1.25, abs=1e-5)
    # 1.25 is within 1.5 only: AP@1.5 = 100, AP@1.0 = AP@0.5 = 0 (a bound over the worse edge, 2.5 m,
    # would prune the pair before the exact distance is computed and give 0 at 1.5 m too).
    r = open_loop_metrics(pred, gt)
    assert r["ap"] == {"0.5": 0.0, "1.0": 0.0, "1.5": pytest.approx(100.0)}
    # With the match threshold at 1.3 m the lane figures see the same pair: one hit.
    m = OpenLoopMetrics(OpenLoopConfig(thresholds=(1.3,), match_threshold=1.3))
    m.update(pred, gt)
    r = m.compute()
    assert r["ap"]["1.3"] == pytest.approx(100.0)
    assert (r["lane"]["tp"], r["lane"]["fp"], r["lane"]["fn"]) == (1, 0, 0)


def _two_shifted_lanes() -> tuple[dict, dict]:
    """gt A at y = 0 and B at y = 10; A' 0.75 m off A (score 0.85) and B' 1.25 m off B (score 0.65)."""
    gt = frame([along_x(0.0), along_x(10.0)])
    return _prediction(gt, [along_x(0.75), along_x(11.25)], [0.85, 0.65]), gt


def test_operating_points_and_best_min_score_use_the_match_threshold():
    # At the 1.0 m match threshold A' is a hit (0.75) and B' a false positive (1.25); 2 lanes to find.
    #   cut-off 0.9:         nothing  -> tp 0, fp 0, fn 2, F1 0
    #   0.8, 0.7:            A'       -> tp 1, fp 0, fn 1, F1 2/3
    #   0.6 and below:       A', B'   -> tp 1, fp 1, fn 1, F1 1/2
    # Best F1 2/3, highest cut-off giving it 0.8. (At 0.5 m nothing matches: best would be 0.9;
    # at 1.5 m both match, F1 1 at 0.6: best would be 0.6.)
    r = open_loop_metrics(*_two_shifted_lanes())
    points = {p["min_score"]: p for p in r["operating_points"]}
    assert (points[0.9]["tp"], points[0.9]["fp"], points[0.9]["fn"]) == (0, 0, 2)
    for cut in (0.8, 0.7):
        assert (points[cut]["tp"], points[cut]["fp"], points[cut]["fn"]) == (1, 0, 1)
        assert points[cut]["f1"] == pytest.approx(2 / 3)
    for cut in (0.6, 0.5, 0.05):
        assert (points[cut]["tp"], points[cut]["fp"], points[cut]["fn"]) == (1, 1, 1)
    assert r["best_min_score"] == 0.8
    # The detected lanes (score >= 0.5) at 1.0 m: A' hit, B' a false positive, B missed.
    assert (r["lane"]["tp"], r["lane"]["fp"], r["lane"]["fn"]) == (1, 1, 1)


def test_operating_points_follow_a_configured_match_threshold():
    # match_threshold 1.5 m: A' (0.75) and B' (1.25) both hit. Cut-offs 0.6 and below: tp 2, F1 1;
    # the best is 0.6. The detected lanes: tp 2, fp 0, fn 0.
    m = OpenLoopMetrics(OpenLoopConfig(match_threshold=1.5))
    m.update(*_two_shifted_lanes())
    r = m.compute()
    points = {p["min_score"]: p for p in r["operating_points"]}
    assert (points[0.6]["tp"], points[0.6]["fp"], points[0.6]["fn"]) == (2, 0, 0)
    assert r["best_min_score"] == 0.6
    assert (r["lane"]["tp"], r["lane"]["fp"], r["lane"]["fn"]) == (2, 0, 0)


def test_red_recall_at_precision_0_9_is_reached_at_exactly_9_of_10():
    # Ranked by p(red): a red frame (0.95), a none frame (0.9), then 8 red frames (0.85 ... 0.5): 9 red in all.
    # Cut-off 0.95: 1/1; 0.9: 1/2; 0.85: 2/3; ... 0.55: 8/9 = 0.889 (< 0.9); 0.5: 9/10 = 0.9, which is
    # "at least 0.9": recall 9/9 = 1 at p(red) >= 0.5. (With "more than 0.9" only 0.95 is left: recall 1/9.)
    probs = [0.95, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6, 0.55, 0.5]
    signals = [3, 0, 3, 3, 3, 3, 3, 3, 3, 3]
    r = open_loop_metrics(*red_frames(probs, signals))["signal"]["red_at_precision"]
    assert r["precision_at_least"] == 0.9
    assert r["recall"] == pytest.approx(1.0)
    assert r["threshold"] == pytest.approx(0.5)
