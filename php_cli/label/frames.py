"""The scene state the labeller reads, for many frames at once, as flat arrays with offsets.

:class:`SceneFrames` is what :func:`~php_cli.label.double_edge.label_frames` labels: the
lanes, agents, routes and plan paths of ``F`` frames concatenated, each set with its
``(F+1,)`` frame offsets, in the world frame. It comes from scenes
(:meth:`SceneFrames.from_scenes`, as ``label_scene`` builds it) or straight from a raw
episode's ``scene.*`` columns (:meth:`SceneFrames.from_columns`, what ``php label``
reads), with no ``SceneState`` built per frame. Geometry is float64 either way: the
labeller computes in float64, and float32 stored values convert exactly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from php_cli.dataset.scene_codec import frame_arrays
from php_cli.world.scene import SceneState

# the scene.* columns the labeller reads (without the prefix)
LABEL_SCENE_COLUMNS = (
    "ego_pose",
    "ego_lane",
    "signal",
    "target_point",
    "route_lanes",
    "plan_path",
    "lanes.id",
    "lanes.centre",
    "lanes.left",
    "lanes.right",
    "lanes.junction",
    "lanes.speed_limit",
    "agents.xy",
    "agents.heading",
    "agents.length",
    "agents.width",
)


def _offsets(counts: Sequence[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(counts, dtype=np.int64)]).astype(np.int64)


@dataclass
class SceneFrames:
    """``F`` frames' scene state; ``x_offsets[f]:x_offsets[f+1]`` are frame ``f``'s rows of ``x``."""

    ego_pose: np.ndarray  # (F, 3) float64: x [m], y [m], heading [rad], world frame
    ego_lane: np.ndarray  # (F,) int64, -1 if none
    signal: np.ndarray  # (F,) int64: 0 none, 1 green, 2 yellow, 3 red
    target_point: np.ndarray  # (F, 2) float32 [m], ego frame
    route_offsets: np.ndarray  # (F+1,) int64
    route_lanes: np.ndarray  # (R,) int64 lane ids, in route order
    path_offsets: np.ndarray  # (F+1,) int64
    plan_path: np.ndarray  # (K, 2) float64 [m]
    lane_offsets: np.ndarray  # (F+1,) int64
    lane_ids: np.ndarray  # (L,) int64
    lane_junction: np.ndarray  # (L,) bool
    lane_speed_limit: np.ndarray  # (L,) float32 [m/s]
    point_offsets: np.ndarray  # (L+1,) int64: lane -> rows of centre, left, right
    centre: np.ndarray  # (P, 2) float64 [m]
    left: np.ndarray  # (P, 2) float64 [m]
    right: np.ndarray  # (P, 2) float64 [m]
    agent_offsets: np.ndarray  # (F+1,) int64
    agent_xy: np.ndarray  # (A, 2) float64 box centres [m]
    agent_heading: np.ndarray  # (A,) float64 [rad]
    agent_length: np.ndarray  # (A,) float64 [m]
    agent_width: np.ndarray  # (A,) float64 [m]

    def __len__(self) -> int:
        return len(self.ego_pose)

    @staticmethod
    def from_scenes(scenes: Sequence[SceneState]) -> SceneFrames:
        """The frames of ``scenes``, in order (any array dtypes; geometry becomes float64)."""

        def cat(arrays: list[np.ndarray], dtype: type, shape: tuple[int, ...] = ()) -> np.ndarray:
            arrays = [np.asarray(a, dtype).reshape(-1, *shape) for a in arrays]
            return np.concatenate(arrays) if arrays else np.zeros((0, *shape), dtype)

        lanes = [s.lanes for s in scenes]
        bounds = [np.asarray(ln.offsets, np.int64).reshape(-1) for ln in lanes]
        polyline = {
            which: cat(
                [np.asarray(getattr(ln, which))[b[0] : b[-1]] for ln, b in zip(lanes, bounds, strict=True)], float, (2,)
            )
            for which in ("centre", "left", "right")
        }
        counts = np.concatenate([np.diff(b) for b in bounds]) if bounds else np.zeros(0, np.int64)
        agents = [s.agents for s in scenes]
        return SceneFrames(
            ego_pose=cat([s.ego_pose for s in scenes], float, (3,)),
            ego_lane=np.array([s.ego_lane for s in scenes], np.int64),
            signal=np.array([s.signal for s in scenes], np.int64),
            target_point=cat([s.target_point for s in scenes], np.float32, (2,)),
            route_offsets=_offsets([np.size(s.route_lanes) for s in scenes]),
            route_lanes=cat([s.route_lanes for s in scenes], np.int64),
            path_offsets=_offsets([np.size(s.plan_path) // 2 for s in scenes]),
            plan_path=cat([s.plan_path for s in scenes], float, (2,)),
            lane_offsets=_offsets([len(b) - 1 for b in bounds]),
            lane_ids=cat([ln.ids for ln in lanes], np.int64),
            lane_junction=cat([ln.junction for ln in lanes], bool),
            lane_speed_limit=cat([ln.speed_limit for ln in lanes], np.float32),
            point_offsets=_offsets(counts),
            **polyline,
            agent_offsets=_offsets([len(np.asarray(a.xy).reshape(-1, 2)) for a in agents]),
            agent_xy=cat([a.xy for a in agents], float, (2,)),
            agent_heading=cat([a.heading for a in agents], float),
            agent_length=cat([a.length for a in agents], float),
            agent_width=cat([a.width for a in agents], float),
        )

    @staticmethod
    def from_columns(columns: Mapping[str, pa.Array | pa.ChunkedArray] | pa.Table) -> SceneFrames:
        """The frames of a run of raw rows, from their ``scene.*`` columns (``LABEL_SCENE_COLUMNS`` suffice).

        :raises ValueError: a column missing or with nulls, or lane edges whose lanes and
            points differ from the centre lines'
        """
        a = frame_arrays(columns, LABEL_SCENE_COLUMNS)
        lanes, points = a["lanes.centre"][0], a["lanes.centre"][1]
        for name in ("lanes.left", "lanes.right"):
            offsets, values = a[name]
            if len(values) != len(points) or not all(map(np.array_equal, offsets, lanes)):
                raise ValueError(f"column 'scene.{name}' does not have the lanes and points of 'scene.lanes.centre'")
        for name in ("lanes.id", "lanes.junction", "lanes.speed_limit"):
            if not np.array_equal(a[name][0][0], lanes[0]):
                raise ValueError(f"column 'scene.{name}' does not have the lanes of 'scene.lanes.centre'")
        agent_offsets = a["agents.xy"][0][0]
        for name in ("agents.heading", "agents.length", "agents.width"):
            if not np.array_equal(a[name][0][0], agent_offsets):
                raise ValueError(f"column 'scene.{name}' does not have the agents of 'scene.agents.xy'")
        return SceneFrames(
            ego_pose=a["ego_pose"][1].astype(float),
            ego_lane=a["ego_lane"][1].astype(np.int64),
            signal=a["signal"][1].astype(np.int64),
            target_point=a["target_point"][1],
            route_offsets=a["route_lanes"][0][0],
            route_lanes=a["route_lanes"][1].astype(np.int64),
            path_offsets=a["plan_path"][0][0],
            plan_path=a["plan_path"][1].astype(float),
            lane_offsets=lanes[0],
            lane_ids=a["lanes.id"][1].astype(np.int64),
            lane_junction=a["lanes.junction"][1],
            lane_speed_limit=a["lanes.speed_limit"][1],
            point_offsets=lanes[1],
            centre=points.astype(float),
            left=a["lanes.left"][1].astype(float),
            right=a["lanes.right"][1].astype(float),
            agent_offsets=agent_offsets,
            agent_xy=a["agents.xy"][1].astype(float),
            agent_heading=a["agents.heading"][1].astype(float),
            agent_length=a["agents.length"][1].astype(float),
            agent_width=a["agents.width"][1].astype(float),
        )
