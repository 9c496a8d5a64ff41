"""The documents ``php export`` writes: one frame's double-edges as JSON, format 1.1.

``schemas/double_edge.schema.json`` is the contract. Format 1.0 is the label alone
(:func:`php_cli.label.json_io.label_to_json`, which this builds on); 1.1 adds, all
optional: a prediction's probabilities (``score``, ``int_prob``, ``dir_prob`` per
double-edge, ``occ_prob``, ``plan_prob`` per point, ``signal_prob``), the measured
``ego_speed``, the interpreter's ``trajectory`` (Path, Speed, Stop), the
``ground_truth`` beside a prediction and the ``export`` settings. Only valid
double-edges are written, in slot order; a prediction's ``lane_id`` is the index of the
query that predicted it. Every number is the value in memory: float32 arrays are written
as the doubles they convert to, so they read back bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from php_cli.drive.interpreter import Trajectory
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.label.json_io import label_to_json
from php_cli.model.prediction import Prediction
from php_cli.world.scene import SIGNAL_NAMES

FORMAT_VERSION = "1.1"


def trajectory_to_json(trajectory: Trajectory) -> dict[str, Any]:
    """The interpreter's output as the schema's ``trajectory`` (``stop_distance`` null when infinite)."""
    stop_at = float(trajectory.stop_distance)
    return {
        "path": [{"x": x, "y": y} for x, y in np.asarray(trajectory.path, np.float64).reshape(-1, 2).tolist()],
        "speed": float(trajectory.speed),
        "stop": bool(trajectory.stop),
        "reason": str(trajectory.reason),
        "stop_distance": stop_at if math.isfinite(stop_at) else None,
        "speed_profile": np.asarray(trajectory.speed_profile, np.float64).tolist(),
    }


def _with_probabilities(doc: dict[str, Any], pred: Prediction) -> dict[str, Any]:
    """``label_to_json``'s double-edges of ``pred`` with the probabilities each decision came from."""
    nh = pred.points.shape[1] // 2
    out = []
    for de, i in zip(doc["double_edges"], np.flatnonzero(pred.valid).tolist(), strict=True):
        for side, offset in (("left_edge", 0), ("right_edge", nh)):
            occ = pred.occ_prob[i, offset : offset + nh].tolist()
            plan = pred.plan_prob[i, offset : offset + nh].tolist()
            for p, o, q in zip(de[side], occ, plan, strict=True):
                p["occ_prob"], p["plan_prob"] = o, q
        out.append(
            {
                "lane_id": de["lane_id"],
                "score": de["score"],
                "int": de["int"],
                "int_prob": float(pred.int_prob[i]),
                "dir": de["dir"],
                "dir_prob": float(pred.dir_prob[i]),
                "left_edge": de["left_edge"],
                "right_edge": de["right_edge"],
            }
        )
    return out


def frame_document(
    label: DoubleEdgeLabel,
    cfg: LabelConfig,
    meta: Mapping[str, Any],
    *,
    settings: Mapping[str, Any],
    ego_speed: float | None = None,
    trajectory: Trajectory | None = None,
    ground_truth: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The format 1.1 document of one frame.

    :param label: a :class:`Prediction` (its probabilities are written) or a ground-truth label
    :param cfg: the label configuration ``label`` follows (a prediction: its checkpoint's)
    :param meta: the ``frame`` object (episode_index, frame_index, town, seed, timestamp [s], source, ...)
    :param settings: the ``export`` object (the export settings that made it)
    :param ego_speed: the measured ego speed [m/s]
    :param trajectory: the interpreter's output on ``label``
    :param ground_truth: :func:`ground_truth_object` of the same frame, beside a prediction
    """
    pred = label if isinstance(label, Prediction) else None
    base = label_to_json(label, cfg, meta, scores=pred.score if pred is not None else None)
    doc: dict[str, Any] = {"format_version": FORMAT_VERSION, "frame": base["frame"], "export": dict(settings)}
    doc["config"] = base["config"]
    if ego_speed is not None:
        doc["ego_speed"] = float(ego_speed)
    doc["speed"], doc["signal"] = base["speed"], base["signal"]
    if pred is not None:
        doc["signal_prob"] = dict(zip(SIGNAL_NAMES, pred.signal_prob.tolist(), strict=True))
    doc["target_point"] = base["target_point"]
    doc["double_edges"] = _with_probabilities(base, pred) if pred is not None else base["double_edges"]
    if trajectory is not None:
        doc["trajectory"] = trajectory_to_json(trajectory)
    if ground_truth is not None:
        doc["ground_truth"] = dict(ground_truth)
    return doc


def ground_truth_object(
    label: DoubleEdgeLabel, cfg: LabelConfig, trajectory: Trajectory | None = None
) -> dict[str, Any]:
    """The ``ground_truth`` object written beside a prediction: the labels and their trajectory."""
    base = label_to_json(label, cfg, {})
    out = {k: base[k] for k in ("config", "speed", "signal", "target_point", "double_edges")}
    if trajectory is not None:
        out["trajectory"] = trajectory_to_json(trajectory)
    return out
