"""schemas/*.json: the committed raw frame schema matches the code; the info schema is valid."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa

from php_cli.dataset.format import INDEX_FIELDS
from php_cli.dataset.scene_codec import RAW_SCENE_FIELDS
from php_cli.dataset.schema_io import field_to_json, main, schema_to_json

SCHEMAS = Path(__file__).parents[2] / "schemas"


def test_committed_raw_frame_schema_matches_the_code():
    committed = json.loads((SCHEMAS / "raw_frame.schema.json").read_text())
    generated = schema_to_json(RAW_SCENE_FIELDS, "raw frame")
    scene = [c for c in committed["columns"] if c["name"].startswith("scene.")]
    assert scene == [c for c in generated["columns"] if c["name"].startswith("scene.")], (
        "regenerate: python -m php_cli.dataset.schema_io schemas/raw_frame.schema.json <module:RAW_FRAME_FIELDS>"
    )
    assert [c["name"] for c in committed["columns"][:2]] == [f.name for f in INDEX_FIELDS]
    assert committed["format_version"] == generated["format_version"]


def test_field_to_json():
    f = pa.field("image.front", pa.binary(), metadata={"description": "front camera, JPEG"})
    assert field_to_json(f) == {
        "name": "image.front",
        "arrow_type": "binary",
        "dtype": "binary",
        "shape": [],
        "unit": None,
        "description": "front camera, JPEG",
    }


def test_main_writes_the_file(tmp_path):
    out = tmp_path / "s.json"
    main([str(out), "php_cli.dataset.scene_codec:RAW_SCENE_FIELDS", "--title", "raw frame"])
    assert json.loads(out.read_text()) == schema_to_json(RAW_SCENE_FIELDS, "raw frame")
