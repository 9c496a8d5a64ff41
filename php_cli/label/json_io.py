"""One frame's double-edge structure as JSON (``schemas/double_edge.schema.json``).

``php export`` writes predictions in this form and viewers read it; ground-truth labels
use the same form, without scores. Only valid double-edges are written.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.world.scene import SIGNAL_NAMES

FORMAT_VERSION = "1.0"


def _edge(points: np.ndarray, occ: np.ndarray, plan: np.ndarray) -> list[dict[str, Any]]:
    return [
        {"x": x, "y": y, "occ": o, "plan": p}
        for (x, y), o, p in zip(points.tolist(), occ.tolist(), plan.tolist(), strict=True)
    ]


def label_to_json(
    label: DoubleEdgeLabel,
    cfg: LabelConfig,
    meta: Mapping[str, Any],
    scores: Sequence[float] | np.ndarray | None = None,
) -> dict[str, Any]:
    """The JSON document of one frame.

    :param label: the frame's label or prediction (``points`` etc. as the labeller lays them out)
    :param cfg: the configuration it follows
    :param meta: the ``frame`` object: ``episode_index``, ``frame_index`` and any of ``town``,
        ``seed``, ``timestamp`` [s], ``source``
    :param scores: predictions only: lane-existence probability per double-edge (nd,)
    """
    nh = label.points.shape[1] // 2
    edges = []
    for i in np.flatnonzero(label.valid):
        de: dict[str, Any] = {"lane_id": int(label.lane_id[i])}
        if scores is not None:
            de["score"] = float(scores[i])
        de["int"] = int(label.int[i])
        de["dir"] = int(label.dir[i])
        de["left_edge"] = _edge(label.points[i, :nh], label.occ[i, :nh], label.plan[i, :nh])
        de["right_edge"] = _edge(label.points[i, nh:], label.occ[i, nh:], label.plan[i, nh:])
        edges.append(de)
    x, y = np.asarray(label.target_point, np.float32).tolist()
    return {
        "format_version": FORMAT_VERSION,
        "frame": dict(meta),
        "config": cfg.to_dict(),
        "speed": float(label.speed),
        "signal": SIGNAL_NAMES[int(label.signal)],
        "target_point": {"x": x, "y": y},
        "double_edges": edges,
    }


def label_from_json(doc: Mapping[str, Any]) -> tuple[DoubleEdgeLabel, LabelConfig]:
    """Inverse of :func:`label_to_json` (scores and frame metadata are not part of a label).

    :raises ValueError: another major format version, or more double-edges than ``nd``
    """
    version = str(doc.get("format_version", ""))
    if version.split(".")[0] != FORMAT_VERSION.split(".")[0]:
        raise ValueError(f"double-edge JSON format_version {version!r} is not readable (this reader: {FORMAT_VERSION})")
    cfg = LabelConfig.from_dict(dict(doc["config"]))
    edges = doc["double_edges"]
    if len(edges) > cfg.nd:
        raise ValueError(f"{len(edges)} double-edges but config nd is {cfg.nd}")
    label = DoubleEdgeLabel.empty(cfg)
    for i, de in enumerate(edges):
        pts = de["left_edge"] + de["right_edge"]
        if len(de["left_edge"]) != cfg.points_per_edge or len(de["right_edge"]) != cfg.points_per_edge:
            raise ValueError(f"double-edge {i}: edges need {cfg.points_per_edge} points each")
        label.points[i] = [(p["x"], p["y"]) for p in pts]
        label.occ[i] = [p["occ"] for p in pts]
        label.plan[i] = [p["plan"] for p in pts]
        label.valid[i] = True
        label.lane_id[i] = de["lane_id"]
        label.int[i] = de["int"]
        label.dir[i] = de["dir"]
    label.speed = float(np.float32(doc["speed"]))
    label.signal = SIGNAL_NAMES.index(doc["signal"])
    label.target_point = np.array([doc["target_point"]["x"], doc["target_point"]["y"]], np.float32)
    return label, cfg
