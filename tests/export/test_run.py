"""export_dataset: selections, --min-score, batches, pictures, atomic output and refusals that write nothing."""

from __future__ import annotations

import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from php_cli.dataset.format import DatasetError
from php_cli.draw import GAP
from php_cli.export import json_export, read_double_edges
from php_cli.export.run import ExportConfig, ExportError, export_dataset
from php_cli.label.config import LabelConfig
from php_cli.model.layout import LayoutError
from tests.export.helpers import LabelPredictor


def siblings(out: Path) -> list[str]:
    """Everything beside ``out`` whose name mentions it (temporary folders included)."""
    return sorted(p.name for p in out.parent.iterdir() if out.name in p.name)


def test_selection_exports_those_frames_in_order(labelled, tmp_path):
    summary = export_dataset(labelled, tmp_path / "out", episodes=[1], frames=[3, 0])
    assert summary["frames"] == 2 and summary["format"] == "json" and summary["source"] == "ground_truth"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "episode-00001-frame-00000.json",
        "episode-00001-frame-00003.json",
    ]


def test_stream_writes_one_line_per_frame(labelled, labels):
    stream = io.StringIO()
    summary = export_dataset(labelled, None, stream=stream, episodes=[0, 1], frames=[0])
    lines = stream.getvalue().splitlines()
    assert summary["out"] == "-" and summary["format"] == "jsonl" and len(lines) == 2
    assert [(json.loads(s)["frame"]["episode_index"], json.loads(s)["frame"]["frame_index"]) for s in lines] == [
        (0, 0),
        (1, 0),
    ]


def test_min_score_drops_low_scoring_lanes(labelled, labels, label_predictor, tmp_path):
    # The stand-in scores valid lane k 0.99 - 0.015 k: at 0.91 lanes 0..5 stay (0.915), lane 6 (0.9) goes.
    label_predictor.batches.clear()
    export_dataset(labelled, tmp_path / "out", ExportConfig(min_score=0.91, batch_size=2), predictor=label_predictor)
    frames = read_double_edges(tmp_path / "out")
    assert [f.label.num_valid for f in frames] == [min(labels[f.key].num_valid, 6) for f in frames]
    assert all(f.settings["min_score"] == 0.91 for f in frames)
    assert all(f.ground_truth.num_valid == labels[f.key].num_valid for f in frames)  # the labels stay whole
    assert label_predictor.batches == [2, 1, 2, 2]  # episode 0: 3 frames, episode 1: 4 frames, two at a time


def test_pictures_put_prediction_beside_ground_truth(labelled, label_predictor, tmp_path):
    export_dataset(labelled, tmp_path / "gt", ExportConfig(png=True, panel=100), episodes=[0], frames=[1])
    export_dataset(
        labelled,
        tmp_path / "pr",
        ExportConfig(png=True, panel=100),
        episodes=[0],
        frames=[1],
        predictor=label_predictor,
    )
    name = "episode-00000-frame-00001.png"
    gt = cv2.imread(str(tmp_path / "gt" / name))
    pr = cv2.imread(str(tmp_path / "pr" / name))
    assert gt is not None and pr is not None
    # two halves of the ground truth's width with 4 gaps between; the prediction is the labels
    # (same decisions, same trajectory), so below the headings the halves match pixel for pixel
    half = gt.shape[1]
    assert pr.shape == (gt.shape[0], 2 * half + 4 * GAP, 3)
    assert np.array_equal(pr[30:, :half], gt[30:]) and np.array_equal(pr[30:, half + 4 * GAP :], gt[30:])
    assert not np.array_equal(pr[:24, :half], gt[:24])  # "prediction (best.pt)" vs "ground truth"


def test_overwrite_replaces_and_without_it_nothing_changes(labelled, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("keep")
    with pytest.raises(ExportError, match="is not empty; add --overwrite"):
        export_dataset(labelled, out, frames=[0])
    assert [p.name for p in out.iterdir()] == ["old.txt"] and siblings(out) == ["out"]
    export_dataset(labelled, out, ExportConfig(format="jsonl"), frames=[0], overwrite=True)
    assert [p.name for p in out.iterdir()] == ["frames.jsonl"] and siblings(out) == ["out"]


def test_a_failure_midway_leaves_no_output(labelled, tmp_path, monkeypatch):
    real = json_export.frame_document
    calls = []

    def fail_third(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("boom")
        return real(*args, **kwargs)

    monkeypatch.setattr("php_cli.export.run.frame_document", fail_third)
    with pytest.raises(RuntimeError, match="boom"):
        export_dataset(labelled, tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"episodes": [5]}, DatasetError, r": no episode 5 \(episodes: 0\.\.1\)$"),
        ({"episodes": [0], "frames": [3]}, DatasetError, r": episode 0 has 3 frames \(0\.\.2\), not frame 3$"),
        ({"frames": [3]}, DatasetError, r": episode 0 has 3 frames"),  # every selected episode needs the frame
    ],
)
def test_bad_selections_write_nothing(labelled, tmp_path, kwargs, error, message):
    with pytest.raises(error, match=message):
        export_dataset(labelled, tmp_path / "out", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_ground_truth_of_a_raw_dataset_is_refused(raw, tmp_path):
    with pytest.raises(ExportError, match=r"raw: is a raw dataset; the ground truth needs a labelled one"):
        export_dataset(raw, tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


def test_predictions_of_a_raw_dataset_have_no_ground_truth(raw, label_predictor, tmp_path):
    export_dataset(raw, tmp_path / "out", episodes=[1], predictor=label_predictor)
    frames = read_double_edges(tmp_path / "out")
    assert [f.key for f in frames] == [(1, f) for f in range(4)]
    assert all(f.ground_truth is None and "raw_dataset" not in f.frame for f in frames)
    assert frames[0].frame["dataset"] == str(raw) and frames[0].frame["town"] == "straight"


def test_a_checkpoint_of_other_sizes_or_cameras_is_refused(labelled, tmp_path):
    other_sizes = LabelPredictor(labelled, LabelConfig(nd=10, np=10))
    with pytest.raises(LayoutError, match=r"best.pt: does not fit .*N_d x N_p 30x20 vs the network's 10x10"):
        export_dataset(labelled, tmp_path / "out", predictor=other_sizes)
    top = LabelPredictor(labelled, LabelConfig(), cameras=("front", "top"))
    with pytest.raises(LayoutError, match=r"best.pt: does not fit .*: no camera\(s\) top, which the network reads"):
        export_dataset(labelled, tmp_path / "out", predictor=top)
    assert list(tmp_path.iterdir()) == []


def test_a_checkpoint_reading_some_of_the_cameras_exports(labelled, tmp_path):
    front_only = LabelPredictor(labelled, LabelConfig(), cameras=("front",))  # a dataset may have more cameras
    export_dataset(labelled, tmp_path / "out", predictor=front_only)
    assert len(read_double_edges(tmp_path / "out")) == len(front_only.by_mark)


def test_output_inside_the_dataset_is_refused(labelled):
    with pytest.raises(ExportError, match="overlaps the dataset"):
        export_dataset(labelled, labelled / "exported", overwrite=True)
    assert not (labelled / "exported").exists()
