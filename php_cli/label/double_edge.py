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
- ``dir`` = 1: the lane's heading at the point of its piece nearest the ego is less than 90
  degrees from the ego's heading (the paper's "along the ego's direction", Section III-B,
  read as an angle; exactly 90 degrees is 0).
- ``occ`` = 1: free (the paper's convention). 0: the cross-section intersects the box of a
  traffic participant (vehicle, pedestrian, obstacle; the ego is not one). With
  ``LabelConfig.occupancy`` = "strip" the test is on the section's strip, from half-way to
  the section behind to half-way to the one ahead (:func:`section_strips`), so that a walker
  between two sections marks the nearer one; the lane's strips cover its whole piece.
- ``plan`` = 1: the lane is on the route (``scene.route_lanes``) and the cross-section
  intersects the first ``plan_distance`` metres of the expert's path
  (``scene.plan_path``). The look-ahead is in space, so a car waiting at a red light
  still has a plan; a lane change marks the old lane's cross-sections before the change
  and the new lane's after it.
- ``speed``: the speed limit of the planned lane at the ego: ``scene.ego_lane`` if it is
  among the scene's lanes, else the first route lane that is, else 0.
- ``signal`` and ``target_point`` are copied from the scene.

Computation: :func:`label_frames` labels many frames at once (an episode, as ``php label``
does) on flat arrays of all their lanes, agents and paths (:class:`SceneFrames`);
:func:`label_scene` is that with one frame, and a frame's label does not depend on the
frames labelled with it, bit for bit. Segments and agents that certainly miss the BEV box
(by a margin far above rounding) are skipped before the exact tests, which is what keeps
the per-frame cost low: most of a frame's lane points lie outside the box.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
import shapely

from php_cli.label.config import LabelConfig
from php_cli.label.frames import SceneFrames
from php_cli.label.segments import clip_to_box, quad_box_pairs_hit, segment_box_pairs_hit
from php_cli.world.geometry import piece_cumsum
from php_cli.world.scene import SceneState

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
class _Lanes:
    """All frames' lanes in their ego frames, sorted by (frame, id), as flat segment arrays (internal).

    Segment ``j`` joins canonical points ``j`` and ``j+1``; it belongs to a lane when
    ``same[j]``. ``g`` is an arc-length axis along all centres of one frame, from 0 at the
    frame's first point, with a 1 m gap between lanes so that a search on it never leaves a
    lane. Points are moved into the ego frame only where needed (:meth:`centre`, :meth:`edge`).
    """

    sf: SceneFrames
    cos: np.ndarray  # (F,) cosine of each frame's ego heading
    sin: np.ndarray  # (F,)
    source: np.ndarray  # (n,) input lane index of each canonical lane
    frame: np.ndarray  # (n,) frame of each canonical lane
    offsets: np.ndarray  # (n+1,) canonical point offsets
    lane_of_point: np.ndarray  # (P,)
    frame_of_point: np.ndarray  # (P,)
    rows: np.ndarray  # (P,) row of each canonical point in ``sf``'s point arrays
    centre_x: np.ndarray  # (rows of sf,) centre in the ego frame [m], in ``sf``'s row order
    centre_y: np.ndarray
    same: np.ndarray  # (P-1,) bool
    near: np.ndarray  # (P-1,) bool: the segment may meet the BEV box (False: it certainly misses it)
    seg_len: np.ndarray  # (P-1,) centre segment lengths [m] (where ``same``)
    g: np.ndarray  # (P,) arc length of each point along its frame's lanes [m]
    key: np.ndarray  # (P,) complex: frame + i g, sorted (numpy orders complex numbers lexicographically)

    def centre(self, points: np.ndarray) -> np.ndarray:
        """Canonical ``points`` (K,) of the centre lines in the ego frame: (K, 2) [m]."""
        r = self.rows[points]
        return np.stack([self.centre_x[r], self.centre_y[r]], axis=-1)

    def edge(self, which: str, points: np.ndarray) -> np.ndarray:
        """Canonical ``points`` (any shape) of the ``"left"`` or ``"right"`` edge in the ego frame: (..., 2) [m]."""
        f = self.frame_of_point[points]
        xy = getattr(self.sf, which)[self.rows[points]]
        x, y = _to_frame(xy[..., 0], xy[..., 1], self.sf.ego_pose[f], self.cos[f], self.sin[f])
        return np.stack([x, y], axis=-1)


def _to_frame(
    x: np.ndarray, y: np.ndarray, pose: np.ndarray, cos: np.ndarray, sin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``geo.to_frame`` bit for bit, with one pose per point: ``pose`` (..., 3), ``cos``/``sin`` of its heading."""
    rx, ry = x - pose[..., 0], y - pose[..., 1]
    return cos * rx + sin * ry, -sin * rx + cos * ry


def _to_frame_xy(points: np.ndarray, pose: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """:func:`_to_frame` on (..., 2) points, stacked back."""
    return np.stack(_to_frame(points[..., 0], points[..., 1], pose, cos, sin), axis=-1)


def _far_segments(sf: SceneFrames, cos: np.ndarray, sin: np.ndarray, cfg: LabelConfig) -> np.ndarray:
    """(P-1,) over ``sf``'s point rows: the left edge from row ``r`` to ``r+1`` lies wholly beyond one side
    of the world-frame bounding box of the frame's BEV box, by more than a margin.

    Such a segment misses the BEV box by that margin, so the exact ego-frame clip would find
    it outside too (rounding is ~1e-12 m): skipping it changes no label.
    """
    x0, y0, x1, y1 = cfg.bev_range
    bx = np.array([x0, x1, x1, x0])  # the box's corners, ego frame
    by = np.array([y0, y0, y1, y1])
    wx = sf.ego_pose[:, :1] + cos[:, None] * bx - sin[:, None] * by  # (F, 4) world frame
    wy = sf.ego_pose[:, 1:2] + sin[:, None] * bx + cos[:, None] * by
    per_frame = np.diff(sf.point_offsets[sf.lane_offsets])
    margin = 1e-3  # [m]
    x, y = sf.left[:, 0], sf.left[:, 1]
    far = np.zeros(max(len(x) - 1, 0), bool)
    for bound, coord, sign in ((wx.min(1), x, -1), (wx.max(1), x, 1), (wy.min(1), y, -1), (wy.max(1), y, 1)):
        out = sign * (coord - np.repeat(bound, per_frame)) > margin
        far |= out[:-1] & out[1:]
    return far


def _lanes(sf: SceneFrames, cos: np.ndarray, sin: np.ndarray, cfg: LabelConfig) -> _Lanes:
    counts = np.diff(sf.point_offsets)
    frame_of_input = np.repeat(np.arange(len(sf)), np.diff(sf.lane_offsets))
    usable = np.flatnonzero(counts >= 2)
    # Sorting by id first makes the label independent of the order lanes are listed in.
    source = usable[np.lexsort((sf.lane_ids[usable], frame_of_input[usable]))]
    frame = frame_of_input[source]
    lens = counts[source]
    offsets = _offsets(lens)
    rows = np.repeat(sf.point_offsets[source] - offsets[:-1], lens) + np.arange(offsets[-1])
    lane_of_point = np.repeat(np.arange(len(source)), lens)
    frame_of_point = frame[lane_of_point]
    # The centre lines move to the ego frame whole (their lengths make g), in input order: a
    # lane's points are consecutive rows either way; one frame's rows are consecutive too.
    per_frame = np.diff(sf.point_offsets[sf.lane_offsets])
    pose = np.repeat(sf.ego_pose, per_frame, axis=0)
    cx, cy = _to_frame(sf.centre[:, 0], sf.centre[:, 1], pose, np.repeat(cos, per_frame), np.repeat(sin, per_frame))
    dx, dy = np.diff(cx), np.diff(cy)
    seg_in = np.sqrt(dx * dx + dy * dy)  # np.linalg.norm(np.diff(centre), axis=1), bit for bit
    same = lane_of_point[:-1] == lane_of_point[1:]
    r = np.minimum(rows[:-1], max(len(seg_in) - 1, 0))  # a segment's first row (clamped where not ``same``)
    seg_len = seg_in[r]
    near = same & ~_far_segments(sf, cos, sin, cfg)[r]
    # g: within a frame, from 0 at its first point; step 1 m between lanes.
    g = piece_cumsum(np.where(same, seg_len, 1.0), np.searchsorted(frame_of_point, np.arange(len(sf) + 1)))
    key = frame_of_point + 1j * g
    return _Lanes(
        sf, cos, sin, source, frame, offsets, lane_of_point, frame_of_point, rows, cx, cy, same, near, seg_len, g, key
    )


def _offsets(counts: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)


def _origin_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from the origin (the ego) to each segment ``a``-``b`` (M, 2)."""
    d = b - a
    den = np.maximum(np.einsum("ij,ij->i", d, d), 1e-24)
    t = np.clip(-np.einsum("ij,ij->i", a, d) / den, 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * d, axis=1)


def _nearest_pieces(ln: _Lanes, cfg: LabelConfig) -> tuple[np.ndarray, ...]:
    """Each lane's piece in the BEV box nearest the ego.

    :return: canonical lane (n,), start and end on ``ln.g`` (n,) [m], the piece's segment
        nearest the ego (n,), distance from the ego to the piece (n,) [m]
    """
    lo = np.array(cfg.bev_range[:2], float)
    hi = np.array(cfg.bev_range[2:], float)
    cand = np.flatnonzero(ln.near)
    ends = np.stack([cand, cand + 1])
    edges = np.stack([ln.edge("left", ends), ln.edge("right", ends)])  # (2 edges, 2 ends, K, 2)
    te0, te1 = clip_to_box(edges[:, 0], edges[:, 1], lo, hi)
    # The box is convex: a cross-section is inside it iff both its ends are.
    t0, t1 = te0.max(axis=0), te1.min(axis=0)
    ok = t0 <= t1
    seg, t0, t1 = cand[ok], t0[ok], t1[ok]
    if len(seg) == 0:
        return tuple(np.zeros(0, t) for t in (np.int64, float, float, np.int64, float))
    joined = np.zeros(len(seg), bool)
    joined[1:] = (seg[1:] == seg[:-1] + 1) & (t1[:-1] >= 1.0 - _T_EPS) & (t0[1:] <= _T_EPS)
    first = np.flatnonzero(~joined)  # where each piece begins in ``seg``
    last = np.concatenate([first[1:] - 1, [len(seg) - 1]])
    piece_of = np.cumsum(~joined) - 1

    c = ln.centre(seg)
    d = ln.centre(seg + 1) - c
    dist = _origin_distance(c + t0[:, None] * d, c + t1[:, None] * d)
    piece_dist = np.minimum.reduceat(dist, first)
    nearest = seg[np.lexsort((dist, piece_of))[first]]
    j0, j1 = seg[first], seg[last]
    s_start = ln.g[j0] + t0[first] * ln.seg_len[j0]
    s_end = ln.g[j1] + t1[last] * ln.seg_len[j1]
    length = s_end - s_start
    lane = ln.lane_of_point[j0]

    keep = np.flatnonzero((length > 0) & (length >= cfg.min_length))
    order = keep[np.lexsort((keep, piece_dist[keep], lane[keep]))]
    first_of_lane = np.ones(len(order), bool)
    first_of_lane[1:] = lane[order[1:]] != lane[order[:-1]]
    best = order[first_of_lane]
    return lane[best], s_start[best], s_end[best], nearest[best], piece_dist[best]


def _sample_edges(ln: _Lanes, lane: np.ndarray, s_start: np.ndarray, s_end: np.ndarray, nh: int) -> np.ndarray:
    """Left and right edge points at ``nh`` evenly spaced arc lengths: (n, 2 nh, 2) [m]."""
    s = s_start[:, None] + (s_end - s_start)[:, None] * np.linspace(0.0, 1.0, nh)  # (n, nh)
    j = np.searchsorted(ln.key, ln.frame[lane, None] + 1j * s, side="right") - 1  # the search stays in the frame
    j = np.clip(j, ln.offsets[lane, None], ln.offsets[lane + 1, None] - 2)
    t = np.clip((s - ln.g[j]) / np.maximum(ln.seg_len[j], 1e-12), 0.0, 1.0)[..., None]
    sides = []
    for which in ("left", "right"):
        a, b = ln.edge(which, j), ln.edge(which, j + 1)
        sides.append(a + t * (b - a))
    return np.concatenate(sides, axis=1)


def _plan_paths(sf: SceneFrames, frames: np.ndarray, cos: np.ndarray, sin: np.ndarray, distance: float) -> np.ndarray:
    """The first ``distance`` metres of the expert's path in each of ``frames``' ego frame.

    The cut is ``geo.interpolate`` (``np.interp``) at ``distance``, bit for bit, on all paths at once.

    :return: (len(frames),) shapely geometries: a line string, a point (a one-point path) or None (no path)
    """
    counts = np.diff(sf.path_offsets)[frames]
    offsets = _offsets(counts)
    rows = np.repeat(sf.path_offsets[frames] - offsets[:-1], counts) + np.arange(offsets[-1])
    k = np.repeat(np.arange(len(frames)), counts)  # which of ``frames`` each point belongs to
    f = frames[k]
    path = _to_frame_xy(sf.plan_path[rows], sf.ego_pose[f], cos[f], sin[f])
    cum = piece_cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1), offsets)  # geo.cumulative_length of each
    lines = np.flatnonzero(counts >= 2)
    long = lines[cum[offsets[lines + 1] - 1] > distance]
    # np.interp at ``distance``: the last vertex at or before it, then its formula.
    j = np.searchsorted(k + 1j * cum, long + 1j * distance, side="right") - 1
    slope = (path[j + 1] - path[j]) / (cum[j + 1] - cum[j])[:, None]
    cut = np.where((cum[j] == distance)[:, None], path[j], slope * (distance - cum[j])[:, None] + path[j])
    keep = counts[k] >= 2  # the vertices of the line strings: all, or those before the cut
    cut_here = np.isin(k, long)
    keep[cut_here] = cum[cut_here] < distance
    coords = np.concatenate([path[keep], cut])
    owner = np.concatenate([k[keep], long])
    order = np.argsort(owner, kind="stable")  # each path's kept vertices, then its cut
    out = np.full(len(frames), None, object)
    if len(lines):
        out[lines] = shapely.linestrings(coords[order], indices=np.searchsorted(lines, owner[order]))
    single = np.flatnonzero(counts == 1)
    out[single] = shapely.points(path[offsets[single]])
    return out


def _in_frame(frame: np.ndarray, ids: np.ndarray, set_frame: np.ndarray, set_ids: np.ndarray) -> np.ndarray:
    """Whether each ``(frame, id)`` is among the ``(set_frame, set_ids)`` pairs."""
    return np.isin(frame * 2**32 + ids, set_frame * 2**32 + set_ids)


def _speed(sf: SceneFrames) -> np.ndarray:
    """(F,) float32: the limit of the ego lane if among the frame's lanes, else of the first route lane that is, else 0."""
    n = len(sf)
    route_frame = np.repeat(np.arange(n), np.diff(sf.route_offsets))
    # Candidates in the order they are tried: each frame's ego lane, then its route in order.
    cand_frame = np.concatenate([np.arange(n), route_frame])
    cand_id = np.concatenate([sf.ego_lane, sf.route_lanes])
    cand = np.flatnonzero(cand_id >= 0)
    cand = cand[np.argsort(cand_frame[cand], kind="stable")]
    lane_key = np.repeat(np.arange(n), np.diff(sf.lane_offsets)) * 2**32 + sf.lane_ids
    keys, first = np.unique(lane_key, return_index=True)  # the first lane listed with each (frame, id)
    speed = np.zeros(n, np.float32)
    if len(keys) == 0 or len(cand) == 0:
        return speed
    want = cand_frame[cand] * 2**32 + cand_id[cand]
    at = np.minimum(np.searchsorted(keys, want), len(keys) - 1)
    hit = keys[at] == want
    frames, pick = np.unique(cand_frame[cand][hit], return_index=True)  # each frame's first candidate found
    speed[frames] = sf.lane_speed_limit[first[at[hit][pick]]]
    return speed


def _occupied(
    sf: SceneFrames,
    p0: np.ndarray,
    p1: np.ndarray,
    section_frame: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    cfg: LabelConfig,
    strips: np.ndarray | None = None,
) -> np.ndarray:
    """(M,) bool: cross-section ``p0``-``p1`` (M, 2) [m] of frame ``section_frame`` meets an agent's box;
    with ``strips`` (M, 4, 2) [m], the section's strip does (``LabelConfig.occupancy`` = "strip")."""
    nf = len(sf)
    agent_frame = np.repeat(np.arange(nf), np.diff(sf.agent_offsets))
    xy = _to_frame_xy(sf.agent_xy, sf.ego_pose[agent_frame], cos[agent_frame], sin[agent_frame])
    # Cross-sections lie in the BEV box; an agent beyond it by a margin can meet none of them
    # (the exact test below would say so too), so only the agents near it are paired.
    reach = np.hypot(sf.agent_length, sf.agent_width) / 2 + 1e-3
    x0, y0, x1, y1 = cfg.bev_range
    near = (xy[:, 0] >= x0 - reach) & (xy[:, 0] <= x1 + reach) & (xy[:, 1] >= y0 - reach) & (xy[:, 1] <= y1 + reach)
    agent = np.flatnonzero(near)
    agent_offsets = np.searchsorted(agent_frame[agent], np.arange(nf + 1))
    # every (cross-section, near agent) pair of the same frame
    per_section = np.diff(agent_offsets)[section_frame]
    pair_section = np.repeat(np.arange(len(p0)), per_section)
    pair_agent = agent[
        np.arange(len(pair_section)) - np.repeat(_offsets(per_section)[:-1] - agent_offsets[section_frame], per_section)
    ]
    box = (
        xy[pair_agent],
        (sf.agent_heading - sf.ego_pose[agent_frame, 2])[pair_agent],
        sf.agent_length[pair_agent],
        sf.agent_width[pair_agent],
    )
    if strips is None:
        hit = segment_box_pairs_hit(p0[pair_section], p1[pair_section], *box)
    else:
        hit = quad_box_pairs_hit(strips[pair_section], *box)
    return np.bincount(pair_section[hit], minlength=len(p0)) > 0


def section_strips(points: np.ndarray, nh: int) -> np.ndarray:
    """The strip of each cross-section (``LabelConfig.occupancy`` = "strip"): (..., nh, 4, 2) [m].

    Section ``k``'s strip runs from half-way to section ``k - 1`` to half-way to section
    ``k + 1`` (from section 0 itself, and to the last section itself, at the ends), its
    corners left-back, left-front, right-front, right-back. The half-way line is the one
    between the two sections' ends, a chord: on a curve of radius R with sections d apart it
    lies off the arc by R (1 - cos(d / 2R)), 0.30 m for d = 6 m and R = 15 m.

    :param points: double-edges (..., 2 nh, 2) [m], left edge then right edge, in driving order
    """
    out = []
    for edge in (points[..., :nh, :], points[..., nh:, :]):
        half = (edge[..., 1:, :] + edge[..., :-1, :]) / 2
        back = np.concatenate([edge[..., :1, :], half], axis=-2)
        front = np.concatenate([half, edge[..., -1:, :]], axis=-2)
        out.append((back, front))
    (left_back, left_front), (right_back, right_front) = out
    return np.stack([left_back, left_front, right_front, right_back], axis=-2)


def _empty(nf: int, cfg: LabelConfig) -> dict[str, np.ndarray]:
    """``nf`` frames of padding, stacked."""
    nd, n_p = cfg.nd, cfg.np
    return {
        "points": np.zeros((nf, nd, n_p, 2), np.float32),
        "valid": np.zeros((nf, nd), bool),
        "lane_id": np.full((nf, nd), -1, np.int32),
        "int": np.zeros((nf, nd), np.uint8),
        "dir": np.zeros((nf, nd), np.uint8),
        "occ": np.zeros((nf, nd, n_p), np.uint8),
        "plan": np.zeros((nf, nd, n_p), np.uint8),
        "speed": np.zeros(nf, np.float32),
        "signal": np.zeros(nf, np.int8),
        "target_point": np.zeros((nf, 2), np.float32),
    }


def label_frames(sf: SceneFrames, cfg: LabelConfig) -> dict[str, np.ndarray]:
    """The double-edge labels of many frames at once, stacked (``LABEL_KEYS``, frames first).

    Each frame's label is exactly :func:`label_scene`'s (definitions in the module
    docstring); this is the same computation on all frames' arrays together.

    :param sf: the frames' scene state (world frame)
    :param cfg: labeller configuration (BEV range, N_d, N_p, plan distance)
    """
    nf, nd, nh = len(sf), cfg.nd, cfg.points_per_edge
    out = _empty(nf, cfg)
    out["speed"] = _speed(sf)
    out["signal"] = sf.signal.astype(np.int8)
    out["target_point"] = np.asarray(sf.target_point, np.float32).reshape(nf, 2).copy()
    cos, sin = np.cos(sf.ego_pose[:, 2]), np.sin(sf.ego_pose[:, 2])
    ln = _lanes(sf, cos, sin, cfg)
    lane, s_start, s_end, nearest, dist = _nearest_pieces(ln, cfg)
    frame = ln.frame[lane]
    order = np.lexsort((sf.lane_ids[ln.source[lane]], dist, frame))
    slot = np.arange(len(order)) - np.searchsorted(frame[order], frame[order])  # rank within the frame
    rank = order[slot < nd]
    n = len(rank)
    if n == 0:
        return out
    lane, nearest, frame, slot = lane[rank], nearest[rank], frame[rank], slot[slot < nd]
    lo = np.array(cfg.bev_range[:2], np.float32)
    hi = np.array(cfg.bev_range[2:], np.float32)
    # Clipping to the box only absorbs rounding: the sampled cross-sections are inside it.
    points = np.clip(_sample_edges(ln, lane, s_start[rank], s_end[rank], nh).astype(np.float32), lo, hi) + np.float32(0)
    src = ln.source[lane]
    lane_id = sf.lane_ids[src].astype(np.int32)

    out["points"][frame, slot] = points
    out["valid"][frame, slot] = True
    out["lane_id"][frame, slot] = lane_id
    out["int"][frame, slot] = sf.lane_junction[src]
    heading = ln.centre(nearest + 1) - ln.centre(nearest)
    out["dir"][frame, slot] = heading[:, 0] > 0  # under 90 degrees from the ego's heading, the ego frame's +x

    p0 = points[:, :nh].reshape(-1, 2).astype(float)  # (n nh, 2): the cross-sections
    p1 = points[:, nh:].reshape(-1, 2).astype(float)
    section_frame = np.repeat(frame, nh)
    strips = section_strips(points.astype(float), nh).reshape(-1, 4, 2) if cfg.occupancy == "strip" else None
    free = ~_occupied(sf, p0, p1, section_frame, cos, sin, cfg, strips).reshape(n, nh)
    out["occ"][frame, slot] = np.concatenate([free, free], axis=1)

    route_frame = np.repeat(np.arange(nf), np.diff(sf.route_offsets))
    on_route = _in_frame(frame, lane_id.astype(np.int64), route_frame, sf.route_lanes)
    planning = np.unique(frame[on_route])
    paths = np.full(nf, None, object)
    paths[planning] = _plan_paths(sf, planning, cos, sin, cfg.plan_distance)
    rows = np.repeat(on_route & (paths[frame] != None), nh)  # noqa: E711 (elementwise on an object array)
    if rows.any():
        planned = np.zeros(len(p0), bool)
        lines = shapely.linestrings(np.stack([p0[rows], p1[rows]], axis=1))
        planned[rows] = shapely.intersects(lines, paths[section_frame[rows]])
        planned = planned.reshape(n, nh)
        out["plan"][frame, slot] = np.concatenate([planned, planned], axis=1)
    return out


def label_scene(scene: SceneState, cfg: LabelConfig) -> DoubleEdgeLabel:
    """Compute the double-edge label of one frame (definitions in the module docstring).

    :param scene: the frame's scene state (world frame)
    :param cfg: labeller configuration (BEV range, N_d, N_p, plan distance)
    :return: the label, in the ego frame
    """
    return unstack_label(label_frames(SceneFrames.from_scenes([scene]), cfg), 0)


def label_batch(scenes: Sequence[SceneState], cfg: LabelConfig) -> dict[str, np.ndarray]:
    """Label many frames and stack each field, frames first (``LABEL_KEYS``)."""
    return label_frames(SceneFrames.from_scenes(scenes), cfg)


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
