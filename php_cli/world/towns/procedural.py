"""Procedurally generated training towns: :func:`generate` draws a town from a seed.

A generated town (``proc-<seed>``) is a jittered grid of junctions built with the town kit
(:class:`~php_cli.world.towns.kit.Layout`), so it has what a hand-made town has: connected
lanes, junction connectors and conflict zones, a light per approach on signalised
junctions, a major road on the others, crosswalks with walkers, U-turn bulbs at dead
ends, speed limits by road class. Drawn from one generator seeded by the seed, in a fixed
order (:class:`ProceduralSpec` sets the sizes and shares): block sizes and junction
jitter (S-curves where a link's ends sit apart), links left out (T-junctions, bends, dead
ends) and spurs off the edge, a road class per grid line (1+1, 2+2, a one-way pair),
signalised or priority junctions and now and then a roundabout, bends out and back, and
now and then an edge arterial with a collector lane (an exit and a merge, as the
``highway`` town's ramps). A draw that fails its checks (:func:`usable`) is drawn again
from the next stream of the same seed. docs/world.md ("Generated towns") has the steps,
the spec and what the kit cannot build (all-way stops, multi-lane roundabouts, lane drops,
diagonal streets, junctions of five arms or more).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, fields

import numpy as np
from scipy.sparse.csgraph import connected_components

from php_cli.world.builder import LANE_WIDTH, TownBuilder
from php_cli.world.routes import RoutePlanner
from php_cli.world.town import Town
from php_cli.world.towns.kit import Layout, chain

PREFIX = "proc-"  # a generated town is named PREFIX + its seed
LOCAL, ARTERIAL, ONE_WAY = "local", "arterial", "one_way"  # road classes
ATTEMPTS = 20  # draws tried per seed before giving up
STREAM = 0x70C  # tag of the generator's random stream
RAMP = 40.0  # length of the exit and merge connectors [m]
RAMP_GAP = 1.0  # between the collector road and the arterial's rightmost lane [m]
MERGE_GAP = 300.0  # the grid gap that carries the collector is drawn at least this long [m]
MIN_RADIUS = 10.0  # corners are never rounded tighter than this [m]
MIN_PIECE = 20.0  # every straight and arc of a road is at least this long, on each of its lanes [m]

Key = tuple  # a grid node (i, k) or a spur end ("spur", n)


@dataclass(frozen=True)
class ProceduralSpec:
    """What :func:`generate` draws from: sizes [m], speeds [m/s], shares and chances in [0, 1]."""

    columns: tuple[int, int] = (3, 4)  # junction columns of the grid, fewest and most
    rows: tuple[int, int] = (3, 4)  # junction rows, fewest and most
    block: tuple[float, float] = (130.0, 230.0)  # distance between neighbouring grid lines, drawn per gap [m]
    jitter: float = 10.0  # a junction moves up to this far off its grid point on each axis [m]
    missing_links: float = 0.15  # share of grid links left out (never cutting the town in two)
    signalised: float = 0.5  # share of junctions with lights (a town has at least one)
    crosswalks: float = 0.8  # share of signalised junctions with crosswalks and walkers
    two_by_two: float = 0.35  # share of grid lines that are 2+2 arterials (the rest 1+1 streets)
    one_way_pair: float = 0.35  # chance of two neighbouring inner lines being one-way streets, opposite ways
    roundabout: float = 0.35  # chance of one junction being a roundabout
    merge: float = 0.35  # chance of an edge arterial with a collector road (an exit, then a merge)
    bends: float = 0.25  # share of straight links drawn bending out and back
    dead_ends: float = 0.15  # chance per outward side of an edge node of a spur ending in a U-turn
    local_speed: float = 11.1  # 1+1 streets (40 km/h) [m/s]
    one_way_speed: float = 13.9  # one-way streets, two lanes (50 km/h) [m/s]
    arterial_speed: float = 16.7  # 2+2 arterials (60 km/h) [m/s]
    ramp_speed: float = 11.1  # the collector road [m/s]

    def check(self) -> None:
        """Raise :class:`SpecError` naming the first field out of range."""
        for name in ("columns", "rows"):
            lo, hi = getattr(self, name)
            if not 2 <= lo <= hi <= 8:
                raise SpecError(name, f"must be two whole numbers 2 <= min <= max <= 8, not {lo}, {hi}")
        if self.columns[0] + self.rows[0] < 5:  # a 2x2 grid has no junction, only four bends
            raise SpecError("rows", f"a grid of at least 2x3 junctions, not {self.columns[0]}x{self.rows[0]}")
        lo, hi = self.block
        if not 120.0 <= lo <= hi <= 600.0:
            raise SpecError("block", f"must be 120 <= min <= max <= 600 m, not {lo}, {hi}")
        if not 0.0 <= self.jitter <= 15.0:
            raise SpecError("jitter", f"must be in 0..15 m, not {self.jitter}")
        for f in fields(self):
            if f.name.endswith("_speed") and not 3.0 <= getattr(self, f.name) <= 30.0:
                raise SpecError(f.name, f"must be in 3..30 m/s, not {getattr(self, f.name)}")
            if f.type == "float" and not f.name.endswith("_speed") and f.name != "jitter":
                if not 0.0 <= getattr(self, f.name) <= 1.0:
                    raise SpecError(f.name, f"must be in 0..1, not {getattr(self, f.name)}")

    def speed(self, kind: str) -> float:
        """Speed limit of a road class [m/s]."""
        return {LOCAL: self.local_speed, ARTERIAL: self.arterial_speed, ONE_WAY: self.one_way_speed}[kind]


class SpecError(ValueError):
    """A :class:`ProceduralSpec` field out of range; ``key`` names it."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


def town_name(seed: int) -> str:
    return f"{PREFIX}{seed}"


def generate(seed: int, spec: ProceduralSpec | None = None) -> Town:
    """The generated town of ``seed`` (a whole number >= 0), ``split == "train"``, named ``proc-<seed>``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"a town seed is a whole number >= 0, not {seed!r}")
    spec = spec or ProceduralSpec()
    spec.check()
    for attempt in range(ATTEMPTS):
        rng = np.random.default_rng([int(seed), STREAM, attempt])
        plan = _Plan.draw(rng, spec)
        town = plan.build(town_name(int(seed)), spec) if plan is not None else None
        if town is not None and usable(town):
            return town
    raise RuntimeError(f"no usable town drawn for seed {seed} in {ATTEMPTS} attempts")


def usable(town: Town) -> bool:
    """Every lane has a successor and every lane reaches every other (lane changes counted)."""
    if any(not r.successors for r in town.lanes):
        return False
    count, _ = connected_components(RoutePlanner(town).graph, directed=True, connection="strong")
    return count == 1


# -- the plan: an abstract grid ----------------------------------------------------------
@dataclass
class _Link:
    """A road between two nodes along one axis; ``a`` is west / south of ``b`` (a spur: ``a`` its grid node)."""

    a: Key
    b: Key
    kind: str
    forward: bool = True  # one-way: traffic runs from a to b
    shape: str = "straight"  # "straight", "s_curve" (ends apart across the line) or "bump"
    bump: np.ndarray | None = None  # bump: its offset from the line [m]
    merge: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # collector: (D, M, traffic direction)
    outward: np.ndarray | None = None  # the town's outside, for links on its edge

    def ends(self) -> tuple[Key, Key]:
        return self.a, self.b


@dataclass
class _Node:
    xy: np.ndarray
    kind: str = ""  # "signalised", "priority", "roundabout", "uturn", "" (a bend: two roads)
    crosswalks: bool = False
    ring: float = 0.0
    bend_radius: float = 30.0  # a node with two roads: the corner's fillet radius [m]


class _Plan:
    """The grid of one draw: nodes, links, road classes, junction kinds, shapes."""

    def __init__(self) -> None:
        self.nodes: dict[Key, _Node] = {}
        self.links: list[_Link] = []
        self.size = (0, 0)
        self.one_way = False

    @staticmethod
    def draw(rng: np.random.Generator, spec: ProceduralSpec) -> _Plan | None:
        """A plan drawn from ``rng`` (the draws in a fixed order); None if it has under two junctions."""
        p = _Plan()
        nx = int(rng.integers(spec.columns[0], spec.columns[1] + 1))
        ny = int(rng.integers(spec.rows[0], spec.rows[1] + 1))
        p.size = (nx, ny)
        # Road class of each grid line: columns first, then rows.
        kinds = [[ARTERIAL if rng.random() < spec.two_by_two else LOCAL for _ in range(n)] for n in (nx, ny)]
        forward = [[True] * nx, [True] * ny]
        pairs = [(axis, i) for axis, n in ((0, nx), (1, ny)) for i in range(1, n - 2)]
        if rng.random() < spec.one_way_pair and pairs:
            axis, i = pairs[int(rng.integers(len(pairs)))]
            kinds[axis][i] = kinds[axis][i + 1] = ONE_WAY
            forward[axis][i] = bool(rng.integers(2))
            forward[axis][i + 1] = not forward[axis][i]
            p.one_way = True
        merge = None  # (axis of the line: 0 a column, 1 a row; line index; gap index)
        if rng.random() < spec.merge:
            sides = [(0, 0), (0, nx - 1), (1, 0), (1, ny - 1)]
            axis, line = sides[int(rng.integers(4))]
            along = ny if axis == 0 else nx
            merge = (axis, line, int(rng.integers(along - 1)))
            kinds[axis][line] = ARTERIAL
        gaps = [rng.uniform(spec.block[0], spec.block[1], n - 1) for n in (nx, ny)]
        if merge is not None:
            along_axis = 1 - merge[0]  # a column's links run along y
            gaps[along_axis][merge[2]] = max(gaps[along_axis][merge[2]], MERGE_GAP)
        xs, ys = (np.concatenate([[0.0], np.cumsum(g)]) for g in gaps)
        jitter = np.round(rng.uniform(-spec.jitter, spec.jitter, (nx, ny, 2)), 1)
        if merge is not None:
            axis, line, g = merge
            for t in (g, g + 1):
                i, k = (line, t) if axis == 0 else (t, line)
                jitter[i, k, axis] = 0.0  # the collector's link is straight
        for i in range(nx):
            for k in range(ny):
                p.nodes[(i, k)] = _Node(np.array([xs[i], ys[k]]) + jitter[i, k])
        # Links: along each row (axis 0 steps i), along each column (axis 1 steps k).
        for k in range(ny):
            for i in range(nx - 1):
                p.links.append(_Link((i, k), (i + 1, k), kinds[1][k], forward[1][k]))
        for i in range(nx):
            for k in range(ny - 1):
                p.links.append(_Link((i, k), (i, k + 1), kinds[0][i], forward[0][i]))
        for link in p.links:
            link.outward = p._outward(link)
        if merge is not None:
            axis, line, g = merge
            a, b = ((line, g), (line, g + 1)) if axis == 0 else ((g, line), (g + 1, line))
            target = next(lk for lk in p.links if lk.ends() == (a, b))
            target.merge = (np.zeros(2), np.zeros(2), np.zeros(2))  # placed once the setbacks are known
        p._spurs(rng, spec, kinds)
        p._remove_links(rng, spec)
        if sum(len(p._links_at(key)) >= 3 for key in p.nodes) < 2:
            return None
        p._junction_kinds(rng, spec)
        for _, links in p.chains():  # a road keeps one class from end to end, the widest of its links
            kind = max((lk.kind for lk in links), key=_rank)
            for lk in links:
                lk.kind = kind
        p._match_lanes()
        p._ring_sizes()
        p._shapes(rng, spec)
        return p

    # -- drawing steps -------------------------------------------------------------------
    def _outward(self, link: _Link) -> np.ndarray | None:
        """The outside of the town beside a link on its edge (None inside)."""
        nx, ny = self.size
        (i0, k0), (_, k1) = link.a, link.b
        if k0 == k1:  # along a row
            return np.array([0.0, -1.0]) if k0 == 0 else np.array([0.0, 1.0]) if k0 == ny - 1 else None
        return np.array([-1.0, 0.0]) if i0 == 0 else np.array([1.0, 0.0]) if i0 == nx - 1 else None

    def _spurs(self, rng: np.random.Generator, spec: ProceduralSpec, kinds: list[list[str]]) -> None:
        nx, ny = self.size
        for key in [k for k in self.nodes if isinstance(k[0], int)]:
            i, k = key
            outs = [((-1.0, 0.0), 1, k) if i == 0 else None, ((1.0, 0.0), 1, k) if i == nx - 1 else None,
                    ((0.0, -1.0), 0, i) if k == 0 else None, ((0.0, 1.0), 0, i) if k == ny - 1 else None]  # fmt: skip
            for out in outs:
                if out is None or rng.random() >= spec.dead_ends:
                    continue
                direction, axis, line = out
                kind = kinds[axis][line]  # the spur carries on the line through the node
                if kind == ONE_WAY:
                    continue
                end = ("spur", len(self.nodes))
                self.nodes[end] = _Node(self.nodes[key].xy + np.array(direction) * rng.uniform(100.0, 150.0))
                self.links.append(_Link(key, end, kind))

    def _links_at(self, key: Key) -> list[_Link]:
        return [lk for lk in self.links if key in lk.ends()]

    def _connected(self, links: list[_Link]) -> bool:
        adj: dict[Key, list[Key]] = defaultdict(list)
        for lk in links:
            adj[lk.a].append(lk.b)
            adj[lk.b].append(lk.a)
        start = next(iter(self.nodes))
        seen, todo = {start}, [start]
        while todo:
            for n in adj[todo.pop()]:
                if n not in seen:
                    seen.add(n)
                    todo.append(n)
        return len(seen) == len(self.nodes)

    def _remove_links(self, rng: np.random.Generator, spec: ProceduralSpec) -> None:
        """Leave out a share of the grid links, keeping the town in one piece; the one-way
        streets' nodes keep all their roads (so one-way roads run junction to junction) and the
        collector's link stays."""
        fixed = {key for lk in self.links if lk.kind == ONE_WAY for key in lk.ends()}
        grid = [lk for lk in self.links if lk.b[0] != "spur"]
        movable = [lk for lk in grid if lk.merge is None and not (set(lk.ends()) & fixed)]
        target = int(round(spec.missing_links * len(grid)))
        removed = 0
        for idx in rng.permutation(len(movable)):
            if removed == target:
                break
            lk = movable[int(idx)]
            rest = [x for x in self.links if x is not lk]
            if self._connected(rest):
                self.links = rest
                removed += 1

    def _junction_kinds(self, rng: np.random.Generator, spec: ProceduralSpec) -> None:
        degree = {key: len(self._links_at(key)) for key in self.nodes}
        junctions = [key for key in self.nodes if degree[key] >= 3]
        for key, d in degree.items():
            self.nodes[key].kind = "uturn" if d == 1 else ""
            self.nodes[key].bend_radius = float(rng.uniform(25.0, 45.0))
        one_way = {key for lk in self.links if lk.kind == ONE_WAY for key in lk.ends()}
        merge_ends = {key for lk in self.links if lk.merge is not None for key in lk.ends()}
        roundabout = None
        if rng.random() < spec.roundabout:
            fits = [k for k in junctions if k not in one_way and k not in merge_ends]
            four = [k for k in fits if degree[k] == 4]
            pool = four or fits
            if pool:
                roundabout = pool[int(rng.integers(len(pool)))]
        lit = []
        for key in junctions:
            node = self.nodes[key]
            if key == roundabout:
                node.kind, node.ring = "roundabout", float(rng.random())  # a share of its range, see _ring_sizes
                continue
            signalised = rng.random() < spec.signalised
            crosswalks = rng.random() < spec.crosswalks
            node.kind, node.crosswalks = ("signalised", crosswalks) if signalised else ("priority", False)
            lit += [key] if signalised else []
        if not lit:  # every town has lights, and walkers
            choice = [k for k in junctions if k != roundabout]
            node = self.nodes[choice[int(rng.integers(len(choice)))]]
            node.kind, node.crosswalks = "signalised", True
        elif not any(self.nodes[k].crosswalks for k in lit):
            self.nodes[lit[int(rng.integers(len(lit)))]].crosswalks = True

    def _match_lanes(self) -> None:
        """Widen 1+1 roads to 2+2 where a junction would leave a lane without a way on.

        The kit sends lane k straight on to lane k and turns left from and into the leftmost
        lanes, so the left lane of a two-lane approach needs a left turn or two lanes straight
        on, and the left lane of a two-lane exit a left turn into it or two lanes straight on
        into it; a T-junction without that left arm gets them by widening the road straight on
        (which may widen the next road on, until nothing changes)."""
        chains = self.chains()
        changed = True
        while changed:
            changed = False
            arms: dict[Key, list[tuple[np.ndarray, int, int, int]]] = defaultdict(list)
            for c, (keys, links) in enumerate(chains):
                for end, nxt, lk in ((keys[0], keys[1], links[0]), (keys[-1], keys[-2], links[-1])):
                    fwd, back = self.lanes_each_way(lk)
                    toward, away = (back, fwd) if end == lk.a else (fwd, back)
                    arms[end].append((_axis(self.nodes[nxt].xy - self.nodes[end].xy), c, toward, away))
            for key, at in arms.items():
                if self.nodes[key].kind not in ("signalised", "priority"):
                    continue
                for out, _, toward, away in at:
                    ahead = [a for a in at if np.dot(a[0], -out) > 0.9]
                    # Into this arm: from the left lane of the road ahead of it, or a left turn.
                    feeds = [a for a in at if np.dot(_left(-a[0]), out) > 0.9 and a[2] > 0]
                    fed = away < 2 or feeds or not ahead or ahead[0][2] >= away
                    # Out of this arm: the left lane goes left or straight on.
                    left = [a for a in at if np.dot(a[0], _left(-out)) > 0.9 and a[3] > 0]
                    goes = toward < 2 or left or not ahead or ahead[0][3] >= toward
                    if fed and goes:
                        continue
                    links = chains[ahead[0][1]][1]
                    if links[0].kind == LOCAL:
                        for lk in links:
                            lk.kind = ARTERIAL
                        changed = True

    def _ring_sizes(self) -> None:
        """Ring radii: 14-20 m, or 20-24 m where a 2+2 road enters (its entry and exit take more
        of the ring, and the arms must stay apart)."""
        for key, node in self.nodes.items():
            if node.kind == "roundabout":
                wide = any(lk.kind == ARTERIAL for lk in self._links_at(key))
                node.ring = 20.0 + 4.0 * node.ring if wide else 14.0 + 6.0 * node.ring

    def _shapes(self, rng: np.random.Generator, spec: ProceduralSpec) -> None:
        for lk in self.links:
            pa, pb = self.nodes[lk.a], self.nodes[lk.b]
            off = _across(pb.xy - pa.xy)
            near_ring = "roundabout" in (pa.kind, pb.kind)
            draw = rng.random() < spec.bends
            side, size = (1.0 if rng.random() < 0.5 else -1.0), float(rng.uniform(12.0, 22.0))
            if lk.merge is not None or lk.b[0] == "spur" or near_ring:
                continue
            if abs(off) >= 4.0:
                lk.shape = "s_curve"
            elif draw:
                normal = lk.outward if lk.outward is not None else side * _left(_axis(pb.xy - pa.xy))
                lk.shape, lk.bump = "bump", normal * size

    # -- building ------------------------------------------------------------------------
    def lanes_each_way(self, lk: _Link) -> tuple[int, int]:
        """(forward, back) lanes of a link, forward meaning a to b."""
        if lk.kind == ONE_WAY:
            return (2, 0) if lk.forward else (0, 2)
        n = 2 if lk.kind == ARTERIAL else 1
        return n, n

    def setback(self, key: Key) -> float:
        """Stop line distance from a node's centre [m] (0 at a U-turn end or a bend)."""
        node = self.nodes[key]
        widest = max(max(self.lanes_each_way(lk)) for lk in self._links_at(key))
        if node.kind == "roundabout":
            return node.ring + 12.0 + 2.0 * (widest - 1)
        return 10.0 + 2.0 * widest if node.kind in ("signalised", "priority") else 0.0

    def chains(self) -> list[tuple[list[Key], list[_Link]]]:
        """Roads from node to node through the bends (nodes with two roads), each once."""
        out, used = [], set()
        ends = [key for key, node in self.nodes.items() if node.kind]
        for start in ends:
            for first in self._links_at(start):
                if id(first) in used:
                    continue
                keys, links, here, lk = [start], [], start, first
                while True:
                    used.add(id(lk))
                    links.append(lk)
                    here = lk.b if lk.a == here else lk.a
                    keys.append(here)
                    if self.nodes[here].kind:
                        break
                    lk = next(x for x in self._links_at(here) if x is not lk)
                out.append((keys, links))
        return out

    def build(self, name: str, spec: ProceduralSpec) -> Town | None:
        """The town of this plan, or None where a road's corners do not fit its length."""
        b = TownBuilder(name)
        lay = Layout(b)
        names = {key: (f"J{key[0]}_{key[1]}" if isinstance(key[0], int) else f"U{key[1]}") for key in self.nodes}
        for key, node in self.nodes.items():
            if not node.kind:
                continue
            opts = {}
            if node.kind == "roundabout":
                opts = {"ring": node.ring}
            elif node.kind == "signalised":
                opts = {"crosswalks": node.crosswalks}
            elif node.kind == "priority":
                opts = {"major": self._major(key)}
            lay.node(names[key], node.xy, node.kind, self.setback(key), **opts)
        merges = []
        for keys, links in self.chains():
            fwd, back = self.lanes_each_way(links[0])
            if keys[0] != links[0].a:
                fwd, back = back, fwd
            if not fwd:  # a one-way road runs the way its traffic does
                keys, links, fwd, back = keys[::-1], links[::-1], back, fwd
            fitted = self._route(keys, links)
            if fitted is None:
                return None
            via, radii = fitted
            lay.edge(names[keys[0]], names[keys[-1]], lanes=fwd, back=back, speed=spec.speed(links[0].kind),
                     via=via, radius=radii or 30.0,
                     priority=1 if any(lk.merge is not None for lk in links) else 0)  # fmt: skip
            merges += [lk.merge for lk in links if lk.merge is not None]
        b.description = self.describe()
        lay.build()
        for d, m, u in merges:
            _collector(b, d, m, u, spec.ramp_speed)
        return b.build(route_length=(200.0, 600.0))

    def _major(self, key: Key) -> tuple[float, ...]:
        """Outward headings [deg] of a priority junction's major road: the arterial, else the
        straight road through a T, else the east-west road."""
        here = self.nodes[key].xy
        arms = {}
        for lk in self._links_at(key):
            other = lk.b if lk.a == key else lk.a
            heading = round(math.degrees(math.atan2(*_axis(self.nodes[other].xy - here)[::-1]))) % 360
            arms[heading] = lk.kind
        pairs = [(h, (h + 180) % 360) for h in (0, 90) if h in arms and (h + 180) % 360 in arms]
        pairs.sort(key=lambda pr: (-_rank(arms[pr[0]]), pr[0]))
        return tuple(float(h) for h in pairs[0]) if pairs else ()

    def _route(self, keys: list[Key], links: list[_Link]) -> tuple[list, list[float]] | None:
        """The via points and corner radii of a chain, fitted to its length: bumps and S-curves
        are dropped, then corners tightened, until every corner fits; None if none does."""
        back_a, back_b = self.setback(keys[0]), self.setback(keys[-1])
        for shaped in (True, False):
            points, radii = self._points(keys, links, shaped)
            # A gentle corner gets a wide radius: its arc must be MIN_PIECE long on the inner lane too.
            floor = [max(MIN_RADIUS, MIN_PIECE / turn + 2 * LANE_WIDTH) if turn > 1e-6 else MIN_RADIUS
                     for turn in _turns(points)]  # fmt: skip
            radii = [max(r, f) for r, f in zip(radii, floor, strict=True)]
            for _ in range(5):
                if _fits(points, radii, back_a, back_b):
                    return [p for p in points[1:-1]], radii
                radii = [max(f, r * 0.7) for r, f in zip(radii, floor, strict=True)]
        return None

    def _points(self, keys: list[Key], links: list[_Link], shaped: bool) -> tuple[list[np.ndarray], list[float]]:
        pts, radii = [self.nodes[keys[0]].xy], []
        for n, lk in enumerate(links):
            p, q = self.nodes[keys[n]].xy, self.nodes[keys[n + 1]].xy
            u = _axis(q - p)
            along = float(np.dot(q - p, u))
            # Where a shape may start: past the stop line (or the bend) and a straight of MIN_PIECE.
            lead_p, lead_q = (self._lead(key) + MIN_PIECE + 10.0 for key in (keys[n], keys[n + 1]))
            if lk.merge is not None:
                self._place_merge(lk, keys[n], keys[n + 1])
                inner = sorted(lk.merge[:2], key=lambda x: float(np.dot(x - p, u))) if lk.merge[2].any() else []
                pts += inner
                radii += [MIN_RADIUS] * len(inner)  # (straight on: no arc)
            elif shaped and lk.shape == "s_curve":
                pts += [p + u * max(0.3 * along, lead_p), q - u * max(0.3 * along, lead_q)]
                radii += [40.0, 40.0]
            elif shaped and lk.shape == "bump":
                rise = 25.0
                pts += [p + u * lead_p, p + u * (lead_p + rise) + lk.bump, q - u * (lead_q + rise) + lk.bump,
                        q - u * lead_q]  # fmt: skip
                radii += [30.0] * 4
            if n + 1 < len(links):
                pts.append(q)
                radii.append(self.nodes[keys[n + 1]].bend_radius)
        pts.append(self.nodes[keys[-1]].xy)
        return pts, radii

    def _lead(self, key: Key) -> float:
        """How far from a node its road may start to bend [m]: its stop line (a junction), its
        corner's tangent (a bend, at most 45 m), nothing (a U-turn end)."""
        node = self.nodes[key]
        return self.setback(key) + 2.0 if node.kind else node.bend_radius

    def _place_merge(self, lk: _Link, first: Key, second: Key) -> None:
        """The collector's diverge D and merge M on its link, for traffic with the town's outside on its
        right; a link too short for it loses it (direction (0, 0))."""
        u = np.array([-lk.outward[1], lk.outward[0]])  # right of u is outward
        ends = sorted((first, second), key=lambda key: float(np.dot(self.nodes[key].xy, u)))
        lead = [self._lead(key) for key in ends]
        d = self.nodes[ends[0]].xy + u * (lead[0] + 30.0)
        m = self.nodes[ends[1]].xy - u * (lead[1] + 20.0)
        room = float(np.dot(m - d, u))
        lk.merge = (d, m, u) if room >= 2 * RAMP + 60.0 else (d, m, np.zeros(2))

    def describe(self) -> str:
        kinds = [n.kind for n in self.nodes.values()]
        parts = [f"a generated {self.size[0]}x{self.size[1]} grid: {kinds.count('signalised')} signalised and "
                 f"{kinds.count('priority')} priority junctions"]  # fmt: skip
        if "roundabout" in kinds:
            parts.append("a roundabout")
        if self.one_way:
            parts.append("a one-way pair")
        if any(lk.merge is not None and lk.merge[2].any() for lk in self.links):
            parts.append("an arterial with an exit and a merge")
        if kinds.count("uturn"):
            parts.append(f"{kinds.count('uturn')} dead ends")
        return ", ".join(parts)


def _rank(kind: str) -> int:
    return {LOCAL: 0, ONE_WAY: 1, ARTERIAL: 2}[kind]


def _axis(v: np.ndarray) -> np.ndarray:
    """The grid axis (unit, signed) closest to ``v``."""
    if abs(v[0]) >= abs(v[1]):
        return np.array([math.copysign(1.0, v[0]), 0.0])
    return np.array([0.0, math.copysign(1.0, v[1])])


def _left(u: np.ndarray) -> np.ndarray:
    return np.array([-u[1], u[0]])


def _across(v: np.ndarray) -> float:
    """How far ``v`` runs across its grid axis [m]."""
    return float(np.dot(v, _left(_axis(v))))


def _turns(points: list[np.ndarray]) -> list[float]:
    """Heading change at each interior point of a polyline [rad, >= 0]."""
    seg = np.diff(np.asarray(points, float), axis=0)
    h = np.arctan2(seg[:, 1], seg[:, 0])
    return [abs(math.remainder(float(b - a), 2 * math.pi)) for a, b in zip(h, h[1:], strict=False)]


def _fits(points: list[np.ndarray], radii: list[float], back_a: float, back_b: float) -> bool:
    """Whether :func:`~php_cli.world.towns.kit.rounded` can round these corners and cut the setbacks,
    leaving every straight at least ``MIN_PIECE`` long (a route may end on any road lane, and the
    drivers stop short of a path that ends within a few metres)."""
    p = np.asarray(points, float)
    length = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if np.any(length < 1e-6):
        return False
    cut = np.array([back_a + 2.0, *(r * math.tan(t / 2) for r, t in zip(radii, _turns(points), strict=True)),
                    back_b + 2.0])  # fmt: skip
    return bool(np.all(cut[:-1] + cut[1:] + MIN_PIECE <= length))


def _collector(b: TownBuilder, d: np.ndarray, m: np.ndarray, u: np.ndarray, speed: float) -> None:
    """A one-lane collector road beside a 2+2 arterial: it leaves the rightmost lane at ``d``
    (an exit), runs alongside and merges back into it at ``m`` (junctions of kind ``"merge"``,
    as the ``highway`` town's ramps; the arterial has way)."""
    if not u.any():
        return
    right = np.array([u[1], -u[0]])
    lane_off = 1.5 * LANE_WIDTH  # the rightmost of two lanes, from the centre line [m]
    ramp_off = lane_off + LANE_WIDTH + RAMP_GAP
    into = _lane_at(b, d + right * lane_off, u, end=True)
    out = _lane_at(b, m + right * lane_off, u, end=False)
    # The collector runs alongside, RAMP_GAP from the arterial (each ramp an S between parallel lanes,
    # as in the highway town; a collector swinging away would need a far longer link).
    r0, r1 = d + u * RAMP + right * ramp_off, m - u * RAMP + right * ramp_off
    tag = f"C{len(b.junctions)}"
    ramp = chain(b, [np.stack([r0, r1])], [f"{tag}.0", f"{tag}.1"], 1, 0, speed)
    b.connect(into, ramp[0].fwd[0], b.junction("merge", d, RAMP), priority=1)
    b.connect(ramp[-1].fwd[0], out, b.junction("merge", m, RAMP), priority=0)


def _lane_at(b: TownBuilder, xy: np.ndarray, u: np.ndarray, end: bool) -> int:
    """The road lane heading ``u`` that ends (or starts) at ``xy``."""
    best, gap = -1, 0.5
    for rec in b.records:
        if rec.junction_id is not None:
            continue
        p = rec.centre[-1] if end else rec.centre[0]
        h = rec.lane.heading_at(rec.length if end else 0.0)
        dist = float(np.linalg.norm(p - xy))
        if dist < gap and math.cos(h - math.atan2(u[1], u[0])) > 0.99:
            best, gap = rec.id, dist
    assert best >= 0, f"no lane heading {u} at {xy}"
    return best


__all__ = ["PREFIX", "ProceduralSpec", "SpecError", "generate", "town_name", "usable"]
