"""Open-loop metrics: how well the network's double-edges, attributes, speed and signal match the labels.

Owns the figures of ``php eval --open-loop`` and of the training loop's validation; the
definitions are in ``docs/open_loop.md``. In short:

- **Chamfer AP** (MapTR's protocol, one class): a double-edge is one instance; each of its two
  edges is resampled evenly along its arc length (:func:`resample_edges`); the distance of a
  prediction to a ground truth is the mean over the two edges of MapTR's Chamfer distance
  (:func:`chamfer_matrix`). Predictions of all frames are ranked by existence score; in each
  frame they take, in score order, the nearest unmatched ground truth within the threshold;
  AP is the VOC area under the interpolated precision-recall curve, in percent; ``map`` is
  the mean over the thresholds.
- **Lanes and attributes**: predictions with ``score >= min_score`` matched the same way at
  ``match_threshold`` give the lane precision/recall and, over the matched pairs, the
  precision/recall/F1 of ``int``, ``dir`` (per lane) and ``occ`` (positive = occupied),
  ``plan`` (per point, point ``k`` against point ``k``); the lane recall split by kind of
  ground-truth lane (``recall_by``: planned, junction, direction, distance; :func:`lane_kinds`).
- **Speed** MAE [m/s] and **signal** accuracy, per-class precision/recall and confusion matrix
  (rows ground truth, columns predicted), red light called out.

Everything is numpy. :class:`OpenLoopMetrics` accumulates counts batch by batch (validation
runs over thousands of frames); :func:`open_loop_metrics` is one batch;
:func:`run_open_loop` runs a predictor over a labelled dataset. Undefined figures (a ratio
with a zero denominator, AP without any ground truth) are ``None``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from php_cli.dataset.format import DatasetError
from php_cli.model.layout import check_predictor
from php_cli.model.prediction import Prediction
from php_cli.progress import progress_bar
from php_cli.world.scene import SIGNAL_NAMES

PRED_KEYS = ("points", "score", "int_prob", "dir_prob", "occ_prob", "plan_prob", "speed", "signal_prob")
GT_KEYS = ("points", "valid", "int", "dir", "occ", "plan", "speed", "signal")
ATTRIBUTES = ("int", "dir", "occ", "plan")
RED = SIGNAL_NAMES.index("red")
RED_PRECISION = 0.9  # the red-light operating point is the best recall at this precision or more (issue 8's goal)
# Lane recall is broken down by these kinds of ground-truth lane (``recall_by``); distance bins are of the lane's
# nearest point to the ego [m].
DISTANCE_BINS = (10.0, 20.0, 40.0)
RECALL_KINDS = (
    "planned",
    "not planned",
    "junction",
    "road",
    "ego direction",
    "opposite",
    "nearest < 10 m",
    "nearest 10-20 m",
    "nearest 20-40 m",
    "nearest >= 40 m",
)
SCORE_GRID = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 0.9)  # existence cut-offs reported
_PAD = 1e6  # [m] where padded samples sit: never the nearest point of a real one (see _pair_chamfer)
_CHUNK = 1 << 22  # distance entries computed at once (memory bound of the dense step)
_BUCKET = 16  # sample counts are rounded up to a multiple of this to group pairs (see _pair_chamfer)


@dataclass(frozen=True)
class OpenLoopConfig:
    thresholds: tuple[float, ...] = (0.5, 1.0, 1.5)  # Chamfer distance thresholds of the APs [m] (MapTR's)
    spacing: float = 0.5  # edges are resampled at most this far apart along their arc length [m]
    max_points: int = 256  # cap on samples per edge, so that a wild zig-zag prediction costs a bounded time
    match_threshold: float = 1.0  # Chamfer distance within which lanes match for the lane and attribute figures [m]
    min_score: float = 0.5  # existence score from which a prediction is a detected lane (the predictor's min_score)

    def validate(self) -> OpenLoopConfig:
        """Raise ``ValueError`` naming the first bad field; return ``self``."""
        if not self.thresholds or not all(np.isfinite(t) and t > 0 for t in self.thresholds):
            raise ValueError(f"thresholds must be positive distances [m], got {self.thresholds!r}")
        if not (np.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"spacing must be positive [m], got {self.spacing!r}")
        if self.max_points < 2:
            raise ValueError(f"max_points must be >= 2, got {self.max_points!r}")
        if not (np.isfinite(self.match_threshold) and self.match_threshold > 0):
            raise ValueError(f"match_threshold must be positive [m], got {self.match_threshold!r}")
        return self

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["thresholds"] = [float(t) for t in self.thresholds]
        return d


# -- geometry ------------------------------------------------------------------------------


def _ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(s, s + n)`` for each start and length."""
    ends = np.cumsum(lengths)
    return np.repeat(starts - ends + lengths, lengths) + np.arange(ends[-1] if len(ends) else 0)


def resample_edges(edges: np.ndarray, spacing: float, max_points: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Resample polylines evenly along their arc length.

    An edge of length ``L`` gets ``n = ceil(L / spacing) + 1`` samples (at least 2, at most
    ``max_points``), ``L / (n - 1)`` apart, from its first vertex to its last: two equal
    polylines give equal samples, and a translated polyline the translated samples.

    :param edges: (M, k, 2) polylines [m], k >= 2
    :param spacing: largest distance between samples [m]
    :return: samples (S, 2) float64 [m], all edges' one after another, and offsets (M + 1,):
        edge ``m``'s samples are ``samples[offsets[m]:offsets[m + 1]]``
    """
    e = np.asarray(edges, np.float64)
    m, k = e.shape[:2]
    seg = np.diff(e, axis=1)  # (M, k-1, 2)
    seg_len = np.hypot(seg[..., 0], seg[..., 1])
    cum = np.concatenate([np.zeros((m, 1)), np.cumsum(seg_len, axis=1)], axis=1)  # (M, k)
    length = cum[:, -1]
    n = np.clip(np.ceil(length / spacing - 1e-9).astype(np.int64) + 1, 2, max_points)
    offsets = np.concatenate([[0], np.cumsum(n)])
    edge = np.repeat(np.arange(m), n)  # (S,)
    j = np.arange(offsets[-1]) - offsets[edge]
    s = np.minimum(j / (n - 1)[edge], 1.0) * length[edge]  # arc length of each sample
    seg_of = np.clip((cum[edge] <= s[:, None]).sum(-1) - 1, 0, k - 2)
    start, along = cum[edge, seg_of], seg_len[edge, seg_of]
    t = np.clip(np.divide(s - start, along, out=np.zeros_like(s), where=along > 0), 0.0, 1.0)
    return e[edge, seg_of] + t[:, None] * seg[edge, seg_of], offsets


class _Samples:
    """Resampled double-edges: instance ``i`` has edges ``2 i`` (left) and ``2 i + 1`` (right)."""

    def __init__(self, points: np.ndarray, spacing: float, max_points: int) -> None:
        n, n_p = points.shape[:2]
        self.points, self.offsets = resample_edges(points.reshape(n * 2, n_p // 2, 2), spacing, max_points)
        self.count = np.diff(self.offsets)
        starts = self.offsets[:-1]
        self.lo = np.minimum.reduceat(self.points, starts, axis=0).reshape(n, 2, 2) if n else np.zeros((0, 2, 2))
        self.hi = np.maximum.reduceat(self.points, starts, axis=0).reshape(n, 2, 2) if n else np.zeros((0, 2, 2))

    def edges(self, instances: np.ndarray) -> np.ndarray:
        """(c,) instances -> (c, 2) their edges."""
        return instances[:, None] * 2 + np.arange(2)

    def padded(self, edges: np.ndarray, width: int, pad: float) -> tuple[np.ndarray, np.ndarray]:
        """Samples of ``edges`` (c, 2) as (c, 2, width, 2) float32, missing ones at ``(pad, pad)``; mask (c, 2, width)."""
        j = np.arange(width)
        mask = j < self.count[edges][..., None]
        idx = np.where(mask, self.offsets[edges][..., None] + j, 0)
        return np.where(mask[..., None], self.points[idx], pad).astype(np.float32), mask

    def mean_gap(self, edges: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Mean distance [m] of the samples of ``edges`` (c, 2) to a box per edge (c, 2, 2): (c, 2)."""
        flat = edges.reshape(-1)
        count = self.count[flat]
        idx = _ranges(self.offsets[flat], count)
        owner = np.repeat(np.arange(len(flat)), count)
        p = self.points[idx]
        gap = _box_gap(p, p, lo.reshape(-1, 2)[owner], hi.reshape(-1, 2)[owner])
        return (np.bincount(owner, gap, minlength=len(flat)) / np.maximum(count, 1)).reshape(edges.shape)


def _box_gap(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray) -> np.ndarray:
    """Distance [m] between axis-aligned boxes (corners (..., 2), broadcast); a point is a box with lo = hi."""
    gap = np.maximum(0.0, np.maximum(lo_b - hi_a, lo_a - hi_b))
    return np.hypot(gap[..., 0], gap[..., 1])


def _pair_chamfer(a: _Samples, ia: np.ndarray, b: _Samples, ib: np.ndarray) -> np.ndarray:
    """Chamfer distance [m] of instance pairs ``(a's ia[c], b's ib[c])``: (c,).

    Per edge ``(mean_a min_b |a - b| + mean_b min_a |a - b|) / 2`` over the samples, then
    the mean of the two edges.
    """
    out = np.empty(len(ia))
    if len(ia) == 0:
        return out
    ea, eb = a.edges(ia), b.edges(ib)
    # Pairs go in buckets of similar sample counts, each padded to its own longest edge only.
    na = -(-a.count[ea].max(-1, initial=0) // _BUCKET) * _BUCKET
    nb = -(-b.count[eb].max(-1, initial=0) // _BUCKET) * _BUCKET
    order = np.lexsort((nb, na))
    starts = np.flatnonzero(np.r_[True, (np.diff(na[order]) != 0) | (np.diff(nb[order]) != 0)])
    for s0, s1 in zip(starts, np.r_[starts[1:], len(order)], strict=True):
        members = order[s0:s1]
        ka, kb = int(na[members[0]]), int(nb[members[0]])
        per = max(1, _CHUNK // (2 * ka * kb))
        for c0 in range(0, len(members), per):
            m = members[c0 : c0 + per]
            # Padding of a and of b sits far apart on opposite sides: never the nearest to a real sample.
            pa, ma = a.padded(ea[m], ka, _PAD)
            pb, mb = b.padded(eb[m], kb, -_PAD)
            dx = pa[..., :, None, 0] - pb[..., None, :, 0]  # (c, 2, K, K')
            dy = pa[..., :, None, 1] - pb[..., None, :, 1]
            d2 = dx * dx + dy * dy
            ab = (np.sqrt(d2.min(axis=3)) * ma).sum(-1) / ma.sum(-1)  # (c, 2)
            ba = (np.sqrt(d2.min(axis=2)) * mb).sum(-1) / mb.sum(-1)
            out[m] = ((ab + ba) / 2).mean(-1)
    return out


def _batch_costs(
    pred_points: np.ndarray, gt_points: np.ndarray, gt_valid: np.ndarray, spacing: float, max_points: int, limit: float
) -> np.ndarray:
    """Chamfer distances (B, P, G) [m] of every frame's predictions to its valid ground truth; inf where over ``limit``.

    Only the pairs that may be within ``limit`` are computed in full: every sample of an
    edge is at least its distance to the other edge's bounding box from the other edge's
    samples, so the mean of those distances (and, below it, the gap between the two boxes)
    bounds the Chamfer distance from below.
    """
    b, p, n_p = pred_points.shape[:3]
    g = gt_points.shape[1]
    cost = np.full((b, p, g), np.inf)
    gt_rows = np.flatnonzero(np.asarray(gt_valid).reshape(-1))
    if len(gt_rows) == 0 or p == 0:
        return cost
    ps = _Samples(np.asarray(pred_points).reshape(b * p, n_p, 2), spacing, max_points)
    gs = _Samples(np.asarray(gt_points).reshape(b * g, n_p, 2)[gt_rows], spacing, max_points)
    frame = gt_rows // g
    pred_rows = frame[:, None] * p + np.arange(p)  # (nG, P): the predictions of each gt's frame
    bound = _box_gap(gs.lo[:, None], gs.hi[:, None], ps.lo[pred_rows], ps.hi[pred_rows]).mean(-1)  # (nG, P)
    gi, pi = np.nonzero(bound <= limit)
    rows = pred_rows[gi, pi]
    to_pred = gs.mean_gap(gs.edges(gi), ps.lo[rows], ps.hi[rows])
    to_gt = ps.mean_gap(ps.edges(rows), gs.lo[gi], gs.hi[gi])
    close = ((to_pred + to_gt) / 2).mean(-1) <= limit
    gi, pi, rows = gi[close], pi[close], rows[close]
    cd = _pair_chamfer(ps, rows, gs, gi)
    keep = cd <= limit
    cost[frame[gi[keep]], pi[keep], gt_rows[gi[keep]] % g] = cd[keep]
    return cost


def chamfer_matrix(pred: np.ndarray, gt: np.ndarray, *, spacing: float = 0.5, max_points: int = 256) -> np.ndarray:
    """Chamfer distance of every predicted double-edge to every ground-truth one.

    :param pred: (P, np, 2) double-edges [m], left-edge points then right-edge points
    :param gt: (G, np, 2) double-edges [m], same layout
    :param spacing: resampling step along each edge [m] (:func:`resample_edges`)
    :return: (P, G) [m]: per edge, the mean of the two directed mean nearest-sample
        distances; then the mean of the left and right edges' values
    """
    pred, gt = np.asarray(pred), np.asarray(gt)
    valid = np.ones((1, len(gt)), bool)
    return _batch_costs(pred[None], gt[None], valid, spacing, max_points, np.inf)[0]


def _greedy_match(cost: np.ndarray, score: np.ndarray, limits: np.ndarray, active: np.ndarray) -> np.ndarray:
    """One frame's matching, for several (threshold, eligible predictions) rows at once.

    In descending score order, each eligible prediction takes the nearest ground truth not
    yet taken whose distance is within the row's limit.

    :param cost: (P, G) distances [m], inf where no match is possible
    :param score: (P,) existence scores
    :param limits: (R,) distance limit of each row [m]
    :param active: (R, P) bool, the predictions that take part in each row
    :return: (R, P) matched ground truth of each prediction, -1 for none
    """
    r, p = active.shape
    rows = np.arange(r)
    taken = np.zeros((r, cost.shape[1]), bool)
    match = np.full((r, p), -1, np.int64)
    near = np.isfinite(cost).any(axis=1)
    for i in np.argsort(-score, kind="stable"):
        if not near[i]:
            continue
        ok = (cost[i] <= limits[:, None]) & ~taken & active[:, i, None]
        j = np.where(ok, cost[i], np.inf).argmin(axis=1)
        hit = ok[rows, j]
        taken[rows[hit], j[hit]] = True
        match[rows[hit], i] = j[hit]
    return match


# -- figures -------------------------------------------------------------------------------


def _ratio(num: float, den: float) -> float | None:
    return float(num) / float(den) if den else None


def _prf(tp: int, fp: int, fn: int) -> dict[str, Any]:
    """Precision, recall and F1 (``2 tp / (2 tp + fp + fn)``) with their counts."""
    return {
        "precision": _ratio(tp, tp + fp),
        "recall": _ratio(tp, tp + fn),
        "f1": _ratio(2 * tp, 2 * tp + fp + fn),
        "tp": int(tp),
        "fp": int(fp),
        "fn": int(fn),
    }


def _counts(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(tp, fp, fn) of boolean arrays."""
    return np.array([np.sum(pred & truth), np.sum(pred & ~truth), np.sum(~pred & truth)], np.int64)


def lane_kinds(gt: Mapping[str, np.ndarray]) -> np.ndarray:
    """(len(RECALL_KINDS), B, nd) bool: which kinds of ``RECALL_KINDS`` each ground-truth double-edge is.

    Planned: any of its points has plan = 1 (the lanes the interpreter's path is made of);
    junction / road: int = 1 / 0; ego direction / opposite: dir = 1 / 0; the distance bins:
    the distance [m] from the ego (the origin) to the nearest of its points.
    """
    planned = (np.asarray(gt["plan"]) == 1).any(axis=-1)
    junction = np.asarray(gt["int"]) == 1
    along = np.asarray(gt["dir"]) == 1
    nearest = np.linalg.norm(np.asarray(gt["points"], np.float64), axis=-1).min(axis=-1)
    edges = (0.0, *DISTANCE_BINS, np.inf)
    bins = [(nearest >= lo) & (nearest < hi) for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
    return np.stack([planned, ~planned, junction, ~junction, along, ~along, *bins])


def _kind_counts(gt: Mapping[str, np.ndarray], valid: np.ndarray, matched: np.ndarray) -> np.ndarray:
    """(len(RECALL_KINDS), 2): matched and all valid ground-truth lanes of each kind."""
    kinds = lane_kinds(gt) & valid
    return np.stack([(kinds & matched).sum(axis=(1, 2)), kinds.sum(axis=(1, 2))], axis=1)


def average_precision(score: np.ndarray, tp: np.ndarray, num_gt: int) -> np.ndarray:
    """VOC (area) average precision, as MapTR's ``average_precision(mode='area')``, in [0, 1].

    Predictions are ranked by descending score (ties in the given order). The area under
    the interpolated curve (precision at recall r = the best precision at any recall >= r)
    is, since recall grows by ``1 / num_gt`` at each true positive and nowhere else, the sum
    of that interpolated precision over the true positives, over ``num_gt``.

    :param score: (N,) existence scores
    :param tp: (N, T) bool, each prediction a true positive at each threshold
    :param num_gt: ground truth instances
    :return: (T,) AP per threshold; NaN where ``num_gt`` is 0
    """
    if num_gt == 0:
        return np.full(tp.shape[1], np.nan)
    hits = tp[np.argsort(-score, kind="stable")].T  # (T, N)
    precision = np.cumsum(hits, axis=1) / np.arange(1, hits.shape[1] + 1)
    interpolated = np.maximum.accumulate(precision[:, ::-1], axis=1)[:, ::-1]
    return (interpolated * hits).sum(axis=1) / num_gt


def _key(threshold: float) -> str:
    return str(float(threshold))


class OpenLoopMetrics:
    """Streaming open-loop metrics: :meth:`update` per batch, :meth:`compute` at the end.

    Keeps per prediction only its score and whether it was a true positive at each
    threshold (for AP), and counts for everything else.
    """

    def __init__(self, config: OpenLoopConfig | None = None) -> None:
        self.config = (config or OpenLoopConfig()).validate()
        t = len(self.config.thresholds)
        self.frames = 0
        self.num_gt = 0
        self._scores: list[np.ndarray] = []
        self._tp: list[np.ndarray] = []
        self._tp_empty = np.zeros((0, t), bool)
        self._lane = np.zeros(3, np.int64)  # tp, fp, fn of detected lanes at match_threshold
        self._attr = {name: np.zeros(3, np.int64) for name in ATTRIBUTES}
        self._kinds = np.zeros((len(RECALL_KINDS), 2), np.int64)  # per kind: matched, ground-truth lanes
        self._speed_error = 0.0  # sum of |speed error| [m/s]
        self._confusion = np.zeros((len(SIGNAL_NAMES), len(SIGNAL_NAMES)), np.int64)
        self._red_prob: list[np.ndarray] = []  # per frame: the predicted probability of red
        self._red_true: list[np.ndarray] = []  # ... and whether the light is red

    def update(self, pred: Mapping[str, np.ndarray], gt: Mapping[str, np.ndarray]) -> None:
        """Add a batch of B frames.

        :param pred: ``points`` (B, nd, np, 2) [m], ``score``, ``int_prob``, ``dir_prob`` (B, nd),
            ``occ_prob``, ``plan_prob`` (B, nd, np), ``speed`` (B,) [m/s], ``signal_prob`` (B, 4)
        :param gt: the label batch (``stack_labels`` form): ``points`` (B, nd', np, 2) [m],
            ``valid``, ``int``, ``dir`` (B, nd'), ``occ``, ``plan`` (B, nd', np), ``speed`` (B,)
            [m/s], ``signal`` (B,); nd' may differ from nd, np may not
        """
        cfg = self.config
        pred = {k: np.asarray(pred[k]) for k in PRED_KEYS}
        gt = {k: np.asarray(gt[k]) for k in GT_KEYS}
        b, nd, n_p = pred["points"].shape[:3]
        if gt["points"].shape[0] != b or gt["points"].shape[2] != n_p or n_p % 2:
            raise ValueError(
                f"prediction points {pred['points'].shape} and label points {gt['points'].shape} do not pair up "
                "(same frames and an even, equal number of points per double-edge needed)"
            )
        score = pred["score"].astype(np.float64).reshape(b, nd)
        valid = gt["valid"].astype(bool)
        limits = np.array([*cfg.thresholds, cfg.match_threshold], np.float64)
        cost = _batch_costs(pred["points"], gt["points"], valid, cfg.spacing, cfg.max_points, limits.max())

        tp = np.zeros((b, nd, len(cfg.thresholds)), bool)
        pairs = []  # (frame, prediction, gt) matched at match_threshold among detected lanes
        detected = score >= cfg.min_score
        active = np.ones((len(limits), nd), bool)
        for f in np.flatnonzero(np.isfinite(cost).any(axis=(1, 2))):
            active[-1] = detected[f]
            match = _greedy_match(cost[f], score[f], limits, active)
            tp[f] = (match[:-1] >= 0).T
            i = np.flatnonzero(match[-1] >= 0)
            pairs.append(np.stack([np.full(len(i), f), i, match[-1, i]], axis=1))
        f, i, j = np.concatenate(pairs).T if pairs else np.zeros((3, 0), np.int64)

        self.frames += b
        self.num_gt += int(valid.sum())
        self._scores.append(score.reshape(-1))
        self._tp.append(tp.reshape(-1, len(cfg.thresholds)))
        self._lane += [len(f), int(detected.sum()) - len(f), int(valid.sum()) - len(f)]
        matched = np.zeros(valid.shape, bool)
        matched[f, j] = True
        self._kinds += _kind_counts(gt, valid, matched)
        self._attr["int"] += _counts(pred["int_prob"][f, i] >= 0.5, gt["int"][f, j] == 1)
        self._attr["dir"] += _counts(pred["dir_prob"][f, i] >= 0.5, gt["dir"][f, j] == 1)
        # occ = 1 is free (the paper's convention); the positive class here is occupied.
        self._attr["occ"] += _counts(pred["occ_prob"][f, i] < 0.5, gt["occ"][f, j] == 0)
        self._attr["plan"] += _counts(pred["plan_prob"][f, i] >= 0.5, gt["plan"][f, j] == 1)
        self._speed_error += float(np.abs(pred["speed"].astype(np.float64) - gt["speed"].astype(np.float64)).sum())
        signal = pred["signal_prob"].reshape(b, -1).argmax(axis=1)
        np.add.at(self._confusion, (gt["signal"].astype(np.int64), signal), 1)
        self._red_prob.append(pred["signal_prob"].reshape(b, -1)[:, RED].astype(np.float64))
        self._red_true.append(gt["signal"].astype(np.int64) == RED)

    def operating_points(self, score: np.ndarray, tp: np.ndarray) -> list[dict[str, Any]]:
        """Lane detection precision / recall / F1 for each existence-score cut-off of ``SCORE_GRID``.

        At the AP threshold nearest ``match_threshold``: the matching is greedy in score
        order, so the predictions above a cut-off are matched exactly as they are among all
        of them, and one matching serves every cut-off. The cut-off of the best F1 on a
        validation set is the ``--min-score`` to drive with.
        """
        k = int(np.argmin([abs(t - self.config.match_threshold) for t in self.config.thresholds]))
        out = []
        for cut in SCORE_GRID:
            above = score >= cut
            hits = int(tp[above, k].sum()) if len(tp) else 0
            out.append({"min_score": cut, **_prf(hits, int(above.sum()) - hits, self.num_gt - hits)})
        return out

    def red_at_precision(self) -> dict[str, Any]:
        """The best red-light recall with a precision of at least ``RED_PRECISION``, over every
        cut-off of the predicted red probability (red when ``p(red) >= threshold``, whatever
        the other classes score): the issue's goal is recall >= 0.95 there."""
        prob = np.concatenate(self._red_prob) if self._red_prob else np.zeros(0)
        true = np.concatenate(self._red_true) if self._red_true else np.zeros(0, bool)
        out: dict[str, Any] = {"precision_at_least": RED_PRECISION, "recall": None, "threshold": None}
        if not true.any():
            return out
        order = np.argsort(-prob, kind="stable")
        p, t = prob[order], true[order]
        last = np.r_[p[1:] != p[:-1], True]  # a cut-off takes every frame of equal probability
        tp = np.cumsum(t)[last]
        n = np.flatnonzero(last) + 1
        ok = tp / n >= RED_PRECISION
        if ok.any():
            k = int(np.flatnonzero(ok)[np.argmax(tp[ok])])
            out.update(recall=float(tp[k] / true.sum()), threshold=float(p[last][k]))
        else:
            out["recall"] = 0.0
        return out

    def compute(self) -> dict[str, Any]:
        """The figures so far, as plain JSON-ready values (``None`` where undefined)."""
        cfg = self.config
        score = np.concatenate(self._scores) if self._scores else np.zeros(0)
        tp = np.concatenate(self._tp) if self._tp else self._tp_empty
        ap = average_precision(score, tp, self.num_gt) * 100.0
        aps = {_key(t): (None if np.isnan(a) else float(a)) for t, a in zip(cfg.thresholds, ap, strict=True)}
        conf = self._confusion
        per_class_tp = np.diag(conf)
        signal = {
            "accuracy": _ratio(per_class_tp.sum(), conf.sum()),
            "classes": list(SIGNAL_NAMES),
            "precision": [_ratio(per_class_tp[c], conf[:, c].sum()) for c in range(len(SIGNAL_NAMES))],
            "recall": [_ratio(per_class_tp[c], conf[c].sum()) for c in range(len(SIGNAL_NAMES))],
            "support": conf.sum(axis=1).tolist(),
            "confusion": conf.tolist(),
        }
        signal["red"] = {"precision": signal["precision"][RED], "recall": signal["recall"][RED]}
        signal["red_at_precision"] = self.red_at_precision()
        attributes = {name: _prf(*self._attr[name]) for name in ATTRIBUTES}
        recall_by = {
            kind: {"lanes": int(n), "matched": int(hit), "recall": _ratio(hit, n)}
            for kind, (hit, n) in zip(RECALL_KINDS, self._kinds, strict=True)
        }
        points = self.operating_points(score, tp)
        return {
            "frames": self.frames,
            "num_gt": self.num_gt,
            "num_pred": int(len(score)),
            "ap": aps,
            "map": None if self.num_gt == 0 else float(ap.mean()),
            "lane": _prf(*self._lane),
            "operating_points": points,
            "best_min_score": max(points, key=lambda p: (p["f1"] or 0.0, p["min_score"]))["min_score"]
            if self.num_gt
            else None,
            "recall_by": recall_by,
            "f1": {name: attributes[name]["f1"] for name in ATTRIBUTES},
            "attributes": attributes,
            "speed_mae": _ratio(self._speed_error, self.frames),
            "signal": signal,
            "config": cfg.to_dict(),
        }


def open_loop_metrics(
    pred: Mapping[str, np.ndarray],
    gt: Mapping[str, np.ndarray],
    *,
    thresholds: Sequence[float] = (0.5, 1.0, 1.5),
    spacing: float = 0.5,
    match_threshold: float = 1.0,
    min_score: float = 0.5,
) -> dict[str, Any]:
    """Open-loop metrics of one stacked batch (:meth:`OpenLoopMetrics.update` for the arrays).

    :param thresholds: Chamfer AP thresholds [m]
    :param spacing: resampling step along the edges [m]
    :param match_threshold: Chamfer distance within which lanes match for the attribute F1s [m]
    :param min_score: existence score from which a prediction is a detected lane
    """
    cfg = OpenLoopConfig(tuple(float(t) for t in thresholds), float(spacing), 256, float(match_threshold), min_score)
    metrics = OpenLoopMetrics(cfg)
    metrics.update(pred, gt)
    return metrics.compute()


def stack_predictions(predictions: Sequence[Prediction]) -> dict[str, np.ndarray]:
    """Stack per-frame :class:`Prediction` objects into :meth:`OpenLoopMetrics.update`'s ``pred`` form."""
    out = {k: np.stack([np.asarray(getattr(p, k), np.float32) for p in predictions]) for k in PRED_KEYS if k != "speed"}
    out["speed"] = np.array([p.speed for p in predictions], np.float32)
    return out


# -- running a predictor -------------------------------------------------------------------


def _frame_indices(n: int, frames: int | Sequence[int] | None, root: Any) -> np.ndarray:
    if n == 0:
        raise DatasetError(root, "has no frames to evaluate")
    if frames is None:
        return np.arange(n)
    if isinstance(frames, (int, np.integer)):
        if frames < 1:
            raise ValueError(f"frames must be >= 1, got {frames}")
        return np.round(np.linspace(0, n - 1, min(int(frames), n))).astype(np.int64)
    idx = np.asarray(frames, np.int64).reshape(-1)
    if len(idx) == 0 or idx.min() < 0 or idx.max() >= n:
        raise ValueError(f"frames must be a non-empty list of indices in [0, {n}) ({root} has {n} frames)")
    return idx


def run_open_loop(
    predictor: Any,
    dataset: Any,
    *,
    batch_size: int = 8,
    frames: int | Sequence[int] | None = None,
    progress: bool = True,
    config: OpenLoopConfig | None = None,
) -> dict[str, Any]:
    """Predict every frame of a labelled dataset and score the predictions against its labels.

    :param predictor: a :class:`~php_cli.model.inference.Predictor` (``label_config``,
        ``camera_names``, ``min_score``, ``path``, ``predict_batch``)
    :param dataset: a :class:`~php_cli.label.reader.LabelledDataset`
    :param batch_size: frames per ``predict_batch`` call
    :param frames: all frames (None), ``n`` frames evenly spread over the dataset, or these indices
    :param progress: a tqdm bar on stderr
    :param config: metric settings; by default :class:`OpenLoopConfig` with the predictor's ``min_score``
    :return: :meth:`OpenLoopMetrics.compute`'s figures plus ``dataset`` and ``checkpoint``
    :raises DatasetError: the dataset is empty; a :class:`~php_cli.model.layout.LayoutError` when the
        predictor does not fit it (N_d, N_p, BEV range, a camera it reads)
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    check_predictor(predictor, dataset.root, dataset.config, dataset.camera_names)
    indices = _frame_indices(len(dataset), frames, dataset.root)
    metrics = OpenLoopMetrics(config or OpenLoopConfig(min_score=float(predictor.min_score)))
    with progress_bar(len(indices), "open loop", "frame", enabled=progress) as bar:
        for start in range(0, len(indices), batch_size):
            batch = dataset.batch(indices[start : start + batch_size])
            images = {name: batch["images"][name] for name in predictor.camera_names}
            predictions = predictor.predict_batch(images, batch["target_point"])
            metrics.update(stack_predictions(predictions), batch["label"])
            bar.update(len(predictions))
    result = metrics.compute()
    result["dataset"] = str(dataset.root)
    result["checkpoint"] = str(predictor.path) if getattr(predictor, "path", None) else None
    return result


# -- the table -----------------------------------------------------------------------------


def _num(v: float | None, fmt: str = ".3f", width: int = 9) -> str:
    return f"{'-' if v is None else format(v, fmt):>{width}}"


def format_table(result: Mapping[str, Any]) -> str:
    """:func:`run_open_loop`'s (or :meth:`OpenLoopMetrics.compute`'s) figures as a fixed-width table."""
    cfg = result["config"]
    lines = [
        f"Open loop: {result['frames']} frames, {result['num_gt']} ground-truth lanes, {result['num_pred']} predictions"
    ]
    if result.get("dataset"):
        lines.append(f"  dataset {result['dataset']}, checkpoint {result.get('checkpoint') or '-'}")
    keys = list(result["ap"])
    lines += [
        "",
        f"{'Chamfer AP [%]':<28}" + "".join(f"{'@' + k + ' m':>9}" for k in keys) + f"{'mean':>9}",
        " " * 28 + "".join(_num(result["ap"][k], ".2f") for k in keys) + _num(result["map"], ".2f"),
        "",
        f"{'Lanes':<28}{'precision':>9}{'recall':>9}{'F1':>9}",
    ]

    def prf_row(label: str, d: Mapping[str, Any]) -> str:
        return f"{label:<28}" + "".join(_num(d[k]) for k in ("precision", "recall", "f1"))

    lines.append(prf_row(f"  detected (>= {cfg['min_score']:g}, {cfg['match_threshold']:g} m)", result["lane"]))
    if result.get("best_min_score") is not None:
        best = next(p for p in result["operating_points"] if p["min_score"] == result["best_min_score"])
        lines.append(prf_row(f"  best F1 (>= {best['min_score']:g}, AP match)", best))
    for name, label in (("int", "int"), ("dir", "dir"), ("occ", "occ (occupied points)"), ("plan", "plan (points)")):
        lines.append(prf_row(f"  {label}", result["attributes"][name]))
    if result.get("recall_by"):
        lines += ["", f"{'Lane recall by kind':<28}{'lanes':>9}{'recall':>9}"]
        for kind, d in result["recall_by"].items():
            lines.append(f"{'  ' + kind:<28}{d['lanes']:>9}{_num(d['recall'])}")
    sig = result["signal"]
    lines += [
        "",
        f"{'Speed MAE [m/s]':<28}" + _num(result["speed_mae"]),
        f"{'Signal accuracy':<28}" + _num(sig["accuracy"]),
        f"{'  class':<28}{'precision':>9}{'recall':>9}{'support':>9}",
    ]
    for c, name in enumerate(sig["classes"]):
        lines.append(f"{'  ' + name:<28}{_num(sig['precision'][c])}{_num(sig['recall'][c])}{sig['support'][c]:>9}")
    lines.append("  confusion (rows ground truth, columns predicted)")
    lines.append(f"{'':<10}" + "".join(f"{name:>9}" for name in sig["classes"]))
    for name, row in zip(sig["classes"], sig["confusion"], strict=True):
        lines.append(f"{'  ' + name:<10}" + "".join(f"{v:>9}" for v in row))
    red = sig["red"]
    lines.append(
        f"Red light: precision {_num(red['precision'], width=0)}, recall {_num(red['recall'], width=0)}"
        " (goal: recall >= 0.95 at precision >= 0.90)"
    )
    at = sig.get("red_at_precision")
    if at and at["recall"] is not None:
        cut = "-" if at["threshold"] is None else f"{at['threshold']:.3f}"
        lines.append(
            f"  best recall at precision >= {at['precision_at_least']:.2f}: {at['recall']:.3f} (p(red) >= {cut})"
        )
    return "\n".join(lines)
