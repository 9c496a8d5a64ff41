"""Small synthetic scenes for the renderer's tests, benchmark and sample images.

They build :class:`SceneState` objects directly (no town, no simulation): a straight
two-way road, and a signalised crossroads with 48 lanes, traffic, pedestrians
and lights. Right-hand traffic and the builder's line-type conventions (a shared
boundary is marked by one of its lanes only).
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import LineType

from php_cli.world import geometry as geo
from php_cli.world.scene import (
    AGENT_OBSTACLE,
    AGENT_PEDESTRIAN,
    AGENT_VEHICLE,
    SIGNAL_GREEN,
    SIGNAL_RED,
    AgentSet,
    CrosswalkSet,
    LaneSet,
    LightSet,
    SceneState,
)

LANE_WIDTH = 3.5  # [m]


def lane_set(
    centres: list[np.ndarray],
    width: float | list[float] = LANE_WIDTH,
    line_right: list[int] | None = None,
    line_left: list[int] | None = None,
    junction: list[bool] | None = None,
    step: float = 1.0,
) -> LaneSet:
    """A :class:`LaneSet` from centre polylines (resampled every ``step`` m), edges offset by half the width."""
    n = len(centres)
    widths = np.broadcast_to(np.asarray(width, np.float32), (n,))
    pts = [geo.resample_step(np.asarray(c, float), step) for c in centres]
    counts = [len(p) for p in pts]
    centre = np.concatenate(pts) if pts else np.zeros((0, 2))
    left = np.concatenate([geo.offset_polyline(p, w / 2) for p, w in zip(pts, widths, strict=True)]) if pts else centre
    right = (
        np.concatenate([geo.offset_polyline(p, -w / 2) for p, w in zip(pts, widths, strict=True)]) if pts else centre
    )
    none = [LineType.NONE] * n
    return LaneSet(
        ids=np.arange(n, dtype=np.int32),
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int32),
        centre=centre.astype(np.float32),
        left=left.astype(np.float32),
        right=right.astype(np.float32),
        width=widths.astype(np.float32).copy(),
        junction=np.asarray(junction if junction is not None else [False] * n, bool),
        speed_limit=np.full(n, 13.9, np.float32),
        line_right=np.asarray(line_right if line_right is not None else none, np.int8),
        line_left=np.asarray(line_left if line_left is not None else none, np.int8),
    )


def agent_set(rows: list[tuple]) -> AgentSet:
    """Agents from rows ``(kind, x, y, heading, length, width, height[, speed])``."""
    if not rows:
        return AgentSet.empty()
    rows = [tuple(r) + (0.0,) * (8 - len(r)) for r in rows]
    a = np.asarray(rows, float)
    f = lambda i: a[:, i].astype(np.float32)  # noqa: E731
    return AgentSet(a[:, 0].astype(np.int8), a[:, 1:3].astype(np.float32), f(3), f(4), f(5), f(6), f(7))


def vehicle(x: float, y: float, heading: float = 0.0, length: float = 4.5, width: float = 1.9,
            height: float = 1.5) -> tuple:  # fmt: skip
    return (AGENT_VEHICLE, x, y, heading, length, width, height)


def pedestrian(x: float, y: float, heading: float = 0.0) -> tuple:
    return (AGENT_PEDESTRIAN, x, y, heading, 0.45, 0.6, 1.75)


def light_set(rows: list[tuple]) -> LightSet:
    """Lights from rows ``(x, y, heading, width, state)``."""
    if not rows:
        return LightSet.empty()
    a = np.asarray(rows, float)
    return LightSet(a[:, 0:2].astype(np.float32), a[:, 2].astype(np.float32), a[:, 3].astype(np.float32),
                    a[:, 4].astype(np.int8))  # fmt: skip


def straight_road_scene(
    forward: int = 2,
    backward: int = 2,
    length: float = 300.0,
    ego_x: float = 0.0,
    ego_lane: int = 0,
    agents: list[tuple] | None = None,
    lights: list[tuple] | None = None,
    crosswalks: np.ndarray | None = None,
    width: float = LANE_WIDTH,
    outer_line: int = LineType.CONTINUOUS_LINE,
) -> SceneState:
    """A straight road along world +x from ``-length/2`` to ``length/2``, its reference line at y = 0.

    ``forward`` lanes drive east right of the reference line (lane 0 the rightmost),
    ``backward`` lanes drive west left of it. The ego stands on forward lane ``ego_lane``
    at ``ego_x`` facing east (with ``forward=0`` it stands on the reference line).
    """
    x0, x1 = -length / 2, length / 2
    centres, lr, ll = [], [], []
    for i in range(forward):
        y = -(forward - i - 0.5) * width
        centres.append(np.array([[x0, y], [x1, y]]))
        lr.append(outer_line if i == 0 else LineType.STRIPED)
        ll.append(outer_line if i == forward - 1 else LineType.NONE)
    for j in range(backward):
        y = (backward - j - 0.5) * width
        centres.append(np.array([[x1, y], [x0, y]]))
        lr.append(outer_line if j == 0 else LineType.STRIPED)
        ll.append(outer_line if forward == 0 and j == backward - 1 else LineType.NONE)
    lanes = lane_set(centres, width, lr, ll)
    ego_y = -(forward - ego_lane - 0.5) * width if forward else 0.0
    return SceneState(
        ego_pose=np.array([ego_x, ego_y, 0.0]),
        ego_speed=0.0,
        ego_size=np.array([4.8, 2.0]),
        ego_lane=ego_lane if forward else -1,
        lanes=lanes,
        agents=agent_set(agents or []),
        lights=light_set(lights or []),
        crosswalks=CrosswalkSet(np.asarray(crosswalks, np.float32).reshape(-1, 4, 2))
        if crosswalks is not None
        else CrosswalkSet.empty(),
    )


def crossroads_scene(seed: int = 0, ego_distance: float = 32.0, arm: float = 130.0) -> SceneState:
    """A signalised crossroads of two-way, two-lane-each-way roads: 48 lanes, 14 cars, 3 walkers, a cone,
    4 lights and 4 zebra crossings.

    The ego approaches from the south on the right lane, ``ego_distance`` m before the
    junction centre; its light is red and a car waits at it, the crossing road has green.
    """
    rng = np.random.default_rng(seed)
    w, box, split = LANE_WIDTH, 15.0, 60.0
    centres, lr, ll, junction = [], [], [], []
    ends_in, starts_out = {}, {}
    for k in range(4):
        th = k * np.pi / 2
        a, n = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
        for i in range(2):  # i = 0 next to the reference line
            off_in, off_out = (i + 0.5) * w * n, -(i + 0.5) * w * n
            for r0, r1 in ((arm, split), (split, box)):  # incoming, towards the centre
                centres.append(np.array([r0 * a + off_in, r1 * a + off_in]))
                lr.append(LineType.CONTINUOUS_LINE if i == 1 else LineType.STRIPED)
                ll.append(LineType.CONTINUOUS_LINE if i == 0 else LineType.NONE)
                junction.append(False)
            ends_in[k, i] = (box * a + off_in, th + np.pi)
            for r0, r1 in ((box, split), (split, arm)):  # outgoing
                centres.append(np.array([r0 * a + off_out, r1 * a + off_out]))
                lr.append(LineType.CONTINUOUS_LINE if i == 1 else LineType.STRIPED)
                ll.append(LineType.NONE)
                junction.append(False)
            starts_out[k, i] = (box * a + off_out, th)
    for (k, i), (p0, h0) in ends_in.items():
        # Incoming on arm k drives towards arm k+2 (straight); right turns reach arm k+1, left arm k-1.
        targets = [((k + 2) % 4, i), ((k + 1) % 4, 1) if i == 1 else ((k + 3) % 4, 0)]
        for tk, ti in targets:
            p1, h1 = starts_out[tk, ti]
            centres.append(geo.hermite(p0, h0, p1, h1, step=1.0))
            lr.append(LineType.NONE)
            ll.append(LineType.NONE)
            junction.append(True)
    lanes = lane_set(centres, w, lr, ll, junction)

    cross = []
    for k in range(4):
        th = k * np.pi / 2
        a, n = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
        r0, r1, half = box - 4.0, box - 1.0, 2 * w
        cross.append([r0 * a - half * n, r0 * a + half * n, r1 * a + half * n, r1 * a - half * n])
    states = [SIGNAL_GREEN, SIGNAL_RED, SIGNAL_GREEN, SIGNAL_RED]  # arm 3 (south) is the ego's
    light_rows = []
    for k in range(4):
        th = k * np.pi / 2
        a, n = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
        xy = box * a + w * n
        light_rows.append((xy[0], xy[1], th + np.pi, 2 * w, states[k]))

    agents = []
    ego_in = (3, 1)
    for k in range(4):
        th = k * np.pi / 2
        a, n = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
        for i in range(2):
            for incoming in (True, False):
                r = box + 6.0 + rng.uniform(0, 8)
                while r < 95:
                    if not (incoming and (k, i) == ego_in and abs(r - ego_distance) < 12):
                        off = (i + 0.5) * w * n * (1 if incoming else -1)
                        p = r * a + off
                        big = rng.uniform() < 0.12
                        agents.append(vehicle(p[0], p[1], th + (np.pi if incoming else 0.0),
                                              8.5 if big else rng.uniform(4.2, 5.0), 2.5 if big else 1.9,
                                              3.2 if big else rng.uniform(1.4, 1.7)))  # fmt: skip
                    r += rng.uniform(14, 45)
    agents = [agents[i] for i in sorted(rng.permutation(len(agents))[:12])]
    # Waiting at the ego's red light in the lane to its left; crossing on green: a car in the junction.
    agents.append(vehicle(0.5 * w, -box - 3.5, np.pi / 2, length=4.4, height=1.45))
    agents.append(vehicle(-6.0, -0.5 * w, 0.0, length=4.8, height=1.6))
    agents.append(pedestrian(-box + 2.5, -5.0, np.pi / 2))
    agents.append(pedestrian(box - 2.5, 3.0, -np.pi / 2))
    agents.append(pedestrian(-3.0, box - 2.5, 0.0))
    agents.append((AGENT_OBSTACLE, 2 * w + 1.2, -60.0, 0.0, 0.5, 0.5, 0.8))
    return SceneState(
        ego_pose=np.array([0.5 * w * 3, -ego_distance, np.pi / 2]),
        ego_speed=6.0,
        ego_size=np.array([4.8, 2.0]),
        ego_lane=-1,
        lanes=lanes,
        agents=agent_set(agents),
        lights=light_set(light_rows),
        crosswalks=CrosswalkSet(np.asarray(cross, np.float32)),
    )
