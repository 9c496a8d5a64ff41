"""Small scene builders for the labeller tests: straight and curved lanes, boxes, routes.

The builders are plain functions, reached from tests through the session fixture ``sb``
(a session fixture works inside hypothesis tests, a function-scoped one does not).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from php_cli.world import geometry as geo
from php_cli.world.scene import AGENT_VEHICLE, AgentSet, LaneSet, LightSet, SceneState


def straight(p0, p1, step: float = 1.0) -> np.ndarray:
    """Centre line from ``p0`` to ``p1`` [m], vertices about ``step`` apart."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    n = max(2, int(np.ceil(np.linalg.norm(p1 - p0) / step)) + 1)
    return p0 + np.linspace(0.0, 1.0, n)[:, None] * (p1 - p0)


def arc(centre, radius: float, a0: float, a1: float, step: float = 1.0) -> np.ndarray:
    """Circular arc from angle ``a0`` to ``a1`` [rad] around ``centre``."""
    n = max(3, int(np.ceil(abs(a1 - a0) * radius / step)) + 1)
    a = np.linspace(a0, a1, n)
    return np.asarray(centre, float) + radius * np.stack([np.cos(a), np.sin(a)], axis=-1)


def join(*parts: np.ndarray) -> np.ndarray:
    """Concatenate polylines that share end points (the repeated vertex dropped)."""
    out = [parts[0]]
    for p in parts[1:]:
        out.append(p[1:] if np.allclose(p[0], out[-1][-1]) else p)
    return np.concatenate(out)


def lane(lane_id: int, centre, width: float = 3.5, junction: bool = False, speed_limit: float = 13.0) -> dict:
    return dict(id=lane_id, centre=np.asarray(centre, float), width=width, junction=junction, speed_limit=speed_limit)


def lane_set(lanes: list[dict]) -> LaneSet:
    if not lanes:
        return LaneSet.empty()
    centres = [ln["centre"] for ln in lanes]
    edge = lambda c, off: geo.offset_polyline(c, off) if len(c) > 1 else c  # noqa: E731
    lefts = [edge(c, ln["width"] / 2) for c, ln in zip(centres, lanes, strict=True)]
    rights = [edge(c, -ln["width"] / 2) for c, ln in zip(centres, lanes, strict=True)]
    return LaneSet(
        ids=np.array([ln["id"] for ln in lanes], np.int32),
        offsets=np.concatenate([[0], np.cumsum([len(c) for c in centres])]).astype(np.int32),
        centre=np.concatenate(centres).astype(np.float32),
        left=np.concatenate(lefts).astype(np.float32),
        right=np.concatenate(rights).astype(np.float32),
        width=np.array([ln["width"] for ln in lanes], np.float32),
        junction=np.array([ln["junction"] for ln in lanes], bool),
        speed_limit=np.array([ln["speed_limit"] for ln in lanes], np.float32),
        line_right=np.zeros(len(lanes), np.int8),
        line_left=np.zeros(len(lanes), np.int8),
    )


def agents(boxes: list[tuple]) -> AgentSet:
    """Boxes ``(x, y, heading, length, width[, kind])`` [m, rad]."""
    if not boxes:
        return AgentSet.empty()
    b = [tuple(x) + (AGENT_VEHICLE,) * (6 - len(x)) for x in boxes]
    f = lambda i: np.array([x[i] for x in b], np.float32)  # noqa: E731
    return AgentSet(
        kind=np.array([x[5] for x in b], np.int8),
        xy=np.stack([f(0), f(1)], axis=-1),
        heading=f(2),
        length=f(3),
        width=f(4),
        height=np.full(len(b), 1.5, np.float32),
        speed=np.zeros(len(b), np.float32),
    )


def scene(
    lanes: list[dict],
    boxes: list[tuple] = (),
    ego=(0.0, 0.0, 0.0),
    ego_lane: int = -1,
    route=(),
    plan_path=None,
    signal: int = 0,
    target=(0.0, 0.0),
    ego_speed: float = 5.0,
) -> SceneState:
    path = np.zeros((0, 2), np.float32) if plan_path is None else geo.resample_step(np.asarray(plan_path, float), 1.0)
    return SceneState(
        ego_pose=np.asarray(ego, float),
        ego_speed=ego_speed,
        ego_size=np.array([4.5, 1.9]),
        ego_lane=ego_lane,
        lanes=lane_set(list(lanes)),
        agents=agents(list(boxes)),
        lights=LightSet.empty(),
        route_lanes=np.asarray(route, np.int32),
        plan_path=path.astype(np.float32),
        signal=signal,
        target_point=np.asarray(target, np.float32),
    )


@pytest.fixture(scope="session")
def sb() -> SimpleNamespace:
    return SimpleNamespace(
        straight=straight, arc=arc, join=join, lane=lane, lane_set=lane_set, agents=agents, scene=scene
    )
