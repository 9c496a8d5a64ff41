"""Reading ``php export`` output back: documents to :class:`DoubleEdgeLabel` / :class:`Prediction` objects.

:func:`read_double_edges` takes a ``.json`` file (one frame), a ``.jsonl`` file (one frame
a line) or a folder (its ``*.json`` files by name, then its ``*.jsonl`` files), and
returns one :class:`ExportedFrame` per document. Any format 1.x document reads (1.0 is a
plain label). Double-edges fill slots ``0..n-1`` in the order written; the rest is
padding, as in a label. Integer fields come back with the label's dtypes and points as
float32, so a ground-truth export reads back equal to the labels bit for bit
(:meth:`DoubleEdgeLabel.equals`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from php_cli.dataset.format import DatasetError
from php_cli.drive.interpreter import Trajectory
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.label.json_io import label_from_json
from php_cli.model.prediction import Prediction
from php_cli.world.scene import SIGNAL_NAMES


@dataclass
class ExportedFrame:
    """One exported document, read back."""

    frame: dict[str, Any]  # the ``frame`` object: episode_index, frame_index, source, dataset, checkpoint, ...
    config: LabelConfig  # the configuration ``label`` follows
    label: DoubleEdgeLabel  # a Prediction (with probabilities) when the document holds one
    trajectory: Trajectory | None  # the interpreter's output on ``label``
    ground_truth: DoubleEdgeLabel | None = None  # the labels beside a prediction
    ground_truth_trajectory: Trajectory | None = None
    ego_speed: float | None = None  # [m/s]
    settings: dict[str, Any] | None = None  # the ``export`` object

    @property
    def key(self) -> tuple[int, int]:
        """``(episode_index, frame_index)``."""
        return int(self.frame["episode_index"]), int(self.frame["frame_index"])


def _trajectory(doc: dict[str, Any] | None) -> Trajectory | None:
    if doc is None:
        return None
    path = np.array([(p["x"], p["y"]) for p in doc["path"]], np.float64).reshape(-1, 2)
    stop_at = doc.get("stop_distance")
    return Trajectory(
        path,
        float(doc["speed"]),
        bool(doc["stop"]),
        str(doc["reason"]),
        math.inf if stop_at is None else float(stop_at),
        np.asarray(doc.get("speed_profile", []), np.float64),
    )


def _prediction(doc: dict[str, Any], label: DoubleEdgeLabel, cfg: LabelConfig) -> Prediction:
    """``label`` (the decisions) with the document's probabilities; padding has probability 0."""
    nd, n = cfg.nd, cfg.np
    score, int_prob, dir_prob = (np.zeros(nd, np.float32) for _ in range(3))
    occ_prob, plan_prob = np.zeros((nd, n), np.float32), np.zeros((nd, n), np.float32)
    for i, de in enumerate(doc["double_edges"]):
        score[i], int_prob[i], dir_prob[i] = de["score"], de["int_prob"], de["dir_prob"]
        points = de["left_edge"] + de["right_edge"]
        occ_prob[i] = [p["occ_prob"] for p in points]
        plan_prob[i] = [p["plan_prob"] for p in points]
    signal = doc["signal_prob"]
    return Prediction(
        **{f: getattr(label, f) for f in label.__dataclass_fields__},
        score=score,
        int_prob=int_prob,
        dir_prob=dir_prob,
        occ_prob=occ_prob,
        plan_prob=plan_prob,
        signal_prob=np.array([signal[name] for name in SIGNAL_NAMES], np.float32),
    )


def frame_from_document(doc: dict[str, Any]) -> ExportedFrame:
    """One document (a parsed JSON object) as an :class:`ExportedFrame`.

    :raises ValueError, KeyError, TypeError: not a readable double-edge document
    """
    if not isinstance(doc, dict):
        raise ValueError("not a JSON object")
    label, cfg = label_from_json(doc)
    if "signal_prob" in doc:
        label = _prediction(doc, label, cfg)
    gt = gt_trajectory = None
    if "ground_truth" in doc:
        inner = doc["ground_truth"]
        gt, _ = label_from_json({"format_version": doc["format_version"], **inner})
        gt_trajectory = _trajectory(inner.get("trajectory"))
    return ExportedFrame(
        frame=dict(doc["frame"]),
        config=cfg,
        label=label,
        trajectory=_trajectory(doc.get("trajectory")),
        ground_truth=gt,
        ground_truth_trajectory=gt_trajectory,
        ego_speed=float(doc["ego_speed"]) if "ego_speed" in doc else None,
        settings=dict(doc["export"]) if "export" in doc else None,
    )


def _parse(text: str, where: str, path: Path) -> ExportedFrame:
    try:
        return frame_from_document(json.loads(text))
    except json.JSONDecodeError as e:
        raise DatasetError(path, f"{where}not valid JSON ({e.msg})") from e
    except KeyError as e:
        raise DatasetError(path, f"{where}not a double-edge document (no {e.args[0]!r})") from e
    except (ValueError, TypeError, IndexError) as e:
        raise DatasetError(path, f"{where}not a double-edge document ({e})") from e


def _read_file(path: Path) -> list[ExportedFrame]:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(path, f"cannot read ({getattr(e, 'strerror', None) or e})") from e
    if path.suffix == ".jsonl":
        lines = text.splitlines()
        return [_parse(line, f"line {n}: ", path) for n, line in enumerate(lines, 1) if line.strip()]
    return [_parse(text, "", path)]


def read_double_edges(path: str | os.PathLike) -> list[ExportedFrame]:
    """Every frame ``php export`` wrote at ``path``: a ``.json`` file, a ``.jsonl`` file or a folder.

    :raises DatasetError: missing, unreadable, or a document that is not a double-edge document
    """
    path = Path(path)
    if path.is_dir():
        visible = [p for p in sorted(path.iterdir()) if not p.name.startswith(".") and p.is_file()]
        files = [p for p in visible if p.suffix == ".json"] + [p for p in visible if p.suffix == ".jsonl"]
        return [frame for f in files for frame in _read_file(f)]
    if not path.exists():
        raise DatasetError(path, "missing")
    return _read_file(path)
