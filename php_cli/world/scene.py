"""Scene state: the snapshot of one frame that the renderer, the raw dataset and the labeller share.

Everything is in the world frame (x east, y north, headings counter-clockwise from +x)
unless a name says otherwise, lengths in metres, speeds in m/s, angles in radians.
Lane polylines are ragged: all lanes' points are concatenated and ``offsets[i]:offsets[i+1]``
selects lane ``i``'s rows, which run in the lane's driving direction, ~1 m apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

AGENT_VEHICLE, AGENT_PEDESTRIAN, AGENT_OBSTACLE = 0, 1, 2
AGENT_KINDS = ("vehicle", "pedestrian", "obstacle")

SIGNAL_NONE, SIGNAL_GREEN, SIGNAL_YELLOW, SIGNAL_RED = 0, 1, 2, 3
SIGNAL_NAMES = ("none", "green", "yellow", "red")


@dataclass
class LaneSet:
    """Lanes near the ego (ragged polylines, see the module docstring)."""

    ids: np.ndarray  # (L,) int32, the town's stable lane ids
    offsets: np.ndarray  # (L+1,) int32 row offsets into the point arrays
    centre: np.ndarray  # (P, 2) float32 [m]
    left: np.ndarray  # (P, 2) float32 left edge [m]
    right: np.ndarray  # (P, 2) float32 right edge [m]
    width: np.ndarray  # (L,) float32 [m]
    junction: np.ndarray  # (L,) bool
    speed_limit: np.ndarray  # (L,) float32 [m/s]
    line_right: np.ndarray  # (L,) int8 highway-env LineType of the right edge
    line_left: np.ndarray  # (L,) int8 highway-env LineType of the left edge

    def __len__(self) -> int:
        return len(self.ids)

    def polyline(self, i: int, which: str = "centre") -> np.ndarray:
        return getattr(self, which)[self.offsets[i] : self.offsets[i + 1]]

    @staticmethod
    def empty() -> LaneSet:
        z2 = np.zeros((0, 2), np.float32)
        z = np.zeros(0, np.float32)
        return LaneSet(
            np.zeros(0, np.int32),
            np.zeros(1, np.int32),
            z2,
            z2,
            z2,
            z,
            np.zeros(0, bool),
            z,
            np.zeros(0, np.int8),
            np.zeros(0, np.int8),
        )


@dataclass
class AgentSet:
    """Traffic participants other than the ego: boxes on the ground."""

    kind: np.ndarray  # (A,) int8, AGENT_*
    xy: np.ndarray  # (A, 2) float32 centre [m]
    heading: np.ndarray  # (A,) float32 [rad]
    length: np.ndarray  # (A,) float32 [m]
    width: np.ndarray  # (A,) float32 [m]
    height: np.ndarray  # (A,) float32 [m]
    speed: np.ndarray  # (A,) float32 [m/s]

    def __len__(self) -> int:
        return len(self.kind)

    @staticmethod
    def empty() -> AgentSet:
        z = np.zeros(0, np.float32)
        return AgentSet(np.zeros(0, np.int8), np.zeros((0, 2), np.float32), z, z, z, z, z)


@dataclass
class LightSet:
    """Traffic lights: one per stop line, with its current lamp."""

    xy: np.ndarray  # (S, 2) float32 stop-line centre [m]
    heading: np.ndarray  # (S,) float32 driving direction of the approach [rad]
    width: np.ndarray  # (S,) float32 stop-line length [m]
    state: np.ndarray  # (S,) int8, SIGNAL_*

    def __len__(self) -> int:
        return len(self.state)

    @staticmethod
    def empty() -> LightSet:
        z = np.zeros(0, np.float32)
        return LightSet(np.zeros((0, 2), np.float32), z, z, np.zeros(0, np.int8))


@dataclass
class CrosswalkSet:
    """Zebra crossings near the ego as ground quads (4 corners each)."""

    corners: np.ndarray  # (C, 4, 2) float32 [m]

    @staticmethod
    def empty() -> CrosswalkSet:
        return CrosswalkSet(np.zeros((0, 4, 2), np.float32))


@dataclass
class SceneState:
    """One frame of the world as the labeller and the renderer need it."""

    ego_pose: np.ndarray  # (3,) x [m], y [m], heading [rad]
    ego_speed: float  # [m/s]
    ego_size: np.ndarray  # (2,) length, width [m]
    ego_lane: int  # lane id under the ego on its route (-1 if none)
    lanes: LaneSet
    agents: AgentSet
    lights: LightSet
    crosswalks: CrosswalkSet = field(default_factory=CrosswalkSet.empty)
    route_lanes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # lane ids ahead, in order
    plan_path: np.ndarray = field(
        default_factory=lambda: np.zeros((0, 2), np.float32)
    )  # (K, 2) the path the expert drives next, 1 m apart, from the ego on
    signal: int = SIGNAL_NONE  # light governing the ego's route within 30 m
    target_point: np.ndarray = field(default_factory=lambda: np.zeros(2, np.float32))  # ego frame [m]
