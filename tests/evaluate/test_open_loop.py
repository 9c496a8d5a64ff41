"""Open-loop metrics: Chamfer distance and AP, lane and attribute F1s, speed, signal, and the dataset runner.

Expected values are worked out by hand in the comments; lanes are straight double-edges
3.5 m wide (left edge at +1.75 m, right edge at -1.75 m from the centre line).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from php_cli.evaluate.open_loop import (
    OpenLoopConfig,
    OpenLoopMetrics,
    average_precision,
    chamfer_matrix,
    format_table,
    open_loop_metrics,
    resample_edges,
    run_open_loop,
    stack_predictions,
)
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import stack_labels, unstack_label
from php_cli.label.reader import LabelledDataset
from php_cli.model.layout import LayoutError
from php_cli.model.prediction import Prediction

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "label"))
from raw_fixture import write_raw  # noqa: E402

ND, NP = 4, 8
CFG = LabelConfig(nd=ND, np=NP)


def along_x(y: float, x0: float = 0.0, x1: float = 20.0) -> np.ndarray:
    """A double-edge driving +x with its centre line at ``y``: (NP, 2)."""
    x = np.linspace(x0, x1, NP // 2)
    return np.concatenate([np.stack([x, np.full_like(x, y + 1.75)], 1), np.stack([x, np.full_like(x, y - 1.75)], 1)])


def along_y(x: float) -> np.ndarray:
    """A double-edge driving +y at ``x`` (left edge at x - 1.75)."""
    y = np.linspace(-10.0, 10.0, NP // 2)
    return np.concatenate([np.stack([np.full_like(y, x - 1.75), y], 1), np.stack([np.full_like(y, x + 1.75), y], 1)])


def curved() -> np.ndarray:
    """A quarter circle of radius 15 m around (0, 15), as a double-edge."""
    a = np.linspace(-np.pi / 2, 0.0, NP // 2)
    edge = lambda r: np.stack([r * np.cos(a), 15.0 + r * np.sin(a)], 1)  # noqa: E731
    return np.concatenate([edge(15.0 - 1.75), edge(15.0 + 1.75)])


def frame(lanes=(), *, int_=None, dir_=None, occ=None, plan=None, speed=10.0, signal=0) -> dict:
    """One frame's label (``stack_labels`` form, one frame) with ``lanes`` first."""
    n = len(lanes)
    g = {
        "points": np.zeros((1, ND, NP, 2), np.float32),
        "valid": np.zeros((1, ND), bool),
        "lane_id": np.full((1, ND), -1, np.int32),
        "int": np.zeros((1, ND), np.uint8),
        "dir": np.zeros((1, ND), np.uint8),
        "occ": np.zeros((1, ND, NP), np.uint8),
        "plan": np.zeros((1, ND, NP), np.uint8),
        "speed": np.array([speed], np.float32),
        "signal": np.array([signal], np.int8),
        "target_point": np.zeros((1, 2), np.float32),
    }
    if n:
        g["points"][0, :n] = np.asarray(lanes)
        g["valid"][0, :n] = True
        g["lane_id"][0, :n] = np.arange(n)
        g["int"][0, :n] = int_ if int_ is not None else 0
        g["dir"][0, :n] = dir_ if dir_ is not None else 1
        g["occ"][0, :n] = occ if occ is not None else 1
        g["plan"][0, :n] = plan if plan is not None else 0
    return g


def cat(*frames: dict) -> dict:
    return {k: np.concatenate([f[k] for f in frames]) for k in frames[0]}


def as_prediction(gt: dict, score=None, points=None) -> dict:
    """The labels as a prediction (``Prediction.from_arrays`` with the labels as probabilities)."""
    preds = []
    for b in range(len(gt["speed"])):
        lb = unstack_label(gt, b)
        s = lb.valid.astype(np.float32) if score is None else np.asarray(score[b], np.float32)
        preds.append(
            Prediction.from_arrays(
                points=lb.points if points is None else points[b],
                score=s,
                int_prob=lb.int.astype(np.float32),
                dir_prob=lb.dir.astype(np.float32),
                occ_prob=lb.occ.astype(np.float32),
                plan_prob=lb.plan.astype(np.float32),
                speed=lb.speed,
                signal_prob=np.eye(4, dtype=np.float32)[lb.signal],
                target_point=lb.target_point,
            )
        )
    return stack_predictions(preds)


def far(n: int = NP) -> np.ndarray:
    """A double-edge far from every lane used here."""
    return along_x(100.0)[:n]


def labelled_frames() -> dict:
    occ = np.ones((3, NP), np.uint8)
    occ[0, [2, 6]] = 0  # a car on lane 0's third cross-section
    plan = np.zeros((3, NP), np.uint8)
    plan[0, :3] = plan[0, 4:7] = 1
    return cat(
        frame([along_x(0.0), along_x(3.5), along_y(8.0)], int_=[0, 0, 1], dir_=[1, 1, 0], occ=occ, plan=plan),
        frame([curved(), along_x(-3.5)], int_=[1, 0], speed=8.0, signal=3),
        frame(),  # no lane in view
    )


# -- Chamfer distance -------------------------------------------------------------------------


def test_resampling_is_even_along_the_arc_length():
    pts, off = resample_edges(np.array([[[0, 0], [3, 0], [3, 1]], [[0, 0], [4.2, 0], [4.2, 0]]]), spacing=1.0)
    # edge 0: length 4 -> 5 samples 1 m apart, the corner (3, 0) among them; edge 1: 4.2 m -> 6 samples 0.84 m apart
    assert off.tolist() == [0, 5, 11]
    np.testing.assert_allclose(pts[:5], [[0, 0], [1, 0], [2, 0], [3, 0], [3, 1]], atol=1e-12)
    np.testing.assert_allclose(pts[5:, 0], np.arange(6) * 0.84, atol=1e-12)


def test_chamfer_distance_by_hand():
    # left edges: pred (0,0)-(2,0), gt (0,0)-(4,0); at 1 m spacing pred has x = 0, 1, 2 and gt x = 0..4.
    # pred -> gt: all 0; gt -> pred: 0, 0, 0, 1, 2 -> mean 0.6; the left edge's distance (0 + 0.6) / 2 = 0.3.
    # Right edges equal: 0. The double-edge's distance is the mean of the two edges: 0.15.
    pred = np.array([[[0, 0], [1, 0], [2, 0], [0, -3], [1, -3], [2, -3]]], float)
    gt = np.array([[[0, 0], [2, 0], [4, 0], [0, -3], [1, -3], [2, -3]]], float)
    assert chamfer_matrix(pred, gt, spacing=1.0)[0, 0] == pytest.approx(0.15)
    assert chamfer_matrix(gt, pred, spacing=1.0)[0, 0] == pytest.approx(0.15)


def test_chamfer_distance_of_shifted_lanes():
    gt = np.stack([along_x(0.0), along_x(3.5), along_y(8.0)])
    pred = gt + [0.0, 0.75]  # sideways for the x lanes, along the lane for the y lane
    d = chamfer_matrix(pred, gt)
    # x lanes: every sample 0.75 m from its own; x lane 0 vs lane 1 (3.5 m apart): 3.5 - 0.75 = 2.75.
    assert d[0, 0] == pytest.approx(0.75) and d[1, 1] == pytest.approx(0.75) and d[0, 1] == pytest.approx(2.75)
    # y lane shifted 0.75 m along itself, 41 samples 0.5 m apart per edge: 40 pred samples lie
    # 0.25 m from the nearest gt sample and the last one 0.75 m (past the gt's end); the other way alike.
    assert d[2, 2] == pytest.approx((40 * 0.25 + 0.75) / 41)
    # left and right edges are paired: a double-edge driven the other way (edges swapped) is 3.5 m off
    swapped = np.concatenate([gt[:1, NP // 2 :], gt[:1, : NP // 2]], axis=1)
    assert chamfer_matrix(swapped, gt[:1])[0, 0] == pytest.approx(3.5)


# -- AP --------------------------------------------------------------------------------------


def test_ground_truth_as_prediction_is_perfect():
    gt = labelled_frames()
    r = open_loop_metrics(as_prediction(gt), gt)
    assert r["ap"] == {"0.5": 100.0, "1.0": 100.0, "1.5": 100.0} and r["map"] == 100.0
    assert r["num_gt"] == 5 and r["num_pred"] == 3 * ND and r["frames"] == 3
    assert r["f1"] == {"int": 1.0, "dir": 1.0, "occ": 1.0, "plan": 1.0}
    assert r["lane"]["precision"] == r["lane"]["recall"] == 1.0
    assert r["speed_mae"] == 0.0 and r["signal"]["accuracy"] == 1.0
    assert json.loads(json.dumps(r)) == r


def test_edges_shifted_by_more_than_a_threshold():
    gt = cat(frame([along_x(0.0), along_x(-3.5)]), frame([along_x(5.0)]))
    pred = as_prediction(gt, points=gt["points"] + np.array([0.0, 0.75], np.float32))
    r = open_loop_metrics(pred, gt)
    assert r["ap"] == {"0.5": 0.0, "1.0": 100.0, "1.5": 100.0}
    assert r["map"] == pytest.approx(200 / 3)


def ap_frames(fp_score: float, b_shift: float = 0.0):
    """Frame 1: gt A, prediction on A (0.9). Frame 2: gt B, a far false positive (``fp_score``), and a
    prediction on B shifted sideways by ``b_shift`` (0.7)."""
    gt = cat(frame([along_x(0.0)]), frame([along_x(10.0)]))
    points = np.zeros((2, ND, NP, 2), np.float32)
    points[0, 0] = along_x(0.0)
    points[1, 0], points[1, 1] = far(), along_x(10.0 + b_shift)
    score = np.array([[0.9, 0, 0, 0], [fp_score, 0.7, 0, 0]])
    return as_prediction(gt, score=score, points=points), gt


def test_two_frames_by_hand():
    # Ranked: A-hit (0.9), far FP (0.8), B-hit (0.7), then the six score-0 padding predictions.
    # Within 1.0 and 1.5 m: TP, FP, TP -> recall 0.5, 0.5, 1; precision 1, 1/2, 2/3;
    #   envelope over recall: 1 up to 0.5, then 2/3 -> AP = 0.5 * 1 + 0.5 * 2/3 = 83.33 %.
    # At 0.5 m B (0.75 m off) is missed: TP, FP, FP -> AP = 0.5 * 1 = 50 %.
    r = open_loop_metrics(*ap_frames(fp_score=0.8, b_shift=0.75))
    assert r["ap"]["1.0"] == pytest.approx(250 / 3) and r["ap"]["1.5"] == pytest.approx(250 / 3)
    assert r["ap"]["0.5"] == pytest.approx(50.0)
    assert r["map"] == pytest.approx((50 + 2 * 250 / 3) / 3)


def test_lane_detection_at_each_score_cut_off_by_hand():
    # ap_frames' layout with scores between the cut-offs: A-hit 0.85, far FP 0.75, B-hit 0.65
    # (within 1 m), padding at 0; 2 lanes to find.
    #   cut-off 0.9:        nothing        -> tp 0, fp 0, fn 2
    #   0.8:                A              -> P 1,   R 0.5, F1 2/3
    #   0.7:                A, FP          -> P 0.5, R 0.5, F1 0.5
    #   0.6 and below:      A, FP, B       -> P 2/3, R 1,   F1 0.8 (the best; 0.6 the highest cut-off giving it)
    pred, gt = ap_frames(fp_score=0.75)
    pred["score"][0, 0], pred["score"][1, 1] = 0.85, 0.65
    r = open_loop_metrics(pred, gt)
    points = {p["min_score"]: p for p in r["operating_points"]}
    assert (points[0.9]["tp"], points[0.9]["fp"], points[0.9]["fn"]) == (0, 0, 2)
    assert points[0.8]["precision"] == 1.0 and points[0.8]["recall"] == 0.5
    assert points[0.7]["f1"] == pytest.approx(0.5)
    for cut in (0.6, 0.5, 0.05):
        assert (points[cut]["tp"], points[cut]["fp"], points[cut]["fn"]) == (2, 1, 0)
        assert points[cut]["f1"] == pytest.approx(0.8)
    assert r["best_min_score"] == 0.6
    # At the predictor's own min_score the cut-off agrees with the detected-lane figures.
    assert points[0.5]["f1"] == pytest.approx(r["lane"]["f1"])


def test_a_false_positive_above_a_true_positive_lowers_ap():
    # Below every true positive the false positive costs nothing (100 %); above one, 100 - 83.33 = 16.67 points.
    low = open_loop_metrics(*ap_frames(fp_score=0.6))["ap"]["1.0"]
    high = open_loop_metrics(*ap_frames(fp_score=0.8))["ap"]["1.0"]
    assert low == pytest.approx(100.0) and low - high == pytest.approx(100 / 6)


def test_a_second_prediction_of_one_lane_is_a_false_positive():
    gt = frame([along_x(0.0)])
    points = np.zeros((1, ND, NP, 2), np.float32)
    points[0, :2] = along_x(0.0), along_x(0.1)
    pred = as_prediction(gt, score=[[0.8, 0.9, 0, 0]], points=points)
    r = open_loop_metrics(pred, gt)
    # the 0.9 one takes the lane; the 0.8 one is a false positive ranked after it: AP still 100,
    # lane precision 1/2 (both over min_score), recall 1
    assert r["ap"]["0.5"] == 100.0
    assert (r["lane"]["tp"], r["lane"]["fp"], r["lane"]["fn"]) == (1, 1, 0)


def test_a_prediction_takes_the_nearest_unmatched_ground_truth():
    # Two overlapping gts 0.5 m apart. p1 (0.9) lies on A; p2 (0.8) is 0.1 m from A and 0.4 m from B.
    # A is taken, so p2 takes B (MapTR's tpfp would count p2 a false positive): AP 100 at 0.5 m.
    gt = frame([along_x(0.0), along_x(0.5)])
    points = np.zeros((1, ND, NP, 2), np.float32)
    points[0, :2] = along_x(0.0), along_x(0.1)
    r = open_loop_metrics(as_prediction(gt, score=[[0.9, 0.8, 0, 0]], points=points), gt)
    assert r["ap"]["0.5"] == 100.0


def test_an_empty_frame_changes_nothing():
    pred, gt = ap_frames(fp_score=0.8, b_shift=0.75)
    empty = frame(speed=10.0)
    empty_pred = as_prediction(empty, points=np.broadcast_to(far(), (1, ND, NP, 2)))
    base = open_loop_metrics(pred, gt)
    more = open_loop_metrics(cat(pred, empty_pred), cat(gt, empty))
    keys = ("ap", "map", "lane", "attributes", "num_gt")
    assert {k: more[k] for k in keys} == {k: base[k] for k in keys}
    assert more["num_pred"] == base["num_pred"] + ND and more["frames"] == 3


def test_frames_with_lanes_but_no_prediction_lower_recall():
    seen = frame([along_x(0.0), along_x(3.5)])
    unseen = frame([along_x(0.0), along_x(3.5)])
    nothing = np.broadcast_to(far(), (1, ND, NP, 2))
    pred = cat(as_prediction(seen), as_prediction(unseen, score=np.zeros((1, ND)), points=nothing))
    r = open_loop_metrics(pred, cat(seen, unseen))
    # 2 of 4 lanes found at precision 1, then only false positives: AP = 0.5 * 1 = 50 %
    assert r["ap"]["1.0"] == pytest.approx(50.0)
    assert r["lane"]["recall"] == 0.5 and r["lane"]["precision"] == 1.0


def test_no_prediction_near_any_lane():
    gt = frame([along_x(0.0), along_x(3.5)])
    r = open_loop_metrics(as_prediction(gt, points=np.broadcast_to(far(), (1, ND, NP, 2))), gt)
    assert r["ap"] == {"0.5": 0.0, "1.0": 0.0, "1.5": 0.0} and r["lane"]["recall"] == 0.0
    assert r["attributes"]["plan"]["f1"] is None  # no matched lane: nothing to compare


def test_lane_recall_by_kind_by_hand():
    # Frame 0: A along x from 2 to 8 m (nearest point (2, 1.75): 2.7 m), planned, road, ego direction;
    #          B from 25 to 35 m at y = 10 (nearest (25, 8.25): 26.3 m), not planned, junction, opposite.
    # Frame 1: C from 12 to 20 m (nearest (12, 1.75): 12.1 m), not planned, road, ego direction;
    #          D from 45 to 50 m (nearest (45, 1.75): 45.0 m), planned, junction, ego direction.
    # A, C and D are predicted exactly; B is not (its prediction lies far away).
    plan0 = np.zeros((2, NP), np.uint8)
    plan0[0, [1, 5]] = 1  # one planned cross-section is enough
    f0 = frame([along_x(0.0, 2.0, 8.0), along_x(10.0, 25.0, 35.0)], int_=[0, 1], dir_=[1, 0], plan=plan0)
    plan1 = np.zeros((2, NP), np.uint8)
    plan1[1] = 1
    f1 = frame([along_x(0.0, 12.0, 20.0), along_x(0.0, 45.0, 50.0)], int_=[0, 1], dir_=[1, 1], plan=plan1)
    gt = cat(f0, f1)
    points = gt["points"].copy()
    points[0, 1] = far()
    r = open_loop_metrics(as_prediction(gt, points=points), gt)
    got = {kind: (d["lanes"], d["recall"]) for kind, d in r["recall_by"].items()}
    assert got == {
        "planned": (2, 1.0),  # A, D
        "not planned": (2, 0.5),  # B missed, C
        "junction": (2, 0.5),  # B missed, D
        "road": (2, 1.0),  # A, C
        "ego direction": (3, 1.0),  # A, C, D
        "opposite": (1, 0.0),  # B
        "nearest < 10 m": (1, 1.0),  # A (the padding slots at the origin are not lanes)
        "nearest 10-20 m": (1, 1.0),  # C
        "nearest 20-40 m": (1, 0.0),  # B
        "nearest >= 40 m": (1, 1.0),  # D
    }
    assert r["lane"]["recall"] == 0.75
    assert re.search(r"^  opposite +1 +0\.000$", format_table(r), re.M)


def test_average_precision_interpolates_precision():
    # Ranked TP, FP, FP, TP, TP (scores given out of order): precision 1, 1/2, 1/3, 1/2, 3/5.
    # Interpolated (best precision at a higher recall) at the TPs: 1, 3/5, 3/5.
    # 3 gts: AP = (1 + 0.6 + 0.6) / 3; 4 gts (one never found): (1 + 0.6 + 0.6) / 4.
    score = np.array([0.6, 0.9, 0.7, 0.8, 0.5])
    tp = np.array([[1], [1], [0], [0], [1]], bool)
    assert average_precision(score, tp, 3)[0] == pytest.approx(2.2 / 3)
    assert average_precision(score, tp, 4)[0] == pytest.approx(0.55)


def test_average_precision_without_ground_truth_is_undefined():
    assert np.isnan(average_precision(np.array([0.5]), np.zeros((1, 2), bool), 0)).all()
    gt = frame()
    r = open_loop_metrics(as_prediction(gt, score=[[0.9, 0, 0, 0]]), gt)
    assert r["ap"]["1.0"] is None and r["map"] is None and r["lane"]["recall"] is None
    assert r["lane"]["precision"] == 0.0  # one detected lane, none real


# -- lanes and attributes --------------------------------------------------------------------


def test_attribute_f1_on_matched_lanes():
    occ = np.ones((3, NP), np.uint8)
    occ[0, [1, 5]] = 0  # lane 0, cross-section 1 occupied (both its points)
    plan = np.zeros((3, NP), np.uint8)
    plan[0, [0, 1, 4, 5]] = 1
    gt = frame([along_x(0.0), along_x(3.5), along_x(-3.5)], int_=[1, 0, 0], dir_=[1, 1, 1], occ=occ, plan=plan)
    points = np.zeros((1, ND, NP, 2), np.float32)
    points[0, :4] = along_x(0.0), along_x(3.5), far(), along_x(-3.5)
    pred = as_prediction(gt, score=[[0.9, 0.9, 0.9, 0.3]], points=points)
    # lane 1 wrongly a junction lane; neither the unmatched far one nor the one on lane 2 under
    # min_score (a miss, not a detection) counts, though both say junction too
    pred["int_prob"][0] = [0.9, 0.8, 1.0, 1.0]
    pred["dir_prob"][0] = [0.9, 0.2, 1.0, 1.0]  # lane 1's dir missed
    pred["occ_prob"][0, 0] = [1, 0, 0, 1, 1, 0, 1, 1]  # occupied said at 1, 2, 5: 1 and 5 right, 2 wrong
    pred["occ_prob"][0, 1] = 1.0
    pred["plan_prob"][0, 0] = [1, 0, 0, 0, 1, 1, 0, 0]  # planned said at 0, 4, 5: all right, 1 missed
    pred["plan_prob"][0, 1] = [0, 0, 0, 0, 0, 0, 0, 1]  # one wrong planned point
    r = open_loop_metrics(pred, gt)
    a = r["attributes"]
    # int: tp 1 (lane 0), fp 1 (lane 1) -> P 1/2, R 1, F1 2/3
    assert (a["int"]["tp"], a["int"]["fp"], a["int"]["fn"]) == (1, 1, 0) and a["int"]["f1"] == pytest.approx(2 / 3)
    # dir: tp 1, fn 1 -> P 1, R 1/2, F1 2/3
    assert (a["dir"]["tp"], a["dir"]["fp"], a["dir"]["fn"]) == (1, 0, 1) and a["dir"]["precision"] == 1.0
    # occ (positive = occupied) over the 16 matched points: tp 2, fp 1, fn 0 -> F1 4/5
    assert (a["occ"]["tp"], a["occ"]["fp"], a["occ"]["fn"]) == (2, 1, 0) and a["occ"]["f1"] == pytest.approx(0.8)
    # plan: tp 3, fp 1, fn 1 -> F1 6/8
    assert (a["plan"]["tp"], a["plan"]["fp"], a["plan"]["fn"]) == (3, 1, 1) and a["plan"]["f1"] == 0.75
    # lanes at score >= 0.5 within 1 m: 2 matched, the far one a false positive, lane 2 missed
    assert (r["lane"]["tp"], r["lane"]["fp"], r["lane"]["fn"]) == (2, 1, 1)
    assert r["f1"]["plan"] == 0.75


def test_streaming_equals_one_batch():
    gt = labelled_frames()
    pred = as_prediction(gt, points=gt["points"] + np.array([0.3, 0.6], np.float32))
    pred["score"] = np.array([[0.9, 0.4, 0.7, 0.1], [0.8, 0.95, 0.2, 0.3], [0.6, 0, 0, 0]], np.float32)
    pred["speed"] = pred["speed"] + np.float32(1.5)
    whole = open_loop_metrics(pred, gt)
    m = OpenLoopMetrics()
    for s in (slice(0, 1), slice(1, 3)):
        m.update({k: v[s] for k, v in pred.items()}, {k: v[s] for k, v in gt.items()})
    assert m.compute() == whole
    assert whole["speed_mae"] == pytest.approx(1.5)


# -- signal ----------------------------------------------------------------------------------


def test_signal_confusion_and_per_class_figures():
    truth = [0, 0, 0, 3, 3, 3, 3, 1, 2, 2]
    said = [0, 0, 3, 3, 3, 3, 0, 1, 1, 2]
    gt = cat(*(frame(signal=s) for s in truth))
    pred = as_prediction(gt)
    pred["signal_prob"] = np.eye(4, dtype=np.float32)[said]
    s = open_loop_metrics(pred, gt)["signal"]
    assert s["confusion"] == [[2, 0, 0, 1], [0, 1, 0, 0], [0, 1, 1, 0], [1, 0, 0, 3]]
    assert s["accuracy"] == pytest.approx(0.7)
    np.testing.assert_allclose(s["precision"], [2 / 3, 1 / 2, 1.0, 3 / 4])
    np.testing.assert_allclose(s["recall"], [2 / 3, 1.0, 1 / 2, 3 / 4])
    assert s["support"] == [3, 1, 2, 4]
    assert s["red"] == {"precision": 0.75, "recall": 0.75}


# -- running a predictor over a labelled dataset ---------------------------------------------


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    from php_cli.label.dataset import label_dataset

    raw = write_raw(tmp_path_factory.mktemp("raw") / "raw")
    out = tmp_path_factory.mktemp("labelled") / "labelled"
    label_dataset(raw, out)
    return LabelledDataset(out)


class Oracle:
    """A stand-in predictor that returns the labels of ``frames``, in order, as predictions."""

    def __init__(self, ds: LabelledDataset, frames, label_config=None, cameras=None) -> None:
        self.label_config = label_config or ds.config
        self.camera_names = tuple(cameras or ds.camera_names)
        self.min_score = 0.5
        self.path = Path("fake.pt")
        self._ds, self._frames, self.calls = ds, list(frames), []

    def predict_batch(self, images, target_point):
        assert set(images) == set(self.camera_names)
        n = len(target_point)
        self.calls.append(n)
        done = sum(self.calls) - n
        gt = self._ds.labels_batch(self._frames[done : done + n])
        return [
            Prediction.from_arrays(
                points=gt["points"][b],
                score=gt["valid"][b].astype(np.float32),
                int_prob=gt["int"][b],
                dir_prob=gt["dir"][b],
                occ_prob=gt["occ"][b],
                plan_prob=gt["plan"][b],
                speed=float(gt["speed"][b]),
                signal_prob=np.eye(4)[gt["signal"][b]],
                target_point=target_point[b],
            )
            for b in range(n)
        ]


def test_run_open_loop_on_a_labelled_dataset(labelled):
    oracle = Oracle(labelled, range(len(labelled)))
    r = run_open_loop(oracle, labelled, batch_size=4, progress=False)
    assert oracle.calls == [4, 4, 1]
    assert r["frames"] == 9 and r["num_gt"] == int(labelled.labels_batch(range(9))["valid"].sum()) > 0
    assert r["map"] == 100.0 and r["f1"]["plan"] == 1.0 and r["speed_mae"] == 0.0
    assert r["dataset"] == str(labelled.root) and r["checkpoint"] == "fake.pt"
    assert r["config"]["min_score"] == 0.5


def test_run_open_loop_on_evenly_spread_frames(labelled):
    # 3 of 9 frames, evenly spread: 0, 4, 8 (the oracle answers with those frames' labels)
    r = run_open_loop(Oracle(labelled, [0, 4, 8]), labelled, frames=3, progress=False)
    assert r["frames"] == 3 and r["map"] == 100.0


def test_run_open_loop_refuses_another_label_layout(labelled):
    other = LabelConfig(nd=labelled.config.nd, np=labelled.config.np + 2)
    n, root = labelled.config.nd, re.escape(str(labelled.root))
    with pytest.raises(
        LayoutError,
        match=rf"^fake.pt: does not fit {root}: N_d x N_p {n}x{other.np - 2} vs the network's {n}x{other.np}$",
    ):
        run_open_loop(Oracle(labelled, [], label_config=other), labelled, progress=False)
    with pytest.raises(LayoutError, match=r"no camera\(s\) top, which the network reads$"):
        run_open_loop(Oracle(labelled, [], cameras=["front", "top"]), labelled, progress=False)
    r = run_open_loop(Oracle(labelled, range(9), cameras=["back", "front"]), labelled, progress=False)
    assert r["map"] == 100.0  # a network reading some of the dataset's cameras fits it


def test_format_table():
    gt = labelled_frames()
    text = format_table(open_loop_metrics(as_prediction(gt), gt))
    lines = text.splitlines()
    assert lines[0] == "Open loop: 3 frames, 5 ground-truth lanes, 12 predictions"
    assert "  @0.5 m   @1.0 m   @1.5 m     mean" in text and "   100.00   100.00   100.00   100.00" in text
    assert any(line.startswith("  plan (points)") and line.endswith("1.000    1.000    1.000") for line in lines)
    assert "Red light: precision 1.000, recall 1.000" in text
    assert re.search(r"^  yellow +- +- +0$", text, re.M)  # no yellow light: precision and recall undefined


def test_config_is_checked():
    with pytest.raises(ValueError, match="spacing"):
        OpenLoopMetrics(OpenLoopConfig(spacing=0.0))
    with pytest.raises(ValueError, match="thresholds"):
        OpenLoopMetrics(OpenLoopConfig(thresholds=()))


def test_stack_labels_form_is_accepted():
    # the labeller's stack_labels output is the gt form
    gt = labelled_frames()
    labels = [unstack_label(gt, i) for i in range(3)]
    r = open_loop_metrics(as_prediction(gt), stack_labels(labels, CFG))
    assert r["map"] == 100.0


def red_frames(red_probs, signals):
    gt = cat(*[frame([along_x(0.0)], signal=s) for s in signals])
    pred = as_prediction(gt)
    prob = np.zeros((len(signals), 4), np.float32)
    prob[:, 0] = 1.0 - np.asarray(red_probs)
    prob[:, 3] = red_probs
    pred["signal_prob"] = prob
    return pred, gt


def test_red_recall_at_precision_by_hand():
    # Ranked by p(red): 0.9 red, 0.8 red, 0.7 none, 0.6 red, 0.1 none (3 red frames).
    # Cut-offs: 0.9 -> 1/1 precise, recall 1/3; 0.8 -> 2/2, recall 2/3; 0.7 -> 2/3 < 0.9; 0.6 -> 3/4; 0.1 -> 3/5.
    r = open_loop_metrics(*red_frames([0.9, 0.8, 0.7, 0.6, 0.1], [3, 3, 0, 3, 0]))["signal"]["red_at_precision"]
    assert r["recall"] == pytest.approx(2 / 3) and r["threshold"] == pytest.approx(0.8)
    # A none frame that ties at 0.8 comes in with the red one (2 of 3 then): only the 0.9 cut-off is left.
    r = open_loop_metrics(*red_frames([0.9, 0.8, 0.8, 0.7, 0.6, 0.1], [3, 3, 0, 0, 3, 0]))["signal"]
    assert r["red_at_precision"]["recall"] == pytest.approx(1 / 3)
    # No red frame at all: undefined, not zero.
    assert open_loop_metrics(*red_frames([0.2, 0.1], [0, 0]))["signal"]["red_at_precision"]["recall"] is None
