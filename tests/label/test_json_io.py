"""Double-edge JSON: valid against schemas/double_edge.schema.json, exact round trip."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import label_scene
from php_cli.label.json_io import label_from_json, label_to_json

jsonschema = pytest.importorskip("jsonschema")
SCHEMA = json.loads((Path(__file__).parents[2] / "schemas" / "double_edge.schema.json").read_text())
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)
META = {"episode_index": 3, "frame_index": 41, "town": "town01", "seed": 7, "timestamp": 20.5, "source": "ground_truth"}


@pytest.fixture
def label(sb):
    lanes = [
        sb.lane(1, sb.straight((-50, 0), (18, 0))),
        sb.lane(2, sb.arc((18, 10), 10.0, -np.pi / 2, 0.0), junction=True),
        sb.lane(3, sb.straight((60, 3.5), (-50, 3.5))),
    ]
    sc = sb.scene(
        lanes,
        boxes=[(10, 0, 0, 4, 2)],
        ego_lane=1,
        route=[1, 2],
        plan_path=sb.straight((0, 0), (18, 0)),
        signal=2,
        target=(25.0, 8.0),
    )
    return label_scene(sc, LabelConfig())


def test_schema_is_valid_draft_2020_12():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


def test_ground_truth_document_is_valid_and_round_trips(label):
    cfg = LabelConfig()
    doc = json.loads(json.dumps(label_to_json(label, cfg, META)))  # plain JSON types only
    VALIDATOR.validate(doc)
    assert doc["signal"] == "yellow" and doc["frame"] == META and doc["config"] == cfg.to_dict()
    assert [de["lane_id"] for de in doc["double_edges"]] == label.lane_id[label.valid].tolist()
    assert all(len(de["left_edge"]) == len(de["right_edge"]) == 10 for de in doc["double_edges"])
    assert "score" not in doc["double_edges"][0]
    back, back_cfg = label_from_json(doc)
    assert back_cfg == cfg and back.equals(label)


def test_prediction_with_scores_is_valid(label):
    scores = np.linspace(0.0, 1.0, 30, dtype=np.float32)
    doc = label_to_json(label, LabelConfig(), {"episode_index": 0, "frame_index": 0, "source": "prediction"}, scores)
    VALIDATOR.validate(doc)
    assert [de["score"] for de in doc["double_edges"]] == scores[: label.num_valid].tolist()


@pytest.mark.parametrize(
    "break_it",
    [
        lambda d: d.pop("speed"),
        lambda d: d.update(signal="blue"),
        lambda d: d.update(format_version="2.0"),
        lambda d: d["double_edges"][0]["left_edge"][0].update(occ=2),
        lambda d: d["double_edges"][0].pop("right_edge"),
        lambda d: d["double_edges"][0].update(extra=1),
        lambda d: d["config"].update(np=7),
        lambda d: d["frame"].pop("frame_index"),
        lambda d: d["double_edges"][0].update(score=1.5),
    ],
)
def test_schema_rejects_broken_documents(label, break_it):
    doc = copy.deepcopy(label_to_json(label, LabelConfig(), META))
    break_it(doc)
    assert not VALIDATOR.is_valid(doc)


def test_other_major_version_is_refused(label):
    doc = label_to_json(label, LabelConfig(), META)
    doc["format_version"] = "2.0"
    with pytest.raises(ValueError, match="format_version '2.0' is not readable"):
        label_from_json(doc)


def test_labelled_frame_schema_matches_the_columns(label):
    import pyarrow as pa

    from php_cli.label.columns import label_fields, labels_to_columns
    from php_cli.label.double_edge import stack_labels

    schema = json.loads((Path(__file__).parents[2] / "schemas" / "labelled_frame.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    cfg = LabelConfig()
    fields = label_fields(cfg)
    assert schema["required"] == [f.name for f in fields]
    dims = {"nd": cfg.nd, "np": cfg.np}
    for f in fields:
        prop = schema["properties"][f.name]
        assert [dims.get(d, d) for d in prop["x-shape"]] == json.loads(f.metadata[b"shape"]), f.name
        assert prop["x-dtype"] == f.metadata[b"dtype"].decode() and prop["x-unit"] == f.metadata[b"unit"].decode()
    rows = pa.table(labels_to_columns(stack_labels([label], cfg))).to_pylist()
    jsonschema.Draft202012Validator(schema).validate(rows[0])
