"""A generator of grid towns: signalised or priority 4-way junctions joined by two-way roads.

The grid's outer arms are joined in pairs by loop roads around the edge, so every lane
has a successor and traffic circulates forever. Used for the test town and as a
building block of larger towns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from php_cli.world.builder import LANE_WIDTH, TownBuilder, arc
from php_cli.world.lanes import URBAN_SPEED
from php_cli.world.town import Junction

ARM_DIRS = [np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([-1.0, 0.0]), np.array([0.0, -1.0])]  # E N W S


@dataclass
class Arm:
    incoming: list[int]  # lanes arriving at the junction, rightmost first
    outgoing: list[int]  # lanes leaving it, rightmost first


def junction_radius(lanes: int) -> float:
    return 9.0 + 3.5 * lanes


def wire_junction(
    b: TownBuilder, j: Junction, arms: dict[int, Arm], signalised: bool, major: tuple[int, ...] = (0, 2)
) -> None:
    """Connectors of a 4-way (or 3-way) junction: straight lane by lane, right turns from the
    rightmost lane, left turns from the leftmost; lights (one phase per arm) or priorities."""
    for k, arm in arms.items():
        prio = 1 if (k in major and not signalised) else 0
        for target, kind in (((k + 2) % 4, "straight"), ((k + 1) % 4, "right"), ((k + 3) % 4, "left")):
            if target not in arms:
                continue
            out = arms[target]
            if kind == "straight":
                for a, c in zip(arm.incoming, out.outgoing, strict=False):
                    b.connect(a, c, j, priority=prio)
            elif kind == "right":
                b.connect(arm.incoming[0], out.outgoing[0], j, priority=prio)
            else:
                b.connect(arm.incoming[-1], out.outgoing[-1], j, priority=prio)
        if signalised:
            b.signal(j, arm.incoming, group=k % 2)  # opposite approaches share a phase
    if signalised:
        b.plan(j, groups=2, green=15.0)


def add_crosswalks(b: TownBuilder, j: Junction, arms: dict[int, Arm], r: float, lanes: int, signalised: bool) -> None:
    half = lanes * LANE_WIDTH + 0.5
    for k, arm in arms.items():
        d = ARM_DIRS[k]
        n = np.array([-d[1], d[0]])
        mid = j.centre + d * (r - 2.0)
        b.crosswalk(j, mid - n * half, mid + n * half, arm.incoming + arm.outgoing, group=k % 2 if signalised else None)


def grid_town(
    name: str,
    nx: int = 2,
    ny: int = 2,
    block: float = 120.0,
    lanes: int = 1,
    signalised: bool = True,
    crosswalks: bool = True,
    speed_limit: float = URBAN_SPEED,
    split: str = "train",
    route_length: tuple[float, float] = (150.0, 500.0),
    builder: TownBuilder | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
    build: bool = True,
):
    """An ``nx`` x ``ny`` grid of junctions ``block`` m apart with ``lanes`` lanes each way."""
    b = builder or TownBuilder(name, split, f"{nx}x{ny} grid of {'signalised' if signalised else 'priority'} junctions")
    r = junction_radius(lanes)
    o = np.asarray(origin, float)
    centre = {(i, k): o + np.array([i * block, k * block]) for i in range(nx) for k in range(ny)}
    junctions = {key: b.junction("signalised" if signalised else "priority", c, r) for key, c in centre.items()}
    arms: dict[tuple[int, int], dict[int, Arm]] = {key: {} for key in centre}

    def road_between(ka, arm_a, kb, arm_b, ref):
        h = b.road(f"{name}{ka}{arm_a}", f"{name}{kb}{arm_b}", ref, lanes=lanes, back=lanes, speed_limit=speed_limit)
        arms[ka][arm_a] = Arm(incoming=h.back, outgoing=h.fwd)
        arms[kb][arm_b] = Arm(incoming=h.fwd, outgoing=h.back)

    for i in range(nx):
        for k in range(ny):
            if i + 1 < nx:
                a, c = centre[(i, k)], centre[(i + 1, k)]
                road_between((i, k), 0, (i + 1, k), 2, np.array([a + ARM_DIRS[0] * r, c + ARM_DIRS[2] * r]))
            if k + 1 < ny:
                a, c = centre[(i, k)], centre[(i, k + 1)]
                road_between((i, k), 1, (i, k + 1), 3, np.array([a + ARM_DIRS[1] * r, c + ARM_DIRS[3] * r]))
    # Outer arms: pairs of neighbours on each side joined by a loop road.
    sides = [
        (0, [(nx - 1, k) for k in range(ny)]),
        (1, [(i, ny - 1) for i in range(nx)]),
        (2, [(0, k) for k in range(ny)]),
        (3, [(i, 0) for i in range(nx)]),
    ]
    for arm, keys in sides:
        for a_key, b_key in zip(keys[0::2], keys[1::2], strict=False):
            ref = loop_ref(centre[a_key], centre[b_key], ARM_DIRS[arm], r)
            road_between(a_key, arm, b_key, arm, ref)
    for key, j in junctions.items():
        wire_junction(b, j, arms[key], signalised)
        if crosswalks:
            add_crosswalks(b, j, arms[key], r, lanes, signalised)
    if not build:
        return b, junctions, arms
    return b.build(route_length=route_length)


def loop_ref(pa: np.ndarray, pb: np.ndarray, out: np.ndarray, r: float, lead: float = 10.0) -> np.ndarray:
    """Reference polyline leaving ``pa`` along ``out``, turning around, entering ``pb`` against ``out``."""
    c = (pa + pb) / 2 + out * (r + lead)
    radius = np.linalg.norm(pb - pa) / 2
    a0 = np.arctan2(*(pa + out * (r + lead) - c)[::-1])
    a1 = np.arctan2(*(pb + out * (r + lead) - c)[::-1])
    mid = np.arctan2(out[1], out[0])
    # Sweep from a0 to a1 through the outward direction.
    sweep = (a1 - a0) % (2 * np.pi)
    through = (mid - a0) % (2 * np.pi)
    end = a0 + sweep if through <= sweep else a0 - ((a0 - a1) % (2 * np.pi))
    bend = arc(c, radius, a0, end, step=2.0)
    return np.concatenate([[pa + out * r], bend, [pb + out * r]])
