"""Highway training towns: ``highway`` (ramps) and ``motorway`` (two-way, turn loops).

``highway`` is a one-way three-lane circuit with curves both ways. Two off-ramps leave
its rightmost lane and two collector roads bring the traffic back through on-ramps
that merge into the rightmost lane (junction kind ``"merge"``; the highway's lanes
have priority 1, the ramps' merging connectors 0).
"""

from __future__ import annotations

import numpy as np

from php_cli.world.builder import TownBuilder
from php_cli.world.town import Town
from php_cli.world.towns.kit import Layout, chain, rounded

HIGHWAY = 27.0  # [m/s]
RAMP = 20.0  # [m/s]
RAMP_LENGTH = 60.0  # length of the S-shaped ramp connectors [m]
RAMP_GAP = 1.0  # between the ramp's parallel tail and the rightmost highway lane [m]

# The circuit's corners (counter-clockwise) with their fillet radii; the corner at
# (650, 600) is concave, a right-hand bend.
CIRCUIT = [(0.0, 0.0), (1300.0, 0.0), (1300.0, 800.0), (650.0, 600.0), (0.0, 800.0)]
CIRCUIT_RADII = [250.0, 250.0, 250.0, 400.0, 250.0]
# Collector roads from each off-ramp's start to its on-ramp's end (on the merge connector).
COLLECTORS = [
    # bottom straight, diverging at x=650, merging into the east straight at y=440
    (
        (650.0, 0.0),
        [
            (710.0, -8.0),
            (800.0, -8.0),
            (860.0, -60.0),
            (1360.0, -60.0),
            (1360.0, 300.0),
            (1308.0, 345.0),
            (1308.0, 380.0),
        ],
        [60.0, 60.0, 310.0, 40.0, 40.0],
        (1300.0, 440.0),
    ),
    # west straight, diverging at y=430, merging into the bottom straight at x=440
    (
        (0.0, 430.0),
        [(-8.0, 370.0), (-8.0, 340.0), (-60.0, 295.0), (-60.0, -60.0), (290.0, -60.0), (345.0, -8.0), (380.0, -8.0)],
        [40.0, 40.0, 310.0, 40.0, 40.0],
        (440.0, 0.0),
    ),
]


def _split(pieces: list[np.ndarray], points: list[tuple[float, float]]) -> tuple[list[np.ndarray], list[int]]:
    """Split straight pieces at ``points``; return the pieces and, per point, the piece starting there."""
    marks = [np.asarray(p, float) for p in points]
    out: list[np.ndarray] = []
    for piece in pieces:
        cut = [m for m in marks if len(piece) == 2 and _on_segment(piece, m)]
        cut.sort(key=lambda m: float(np.linalg.norm(m - piece[0])))
        start = piece[0]
        for m in cut:
            out.append(np.stack([start, m]))
            start = m
        out.append(np.stack([start, piece[-1]]) if len(piece) == 2 else piece)
    starts = [next(k for k, p in enumerate(out) if np.linalg.norm(p[0] - m) < 1e-6) for m in marks]
    return out, starts


def _on_segment(seg: np.ndarray, p: np.ndarray) -> bool:
    d = seg[1] - seg[0]
    t = float(np.dot(p - seg[0], d) / np.dot(d, d))
    return 1e-6 < t < 1 - 1e-6 and float(np.linalg.norm(seg[0] + t * d - p)) < 1e-6


def highway() -> Town:
    """A one-way 3-lane curved highway circuit (27 m/s) with two off-ramps, collectors and two on-ramp merges."""
    b = TownBuilder("highway", description=highway.__doc__)
    pieces = rounded(CIRCUIT, CIRCUIT_RADII, closed=True)
    diverges = [c[0] for c in COLLECTORS]
    merges = [c[3] for c in COLLECTORS]
    pieces, starts = _split(pieces, diverges + merges)
    names = [f"H{k}" for k in range(len(pieces))]
    hs = chain(b, pieces, names + [names[0]], 3, 0, HIGHWAY, priority=1)
    b.link_roads(hs[-1].fwd, hs[0].fwd)
    n = len(pieces)
    for c, (div, corners, radii, merge) in enumerate(COLLECTORS):
        d, m = starts[c], starts[len(COLLECTORS) + c]
        ramp = rounded(corners, radii)
        rnames = [f"R{c}.{k}" for k in range(len(ramp) + 1)]
        rhs = chain(b, ramp, rnames, 1, 0, RAMP)
        exit_j = b.junction("merge", np.asarray(div, float), RAMP_LENGTH)
        b.connect(hs[(d - 1) % n].fwd[0], rhs[0].fwd[0], exit_j, priority=1)
        merge_j = b.junction("merge", np.asarray(merge, float), RAMP_LENGTH)
        b.connect(rhs[-1].fwd[0], hs[m].fwd[0], merge_j, priority=0)
    return b.build(route_length=(300.0, 1000.0))


def motorway() -> Town:
    """A curvy two-way 3+3 motorway (27 m/s) with a big turn loop at each end."""
    b = TownBuilder("motorway", description=motorway.__doc__)
    lay = Layout(b)
    loop = {"bulb": (60.0, 80.0), "bulb_junction": False}
    lay.node("W", (0.0, 0.0), "uturn", **loop)
    lay.node("E", (1800.0, 350.0), "uturn", **loop)
    lay.edge("W", "E", lanes=3, back=3, speed=HIGHWAY, via=[(700.0, 0.0), (1100.0, 350.0)], radius=300.0, priority=1)
    lay.build()
    return b.build(route_length=(300.0, 1000.0))


__all__ = ["highway", "motorway"]
