"""Town-building kit: round-cornered road shapes, U-turn bulbs, and a node/edge layout.

A :class:`Layout` describes a town as a graph. Nodes are junctions (``"signalised"``,
``"priority"``, ``"roundabout"``) or road ends that turn traffic round (``"uturn"``);
edges are roads between nodes, with corner points rounded into arcs. :meth:`Layout.build`
turns the graph into :class:`~php_cli.world.builder.TownBuilder` roads and connectors,
following the junction rules every town shares:

- roads stop ``setback`` metres short of a junction centre (the stop line);
- straight on: lane k to lane k; right turn: rightmost lane to rightmost exit lane;
  left turn: leftmost to leftmost; no U-turns inside a crossing;
- signalised: every approach its own phase group (no two green movements conflict),
  optional crosswalks just past the stop line of every arm;
- priority: connectors from the major road's approaches have priority 1, the rest 0;
- roundabout: a one-lane counter-clockwise ring cut into arcs under 90 degrees,
  ring and exits priority 2, entries 0.

Every piece of a road is its own highway-env road (straights and arcs apart), so a
tight corner lowers the speed limit of the corner only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from php_cli.world import geometry as geo
from php_cli.world.builder import LANE_WIDTH, RoadHandle, TownBuilder, arc
from php_cli.world.lanes import URBAN_SPEED

W = LANE_WIDTH  # [m]
ARC_STEP = 0.5  # vertex spacing of arcs [m]; fine, so offset lanes of consecutive pieces meet closely
RING_PRIORITY = 2
CROSSWALK_WIDTH = 3.0  # [m]
CROSSWALK_GAP = 0.5  # between the stop line and the crosswalk [m]


# -- shapes --------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def heading_of(v: np.ndarray) -> float:
    """Heading of a vector [rad]."""
    return math.atan2(float(v[1]), float(v[0]))


def rounded(corners: list, radius: float | list[float], closed: bool = False) -> list[np.ndarray]:
    """A polyline through ``corners`` whose corners are rounded into circular arcs.

    :param corners: (N, 2) corner points [m]; an open shape keeps its end points
    :param radius: one fillet radius for all corners, or one per corner (an open shape: per
        interior corner) [m]
    :param closed: the shape returns to ``corners[0]``; every corner is rounded and the
        pieces start just after corner 0
    :return: pieces in driving order, alternating straight (2 points) and arc (every ~0.5 m)
    """
    p = np.asarray(corners, dtype=float)
    n = len(p)
    r = np.asarray(radius, dtype=float)
    if r.ndim and not closed and len(r) == n - 2:
        r = np.concatenate([[0.0], r, [0.0]])
    r = np.broadcast_to(r, (n,))
    fillets: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for i in range(n) if closed else range(1, n - 1):
        d1, d2 = _unit(p[i] - p[i - 1]), _unit(p[(i + 1) % n] - p[i])
        turn = float(geo.wrap_to_pi(heading_of(d2) - heading_of(d1)))
        if abs(turn) < 1e-6:
            continue
        t = r[i] * math.tan(abs(turn) / 2)
        a, b = p[i] - d1 * t, p[i] + d2 * t
        centre = a + math.copysign(r[i], turn) * np.array([-d1[1], d1[0]])
        start = heading_of(a - centre)
        pts = arc(centre, r[i], start, start + turn, step=ARC_STEP)
        pts[0], pts[-1] = a, b
        fillets[i] = (a, b, pts)
    seq = list(range(1, n)) + [0] if closed else list(range(1, n))
    here = fillets[0][1] if closed and 0 in fillets else p[0]
    pieces: list[np.ndarray] = []
    for i in seq:
        target = fillets[i][0] if i in fillets else p[i]
        assert np.dot(target - here, p[i] - p[i - 1]) >= -1e-6, f"corner {i}: radius too large for its segments"
        if np.linalg.norm(target - here) > 0.05:
            pieces.append(np.stack([here, target]))
        if i in fillets:
            pieces.append(fillets[i][2])
            here = fillets[i][1]
        else:
            here = p[i]
    return pieces


def cut_start(piece: np.ndarray, s: float) -> np.ndarray:
    """A straight piece shortened by ``s`` metres at its start."""
    assert len(piece) == 2, "only straight pieces are trimmed at junctions"
    d = piece[1] - piece[0]
    length = float(np.linalg.norm(d))
    assert s < length - 1.0, f"piece of {length:.1f} m too short for a {s:.1f} m setback"
    return np.stack([piece[0] + d / length * s, piece[1]])


def cut_end(piece: np.ndarray, s: float) -> np.ndarray:
    return cut_start(piece[::-1], s)[::-1]


def bulb(c: float, r1: float, r2: float) -> np.ndarray:
    """Reference line of a U-turn bulb in the road-end frame (x along the road, y left).

    Starts at (0, -c) heading +x, swings right on radius ``r1``, turns back left round
    a circle of radius ``r2`` and ends at (0, c) heading -x, mirror-symmetric.
    """
    cx = math.sqrt((r2 + r1) ** 2 - (c + r1) ** 2)
    phi = math.atan2(c + r1, cx)
    first = arc((0.0, -c - r1), r1, math.pi / 2, phi, step=ARC_STEP)
    loop = arc((cx, 0.0), r2, phi + math.pi, 3 * math.pi - phi, step=ARC_STEP)
    last = arc((0.0, c + r1), r1, -phi, -math.pi / 2, step=ARC_STEP)
    pts = np.concatenate([first, loop[1:], last[1:]])
    pts[0], pts[-1] = (0.0, -c), (0.0, c)
    return pts


def chain(
    b: TownBuilder,
    pieces: list[np.ndarray],
    names: list[str],
    lanes: int,
    back: int,
    speed: float,
    priority: int = 0,
) -> list[RoadHandle]:
    """One road per piece (``names[k]`` to ``names[k+1]``), lanes linked end to end."""
    assert len(names) == len(pieces) + 1
    hs = [b.road(names[k], names[k + 1], p, lanes, back, speed, priority=priority) for k, p in enumerate(pieces)]
    for h0, h1 in zip(hs, hs[1:], strict=False):
        b.link_roads(h0.fwd, h1.fwd)
        b.link_roads(h1.back, h0.back)
    return hs


# -- layout --------------------------------------------------------------------------
@dataclass
class Node:
    """A junction, or a road end with a U-turn, in a :class:`Layout`."""

    name: str
    xy: np.ndarray  # junction centre, or the road end of a "uturn" [m]
    kind: str  # "signalised", "priority", "roundabout", "uturn"
    setback: float  # stop line distance from the centre [m]
    major: tuple[float, ...] | None = None  # priority: outward headings of the major arms [deg, 0 = east, ccw]
    crosswalks: bool = False  # signalised: zebra crossings on every arm
    ring: float = 0.0  # roundabout: ring radius [m]
    ring_speed: float = URBAN_SPEED  # roundabout speed cap [m/s]
    bulb: tuple[float, float] | None = None  # uturn: (swing radius, loop radius) [m]
    bulb_junction: bool = True  # uturn: the bulb is a junction lane (False: an ordinary road)


@dataclass
class Edge:
    """A road from node ``a`` to node ``b``: ``lanes`` forward lanes, ``back`` opposite lanes."""

    a: str
    b: str
    lanes: int
    back: int
    speed: float
    via: list = field(default_factory=list)  # corner points between the two nodes [m]
    radius: float | list[float] = 30.0  # corner fillet radius [m]
    priority: int = 0


@dataclass
class Arm:
    """One road end at a node."""

    incoming: list[int]  # lanes ending at the node, rightmost first
    outgoing: list[int]  # lanes starting at the node, rightmost first
    mouth: np.ndarray  # reference-line point at the road end [m]
    out: float  # heading pointing away from the node [rad]


class Layout:
    """A town as nodes and edges; :meth:`build` adds its roads and junctions to a builder."""

    def __init__(self, builder: TownBuilder) -> None:
        self.b = builder
        self.nodes: dict[str, Node] = {}
        self.edges: list[Edge] = []

    def node(self, name: str, xy, kind: str, setback: float = 0.0, **opts) -> Node:
        assert name not in self.nodes, name
        self.nodes[name] = Node(name, np.asarray(xy, dtype=float), kind, setback, **opts)
        return self.nodes[name]

    def edge(self, a: str, b: str, lanes: int = 1, back: int = 1, speed: float = URBAN_SPEED, **opts) -> Edge:
        e = Edge(a, b, lanes, back, speed, **opts)
        self.edges.append(e)
        return e

    def build(self) -> None:
        arms: dict[str, list[Arm]] = {n: [] for n in self.nodes}
        for i, e in enumerate(self.edges):
            na, nb = self.nodes[e.a], self.nodes[e.b]
            pieces = rounded([na.xy, *e.via, nb.xy], e.radius)
            pieces[0] = cut_start(pieces[0], na.setback) if na.setback else pieces[0]
            pieces[-1] = cut_end(pieces[-1], nb.setback) if nb.setback else pieces[-1]
            names = [f"{e.a}-{i}"] + [f"e{i}.{k}" for k in range(1, len(pieces))] + [f"{i}-{e.b}"]
            hs = chain(self.b, pieces, names, e.lanes, e.back, e.speed, e.priority)
            first, last = pieces[0], pieces[-1]
            arms[e.a].append(Arm(hs[0].back, hs[0].fwd, first[0], heading_of(first[1] - first[0])))
            arms[e.b].append(Arm(hs[-1].fwd, hs[-1].back, last[-1], heading_of(last[-2] - last[-1])))
        for name, node in self.nodes.items():
            node_arms = arms[name]
            if node.kind == "uturn":
                assert len(node_arms) == 1, f"{name}: a U-turn end takes one road"
                self._uturn(node, node_arms[0])
            elif node.kind == "roundabout":
                self._roundabout(node, node_arms)
            else:
                self._crossing(node, node_arms)

    # -- crossings -------------------------------------------------------------------
    def _major(self, node: Node, arms: list[Arm]) -> set[int]:
        if node.major is not None:
            want = [math.radians(m) for m in node.major]
            return {int(np.argmin([abs(geo.wrap_to_pi(a.out - w)) for a in arms])) for w in want}
        best, pair = -1.0, (0, 1)
        for i in range(len(arms)):
            for k in range(i + 1, len(arms)):
                d = abs(float(geo.wrap_to_pi(arms[i].out - arms[k].out)))
                if d > best:
                    best, pair = d, (i, k)
        return set(pair)

    def _crossing(self, node: Node, arms: list[Arm]) -> None:
        b = self.b
        assert node.kind in ("signalised", "priority"), node.kind
        assert len(arms) >= 3, f"{node.name}: a junction needs three roads or more"
        j = b.junction(node.kind, node.xy, node.setback + 2.0)
        major = self._major(node, arms) if node.kind == "priority" else set()
        for ia, a in enumerate(arms):
            h_in = a.out + math.pi
            for ib, c in enumerate(arms):
                if ib == ia or not a.incoming or not c.outgoing:
                    continue
                turn = float(geo.wrap_to_pi(c.out - h_in))
                if abs(turn) > math.radians(150):
                    continue
                if abs(turn) < math.radians(40):
                    pairs = list(zip(a.incoming, c.outgoing, strict=False))
                elif turn < 0:
                    pairs = [(a.incoming[0], c.outgoing[0])]
                else:
                    pairs = [(a.incoming[-1], c.outgoing[-1])]
                for f, t in pairs:
                    b.connect(f, t, j, priority=1 if ia in major else 0)
        if node.kind != "signalised":
            return
        approaches = [a for a in arms if a.incoming]
        # Opposite approaches share a phase (permitted left turns give way to oncoming traffic).
        reps: list[float] = []
        for a in approaches:
            group = next(
                (
                    g
                    for g, r in enumerate(reps)
                    if abs(abs(float(geo.wrap_to_pi(a.out - r))) - math.pi) < math.radians(30)
                ),
                None,
            )
            if group is None:
                reps.append(a.out)
                group = len(reps) - 1
            b.signal(j, a.incoming, group=group)
            if node.crosswalks:
                self._crosswalk(j, a, group)
        b.plan(j, groups=len(reps), green=15.0)

    def _crosswalk(self, j, a: Arm, group: int) -> None:
        recs = self.b.records
        u = np.array([math.cos(a.out), math.sin(a.out)])
        n = np.array([-u[1], u[0]])
        ends = [recs[i].centre[-1] for i in a.incoming] + [recs[i].centre[0] for i in a.outgoing]
        lat = [float(np.dot(p - a.mouth, n)) for p in ends]
        lo, hi = min(lat) - W / 2, max(lat) + W / 2
        mid = a.mouth - u * (CROSSWALK_GAP + CROSSWALK_WIDTH / 2)
        band = shapely.Polygon(
            [
                mid + n * lo - u * CROSSWALK_WIDTH / 2,
                mid + n * hi - u * CROSSWALK_WIDTH / 2,
                mid + n * hi + u * CROSSWALK_WIDTH / 2,
                mid + n * lo + u * CROSSWALK_WIDTH / 2,
            ]
        )
        crossed = [c for c in j.connectors if band.intersects(shapely.LineString(recs[c].centre))]
        self.b.crosswalk(
            j, mid + n * lo, mid + n * hi, list(a.incoming) + list(a.outgoing) + crossed, group, width=CROSSWALK_WIDTH
        )

    # -- roundabout ------------------------------------------------------------------
    def _roundabout(self, node: Node, arms: list[Arm]) -> None:
        b = self.b
        j = b.junction("roundabout", node.xy, node.setback + 2.0)
        radius = node.ring
        marks: list[tuple[float, str, int]] = []  # (angle, "exit"/"entry", arm)
        for i, a in enumerate(arms):
            width = max(len(a.incoming), len(a.outgoing))
            delta = math.atan2(width * W + 4.5, radius)
            marks += [(a.out - delta, "exit", i), (a.out + delta, "entry", i)]
        marks = sorted(((m[0] % (2 * math.pi), m[1], m[2]) for m in marks), key=lambda m: m[0])
        angles = np.array([m[0] for m in marks] + [marks[0][0] + 2 * math.pi])
        assert np.all(np.diff(angles) > math.radians(8)), f"{node.name}: roundabout arms too close"
        first_piece: list[int] = []  # ring lane starting at each mark
        last_piece: list[int] = []  # ring lane ending at each mark (index: the mark it ends at)
        ring_ids: list[int] = []
        for k in range(len(marks)):
            a0, a1 = angles[k], angles[k + 1]
            parts = int(math.ceil((a1 - a0) / math.radians(80)))
            cuts = np.linspace(a0, a1, parts + 1)
            ids = []
            for m in range(parts):
                start = f"{node.name}@{k}" if m == 0 else f"{node.name}@{k}.{m}"
                end = f"{node.name}@{(k + 1) % len(marks)}" if m == parts - 1 else f"{node.name}@{k}.{m + 1}"
                pts = arc(node.xy, radius, cuts[m], cuts[m + 1], step=ARC_STEP)
                ids += b.road(start, end, pts, 1, 0, node.ring_speed, priority=RING_PRIORITY, junction=j).fwd
            first_piece.append(ids[0])
            last_piece.append(ids[-1])
            ring_ids += ids
        for x, y in zip(ring_ids, ring_ids[1:] + ring_ids[:1], strict=True):
            b.link(x, y)
        for k, (_, what, i) in enumerate(marks):
            a = arms[i]
            if what == "entry":
                for lane in a.incoming:
                    b.connect(lane, first_piece[k], j, priority=0)
            elif a.outgoing:
                b.connect(last_piece[k - 1], a.outgoing[0], j, priority=RING_PRIORITY)

    # -- U-turn ----------------------------------------------------------------------
    def _uturn(self, node: Node, a: Arm) -> None:
        b = self.b
        n = len(a.incoming)
        assert n == len(a.outgoing) and n > 0, f"{node.name}: a U-turn needs as many lanes each way"
        r1, r2 = node.bulb or (4.5 + 1.5 * n * W, 7.0 + 1.5 * n * W)
        pose = np.array([a.mouth[0], a.mouth[1], a.out + math.pi])
        ref = geo.from_frame(bulb(n * W / 2, r1, r2), pose)
        j = b.junction("priority", ref.mean(axis=0), r2 + n * W) if node.bulb_junction else None
        speed = min(b.records[a.incoming[0]].speed_limit, URBAN_SPEED)
        h = b.road(f"{node.name}.u", f"{node.name}.v", ref, n, 0, speed, junction=j)
        b.link_roads(a.incoming, h.fwd)
        b.link_roads(h.fwd, a.outgoing)
