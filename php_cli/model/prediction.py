"""What the network says about one frame: a double-edge prediction with its scores.

:class:`Prediction` has every field of :class:`~php_cli.label.double_edge.DoubleEdgeLabel`
(decisions: ``valid``, ``int``, ``dir``, ``occ``, ``plan``, ``signal``) plus the scores
and probabilities those decisions came from, so the interpreter, open-loop metrics and
``php export`` all read one object. Decisions are thresholded at 0.5, ``valid`` at the
predictor's ``min_score``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from php_cli.label.double_edge import DoubleEdgeLabel


@dataclass
class Prediction(DoubleEdgeLabel):
    """A :class:`DoubleEdgeLabel` as predicted, with probabilities.

    ``points`` (nd, np, 2) float32 [m], ego frame, left-edge points then right-edge points,
    each in the lane's driving direction; ``lane_id`` is the query index for valid lanes
    and -1 otherwise; ``target_point`` is the target point the network was given.
    """

    score: np.ndarray = None  # (nd,) float32, lane existence probability
    int_prob: np.ndarray = None  # (nd,) float32, P(int = 1)
    dir_prob: np.ndarray = None  # (nd,) float32, P(dir = 1)
    occ_prob: np.ndarray = None  # (nd, np) float32, P(occ = 1), i.e. P(free)
    plan_prob: np.ndarray = None  # (nd, np) float32, P(plan = 1)
    signal_prob: np.ndarray = None  # (4,) float32, none / green / yellow / red

    def as_label(self) -> DoubleEdgeLabel:
        """The decisions alone, as a plain :class:`DoubleEdgeLabel`."""
        return DoubleEdgeLabel(
            points=self.points,
            valid=self.valid,
            lane_id=self.lane_id,
            int=self.int,
            dir=self.dir,
            occ=self.occ,
            plan=self.plan,
            speed=self.speed,
            signal=self.signal,
            target_point=self.target_point,
        )

    @staticmethod
    def from_arrays(
        *,
        points: np.ndarray,
        score: np.ndarray,
        int_prob: np.ndarray,
        dir_prob: np.ndarray,
        occ_prob: np.ndarray,
        plan_prob: np.ndarray,
        speed: float,
        signal_prob: np.ndarray,
        target_point: np.ndarray,
        min_score: float = 0.5,
    ) -> Prediction:
        """Decisions from probabilities: lanes with ``score >= min_score`` are valid, the rest 0."""
        score = np.asarray(score, np.float32)
        valid = score >= min_score
        nd = len(score)
        return Prediction(
            points=np.asarray(points, np.float32),
            valid=valid,
            lane_id=np.where(valid, np.arange(nd), -1).astype(np.int32),
            int=((np.asarray(int_prob) >= 0.5) & valid).astype(np.uint8),
            dir=((np.asarray(dir_prob) >= 0.5) & valid).astype(np.uint8),
            occ=((np.asarray(occ_prob) >= 0.5) & valid[:, None]).astype(np.uint8),
            plan=((np.asarray(plan_prob) >= 0.5) & valid[:, None]).astype(np.uint8),
            speed=float(speed),
            signal=int(np.argmax(signal_prob)),
            target_point=np.asarray(target_point, np.float32).reshape(2),
            score=score,
            int_prob=np.asarray(int_prob, np.float32),
            dir_prob=np.asarray(dir_prob, np.float32),
            occ_prob=np.asarray(occ_prob, np.float32),
            plan_prob=np.asarray(plan_prob, np.float32),
            signal_prob=np.asarray(signal_prob, np.float32),
        )
