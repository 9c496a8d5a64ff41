"""Exported documents: valid against schemas/double_edge.schema.json, and read back exactly."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from php_cli.drive.interpreter import interpret
from php_cli.export import read_double_edges
from php_cli.export.run import ExportConfig, export_dataset
from php_cli.model.prediction import Prediction
from tests.export.helpers import prediction_of

jsonschema = pytest.importorskip("jsonschema")
SCHEMA = json.loads((Path(__file__).parents[2] / "schemas" / "double_edge.schema.json").read_text())
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def documents(folder: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]


@pytest.fixture(scope="module")
def gt_export(labelled, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gt") / "out"
    export_dataset(labelled, out)
    return out


@pytest.fixture(scope="module")
def pred_export(labelled, label_predictor, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pred") / "out"
    export_dataset(labelled, out, ExportConfig(format="jsonl", batch_size=3), predictor=label_predictor)
    return out


def test_schema_is_valid_draft_2020_12():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


def test_ground_truth_files_validate_one_per_frame(gt_export, labels):
    names = sorted(p.name for p in gt_export.iterdir())
    assert names == sorted(f"episode-{e:05d}-frame-{f:05d}.json" for e, f in labels)
    for doc in documents(gt_export):
        VALIDATOR.validate(doc)
        assert doc["format_version"] == "1.1" and doc["frame"]["source"] == "ground_truth"
        assert "signal_prob" not in doc and "ground_truth" not in doc and "score" not in doc["double_edges"][0]


def test_prediction_lines_validate_with_the_ground_truth_beside(pred_export, labels):
    lines = (pred_export / "frames.jsonl").read_text().splitlines()
    assert len(lines) == len(labels)
    for line in lines:
        doc = json.loads(line)
        VALIDATOR.validate(doc)
        assert doc["frame"]["source"] == "prediction" and doc["frame"]["checkpoint"] == "fake/best.pt"
        assert doc["export"]["min_score"] == 0.5 and doc["export"]["dlf"] is True
        assert set(doc["ground_truth"]) == {"config", "speed", "signal", "target_point", "double_edges", "trajectory"}
        de = doc["double_edges"][0]
        assert list(de) == ["lane_id", "score", "int", "int_prob", "dir", "dir_prob", "left_edge", "right_edge"]
        assert set(de["left_edge"][0]) == {"x", "y", "occ", "plan", "occ_prob", "plan_prob"}


@pytest.mark.parametrize(
    "break_it",
    [
        lambda d: d["double_edges"][0].update(int_prob=1.5),
        lambda d: d["double_edges"][0]["left_edge"][0].pop("y"),
        lambda d: d["signal_prob"].pop("red"),
        lambda d: d["trajectory"].update(stop="yes"),
        lambda d: d["ground_truth"].update(extra=1),
        lambda d: d.update(ego_speed=-1.0),
    ],
)
def test_schema_rejects_broken_prediction_documents(pred_export, break_it):
    doc = json.loads((pred_export / "frames.jsonl").read_text().splitlines()[0])
    broken = copy.deepcopy(doc)
    break_it(broken)
    assert VALIDATOR.is_valid(doc) and not VALIDATOR.is_valid(broken)


def test_ground_truth_reads_back_bit_for_bit(gt_export, labels):
    frames = read_double_edges(gt_export)
    assert [f.key for f in frames] == sorted(labels)
    for f in frames:
        assert type(f.label) is not Prediction and f.label.equals(labels[f.key])
        assert f.label.points.dtype == np.float32 and f.label.lane_id.dtype == np.int32
        assert f.ground_truth is None and f.frame["source"] == "ground_truth"


def test_prediction_reads_back_with_probabilities_and_trajectories(pred_export, labels):
    frames = read_double_edges(pred_export / "frames.jsonl")
    assert [f.key for f in frames] == sorted(labels)
    for f in frames:
        label = labels[f.key]
        want = prediction_of(label)
        got = f.label
        assert isinstance(got, Prediction)
        # decisions: the label itself, except lane ids (the query index for a prediction)
        for name in ("points", "valid", "int", "dir", "occ", "plan", "target_point"):
            assert np.array_equal(getattr(got, name), getattr(label, name)), name
        assert np.array_equal(got.lane_id, np.where(label.valid, np.arange(len(label.valid)), -1))
        for name in ("score", "int_prob", "dir_prob", "occ_prob", "plan_prob"):  # valid lanes: as predicted
            assert np.array_equal(getattr(got, name)[label.valid], getattr(want, name)[label.valid]), name
        assert np.array_equal(got.signal_prob, want.signal_prob) and got.signal == label.signal
        assert f.ground_truth.equals(label)
        # the interpreter's output on the prediction, and on the labels (the same here)
        expect = interpret(label, f.ego_speed, dlf=True)
        for traj in (f.trajectory, f.ground_truth_trajectory):
            assert np.array_equal(traj.path, expect.path) and traj.stop == expect.stop
            assert traj.speed == expect.speed and traj.reason == expect.reason


def test_reader_names_the_bad_line(tmp_path, pred_export):
    lines = (pred_export / "frames.jsonl").read_text().splitlines()
    bad = tmp_path / "bad.jsonl"
    bad.write_text(lines[0] + "\n{not json\n")
    with pytest.raises(Exception, match=r"bad.jsonl: line 2: not valid JSON"):
        read_double_edges(bad)
    doc = json.loads(lines[0])
    doc["format_version"] = "2.0"
    bad.write_text(json.dumps(doc) + "\n")
    with pytest.raises(Exception, match=r"line 1: not a double-edge document \(double-edge JSON format_version '2.0'"):
        read_double_edges(bad)
    with pytest.raises(Exception, match="missing"):
        read_double_edges(tmp_path / "nothing.json")
