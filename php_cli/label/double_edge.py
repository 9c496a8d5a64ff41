"""The double-edge label of one frame (paper Section III-B) and the labeller that builds it.

Layout of one frame's label, what the network regresses (ego frame: x forward, y left, [m]):

- ``points`` (N_d, N_p, 2): double-edge ``i`` is lane ``lane_id[i]`` clipped to the BEV
  range. Rows ``0 .. N_p/2-1`` are its **left** edge and rows ``N_p/2 .. N_p-1`` its
  **right** edge (left/right seen in the lane's driving direction), each ordered in the
  driving direction and evenly spaced by arc length of the lane centre. Points ``k`` and
  ``N_p/2 + k`` are the two ends of one *cross-section* of the lane: both lie at the same
  arc length ``s_k`` of the lane centre.
- ``valid`` (N_d,): real double-edges first (nearest the ego first, ties by lane id), then
  padding (``valid`` False, zeros everywhere, ``lane_id`` -1).
- ``int``, ``dir`` (N_d,): lane level, 0 or 1.
- ``occ``, ``plan`` (N_d, N_p): point level, 0 or 1; a cross-section's two points always
  share them (``occ[:, k] == occ[:, N_p/2 + k]``).
- ``speed`` [m/s], ``signal`` (0 none, 1 green, 2 yellow, 3 red), ``target_point`` (2,) [m].

Definitions:

- *Clipping.* A lane's cross-section at arc length ``s`` is the segment from its left edge
  point to its right edge point there (the edges are the centre offset by half the width,
  vertex for vertex, so one parameter ``s`` runs along all three). The lane's piece in view
  is the set of ``s`` whose whole cross-section lies in the BEV box, which is why every
  point is inside the range; of its contiguous pieces the one whose centre comes nearest
  the ego is kept. Pieces shorter than ``min_length`` are dropped.
- *Ranking.* Lanes are ranked by the distance from the ego to that piece of centre line;
  the ``N_d`` nearest are kept.
- ``int`` = 1: the lane lies in a junction (connector or roundabout ring).
- ``dir`` = 1: the lane's heading at the point of its piece nearest the ego is within 90
  degrees of the ego's heading.
- ``occ`` = 1: free (the paper's convention). 0: the cross-section intersects the box of a
  traffic participant (vehicle, pedestrian, obstacle; the ego is not one).
- ``plan`` = 1: the lane is on the route (``scene.route_lanes``) and the cross-section
  intersects the first ``plan_distance`` metres of the expert's path
  (``scene.plan_path``). The look-ahead is in space, so a car waiting at a red light
  still has a plan; a lane change marks the old lane's cross-sections before the change
  and the new lane's after it.
- ``speed``: the speed limit of the planned lane at the ego: ``scene.ego_lane`` if it is
  among the scene's lanes, else the first route lane that is, else 0.
- ``signal`` and ``target_point`` are copied from the scene.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
import shapely

from php_cli.label.config import LabelConfig
from php_cli.label.segments import clip_to_box, segments_hit_boxes
from php_cli.world import geometry as geo
from php_cli.world.scene import LaneSet, SceneState

LABEL_KEYS = ("points", "valid", "lane_id", "int", "dir", "occ", "plan", "speed", "signal", "target_point")
_T_EPS = 1e-9  # tolerance on segment parameters when joining clipped segments into pieces


@dataclass
class DoubleEdgeLabel:
    """Ground truth (or a prediction) of one frame; see the module docstring for the layout."""

    points: np.ndarray  # (nd, np, 2) float32 [m], ego frame; left edge rows then right edge rows
    valid: np.ndarray  # (nd,) bool
    lane_id: np.ndarray  # (nd,) int32, -1 for padding
    int: np.ndarray  # (nd,) uint8, 1 = junction lane
    dir: np.ndarray  # (nd,) uint8, 1 = same direction as the ego
    occ: np.ndarray  # (nd, np) uint8, 1 = free, 0 = occupied
    plan: np.ndarray  # (nd, np) uint8, 1 = on the expert's next plan_distance metres
    speed: float  # speed limit of the planned lane at the ego [m/s]
    signal: int  # 0 none, 1 green, 2 yellow, 3 red
    target_point: np.ndarray  # (2,) float32 [m], ego frame

    @property
    def left_edge(self) -> np.ndarray:
        """(nd, np/2, 2) left edge points."""
        return self.points[:, : self.points.shape[1] // 2]

    @property
    def right_edge(self) -> np.ndarray:
        """(nd, np/2, 2) right edge points."""
        return self.points[:, self.points.shape[1] // 2 :]

    @property
    def num_valid(self) -> int:
        return int(self.valid.sum())

    def equals(self, other: DoubleEdgeLabel) -> bool:
        """Exact equality of every field (arrays bit for bit, dtypes included)."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                if not isinstance(b, np.ndarray) or a.dtype != b.dtype or not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    @staticmethod
    def empty(cfg: LabelConfig) -> DoubleEdgeLabel:
        """A frame with no lanes: all padding."""
        nd, n = cfg.nd, cfg.np
        return DoubleEdgeLabel(
            points=np.zeros((nd, n, 2), np.float32),
            valid=np.zeros(nd, bool),
            lane_id=np.full(nd, -1, np.int32),
            int=np.zeros(nd, np.uint8),
            dir=np.zeros(nd, np.uint8),
            occ=np.zeros((nd, n), np.uint8),
            plan=np.zeros((nd, n), np.uint8),
            speed=0.0,
            signal=0,
            target_point=np.zeros(2, np.float32),
        )


@dataclass
class _Frame:
    """One frame's lanes in the ego frame, sorted by id, as flat segment arrays (internal).

    Segment ``j`` joins points ``j`` and ``j+1``; it belongs to a lane when ``same[j]``.
    ``g`` is a global arc-length axis along all centres, with a 1 m gap between lanes so
    that a search on it never leaves a lane.
    """

    source: np.ndarray  # (n,) input lane index of each canonical lane
    offsets: np.ndarray  # (n+1,) canonical point offsets
    lane_of_point: np.ndarray  # (P,)
    centre: np.ndarray  # (P, 2) float64 [m], ego frame
    left: np.ndarray  # (P, 2)
    right: np.ndarray  # (P, 2)
    same: np.ndarray  # (P-1,) bool
    seg_len: np.ndarray  # (P-1,) centre segment lengths [m]
    g: np.ndarray  # (P,) global arc length of each point [m]


def _frame(lanes: LaneSet, pose: np.ndarray) -> _Frame:
    counts = np.diff(np.asarray(lanes.offsets, np.int64))
    usable = np.flatnonzero(counts >= 2)
    # Sorting by id first makes the label independent of the order lanes are listed in.
    source = usable[np.argsort(np.asarray(lanes.ids)[usable], kind="stable")]
    lens = counts[source]
    offsets = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    rows = np.repeat(np.asarray(lanes.offsets, np.int64)[source] - offsets[:-1], lens) + np.arange(offsets[-1])
    lane_of_point = np.repeat(np.arange(len(source)), lens)
    points = np.stack([lanes.centre, lanes.left, lanes.right])
    if len(source) != len(counts) or np.any(source[1:] < source[:-1]):
        points = points[:, rows]
    centre, left, right = geo.to_frame(points, pose)
    same = lane_of_point[:-1] == lane_of_point[1:]
    seg_len = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    g = np.concatenate([[0.0], np.cumsum(np.where(same, seg_len, 1.0))])
    return _Frame(source, offsets, lane_of_point, centre, left, right, same, seg_len, g)


def _origin_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from the origin (the ego) to each segment ``a``-``b`` (M, 2)."""
    d = b - a
    den = np.maximum(np.einsum("ij,ij->i", d, d), 1e-24)
    t = np.clip(-np.einsum("ij,ij->i", a, d) / den, 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * d, axis=1)


def _nearest_pieces(fr: _Frame, cfg: LabelConfig) -> tuple[np.ndarray, ...]:
    """Each lane's piece in the BEV box nearest the ego.

    :return: canonical lane (n,), start and end on ``fr.g`` (n,) [m], the piece's segment
        nearest the ego (n,), distance from the ego to the piece (n,) [m]
    """
    lo = np.array(cfg.bev_range[:2], float)
    hi = np.array(cfg.bev_range[2:], float)
    edges = np.stack([fr.left, fr.right])
    te0, te1 = clip_to_box(edges[:, :-1], edges[:, 1:], lo, hi)
    # The box is convex: a cross-section is inside it iff both its ends are.
    t0, t1 = te0.max(axis=0), te1.min(axis=0)
    ok = fr.same & (t0 <= t1)
    joined = np.zeros_like(ok)
    joined[1:] = ok[:-1] & ok[1:] & (t1[:-1] >= 1.0 - _T_EPS) & (t0[1:] <= _T_EPS)
    starts = ok & ~joined
    seg = np.flatnonzero(ok)
    if len(seg) == 0:
        return tuple(np.zeros(0, t) for t in (np.int64, float, float, np.int64, float))
    first = np.flatnonzero(starts[seg])  # where each piece begins in ``seg``
    last = np.concatenate([first[1:] - 1, [len(seg) - 1]])
    piece_of = np.cumsum(starts[seg]) - 1

    c = fr.centre[seg]
    d = fr.centre[seg + 1] - c
    dist = _origin_distance(c + t0[seg, None] * d, c + t1[seg, None] * d)
    piece_dist = np.minimum.reduceat(dist, first)
    nearest = seg[np.lexsort((dist, piece_of))[first]]
    j0, j1 = seg[first], seg[last]
    s_start = fr.g[j0] + t0[j0] * fr.seg_len[j0]
    s_end = fr.g[j1] + t1[j1] * fr.seg_len[j1]
    length = s_end - s_start
    lane = fr.lane_of_point[j0]

    keep = np.flatnonzero((length > 0) & (length >= cfg.min_length))
    order = keep[np.lexsort((keep, piece_dist[keep], lane[keep]))]
    first_of_lane = np.ones(len(order), bool)
    first_of_lane[1:] = lane[order[1:]] != lane[order[:-1]]
    best = order[first_of_lane]
    return lane[best], s_start[best], s_end[best], nearest[best], piece_dist[best]


def _sample_edges(fr: _Frame, lane: np.ndarray, s_start: np.ndarray, s_end: np.ndarray, nh: int) -> np.ndarray:
    """Left and right edge points at ``nh`` evenly spaced arc lengths: (n, 2 nh, 2) [m]."""
    s = s_start[:, None] + (s_end - s_start)[:, None] * np.linspace(0.0, 1.0, nh)  # (n, nh)
    j = np.searchsorted(fr.g, s, side="right") - 1
    j = np.clip(j, fr.offsets[lane, None], fr.offsets[lane + 1, None] - 2)
    t = np.clip((s - fr.g[j]) / np.maximum(fr.seg_len[j], 1e-12), 0.0, 1.0)[..., None]
    left = fr.left[j] + t * (fr.left[j + 1] - fr.left[j])
    right = fr.right[j] + t * (fr.right[j + 1] - fr.right[j])
    return np.concatenate([left, right], axis=1)


def _plan_path(scene: SceneState, pose: np.ndarray, distance: float) -> shapely.Geometry | None:
    """The first ``distance`` metres of the expert's path in the ego frame, or None."""
    path = np.asarray(scene.plan_path, float).reshape(-1, 2)
    if len(path) == 0:
        return None
    path = geo.to_frame(path, pose)
    if len(path) == 1:
        return shapely.points(path[0])
    cum = geo.cumulative_length(path)
    if cum[-1] > distance:
        path = np.concatenate([path[cum < distance], geo.interpolate(path, np.array([distance]))])
    geom = shapely.linestrings(path)
    shapely.prepare(geom)
    return geom


def _speed(scene: SceneState) -> float:
    ids = np.asarray(scene.lanes.ids)
    limits = np.asarray(scene.lanes.speed_limit, np.float32)
    for lane_id in [scene.ego_lane, *np.asarray(scene.route_lanes).tolist()]:
        hit = np.flatnonzero(ids == lane_id)
        if lane_id >= 0 and len(hit):
            return float(limits[hit[0]])
    return 0.0


def label_scene(scene: SceneState, cfg: LabelConfig) -> DoubleEdgeLabel:
    """Compute the double-edge label of one frame (definitions in the module docstring).

    :param scene: the frame's scene state (world frame)
    :param cfg: labeller configuration (BEV range, N_d, N_p, plan distance)
    :return: the label, in the ego frame
    """
    nh = cfg.points_per_edge
    out = DoubleEdgeLabel.empty(cfg)
    out.speed = _speed(scene)
    out.signal = int(scene.signal)
    out.target_point = np.asarray(scene.target_point, np.float32).reshape(2).copy()
    pose = np.asarray(scene.ego_pose, float)
    fr = _frame(scene.lanes, pose)
    lane, s_start, s_end, nearest, dist = _nearest_pieces(fr, cfg)
    rank = np.lexsort((np.asarray(scene.lanes.ids)[fr.source[lane]], dist))[: cfg.nd]
    n = len(rank)
    if n == 0:
        return out
    lane, nearest = lane[rank], nearest[rank]
    lo = np.array(cfg.bev_range[:2], np.float32)
    hi = np.array(cfg.bev_range[2:], np.float32)
    # Clipping to the box only absorbs rounding: the sampled cross-sections are inside it.
    points = np.clip(_sample_edges(fr, lane, s_start[rank], s_end[rank], nh).astype(np.float32), lo, hi) + np.float32(0)
    src = fr.source[lane]

    out.points[:n] = points
    out.valid[:n] = True
    out.lane_id[:n] = np.asarray(scene.lanes.ids)[src]
    out.int[:n] = np.asarray(scene.lanes.junction)[src]
    heading = fr.centre[nearest + 1] - fr.centre[nearest]
    out.dir[:n] = heading[:, 0] > 0  # within 90 degrees of the ego's heading, the ego frame's +x

    p0 = points[:, :nh].reshape(-1, 2).astype(float)  # (n nh, 2): the cross-sections
    p1 = points[:, nh:].reshape(-1, 2).astype(float)
    agents = scene.agents
    if len(agents):
        hit = segments_hit_boxes(
            p0,
            p1,
            geo.to_frame(np.asarray(agents.xy, float), pose),
            np.asarray(agents.heading, float) - pose[2],
            np.asarray(agents.length, float),
            np.asarray(agents.width, float),
        ).any(axis=1)
    else:
        hit = np.zeros(len(p0), bool)
    free = (~hit).reshape(n, nh)
    out.occ[:n] = np.concatenate([free, free], axis=1)

    path = _plan_path(scene, pose, cfg.plan_distance)
    on_route = np.isin(out.lane_id[:n], np.asarray(scene.route_lanes))
    if path is not None and on_route.any():
        rows = np.repeat(on_route, nh)
        planned = np.zeros(len(p0), bool)
        planned[rows] = shapely.intersects(shapely.linestrings(np.stack([p0[rows], p1[rows]], axis=1)), path)
        planned = planned.reshape(n, nh)
        out.plan[:n] = np.concatenate([planned, planned], axis=1)
    return out


def label_batch(scenes: Sequence[SceneState], cfg: LabelConfig) -> dict[str, np.ndarray]:
    """Label many frames and stack each field, frames first (``LABEL_KEYS``)."""
    return stack_labels([label_scene(s, cfg) for s in scenes], cfg)


def stack_labels(labels: Sequence[DoubleEdgeLabel], cfg: LabelConfig) -> dict[str, np.ndarray]:
    """Stack labels into arrays, frames first; ``speed`` float32 (F,), ``signal`` int8 (F,)."""
    empty = DoubleEdgeLabel.empty(cfg)
    out: dict[str, np.ndarray] = {}
    for key in LABEL_KEYS:
        if key == "speed":
            out[key] = np.array([lb.speed for lb in labels], np.float32)
        elif key == "signal":
            out[key] = np.array([lb.signal for lb in labels], np.int8)
        else:
            proto = getattr(empty, key)
            out[key] = (
                np.stack([getattr(lb, key) for lb in labels]) if labels else np.zeros((0, *proto.shape), proto.dtype)
            )
    return out


def unstack_label(batch: dict[str, np.ndarray], i: int) -> DoubleEdgeLabel:
    """Frame ``i`` of a stacked batch (inverse of :func:`stack_labels`)."""
    kw = {key: np.array(batch[key][i]) for key in LABEL_KEYS}
    kw["speed"] = float(batch["speed"][i])
    kw["signal"] = int(batch["signal"][i])
    return DoubleEdgeLabel(**kw)
