"""Arrow columns of the labels: exact round trips through Parquet, metadata."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from php_cli.label.columns import columns_to_batch, label_fields, label_from_row, labels_to_columns
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import LABEL_KEYS, DoubleEdgeLabel, label_scene, stack_labels, unstack_label


def random_label(rng: np.random.Generator, cfg: LabelConfig) -> DoubleEdgeLabel:
    nd, n = cfg.nd, cfg.np
    return DoubleEdgeLabel(
        points=rng.normal(0, 20, (nd, n, 2)).astype(np.float32),
        valid=rng.random(nd) < 0.5,
        lane_id=rng.integers(-1, 1 << 20, nd).astype(np.int32),
        int=rng.integers(0, 2, nd).astype(np.uint8),
        dir=rng.integers(0, 2, nd).astype(np.uint8),
        occ=rng.integers(0, 2, (nd, n)).astype(np.uint8),
        plan=rng.integers(0, 2, (nd, n)).astype(np.uint8),
        speed=float(np.float32(rng.uniform(0, 30))),
        signal=int(rng.integers(0, 4)),
        target_point=rng.normal(0, 50, 2).astype(np.float32),
    )


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), frames=st.integers(0, 4), nd=st.integers(1, 6), half=st.integers(2, 6))
def test_round_trip_is_exact(seed, frames, nd, half):
    cfg = LabelConfig(nd=nd, np=2 * half)
    rng = np.random.default_rng(seed)
    labels = [random_label(rng, cfg) for _ in range(frames)]
    batch = stack_labels(labels, cfg)
    table = pa.table(labels_to_columns(batch))
    back = columns_to_batch({name: table[name] for name in table.column_names}, cfg)
    for key in LABEL_KEYS:
        assert back[key].dtype == batch[key].dtype and np.array_equal(back[key], batch[key]), key
    for label, row in zip(labels, table.to_pylist(), strict=True):
        assert label_from_row(row, cfg).equals(label)
    for i, label in enumerate(labels):
        assert unstack_label(back, i).equals(label)


def test_parquet_round_trip_of_real_labels(sb, tmp_path):
    lanes = [
        sb.lane(1, sb.straight((-50, 0), (100, 0))),
        sb.lane(2, sb.straight((100, 3.5), (-50, 3.5)), junction=True),
    ]
    scenes = [
        sb.scene(
            lanes, boxes=[(15, 0, 0, 5, 2)], ego_lane=1, route=[1], plan_path=sb.straight((0, 0), (60, 0)), signal=3
        ),
        sb.scene(lanes, ego=(3, 0.5, 0.2), target=(30, -2)),
    ]
    cfg = LabelConfig()
    labels = [label_scene(s, cfg) for s in scenes]
    cols = labels_to_columns(stack_labels(labels, cfg))
    pq.write_table(pa.Table.from_pydict(cols, schema=pa.schema(label_fields(cfg))), tmp_path / "labels.parquet")
    table = pq.read_table(tmp_path / "labels.parquet")
    for label, row in zip(labels, table.to_pylist(), strict=True):
        assert label_from_row(row, cfg).equals(label)
    # Arrow scalars work as row values too.
    assert label_from_row({name: table[name][0] for name in table.column_names}, cfg).equals(labels[0])
    meta = table.schema.field("label.points").metadata
    assert json.loads(meta[b"shape"]) == [30, 20, 2] and meta[b"unit"] == b"m"
    assert b"left edge" in meta[b"description"]


def test_fields_describe_every_column():
    cfg = LabelConfig(nd=4, np=6)
    fields = {f.name: f for f in label_fields(cfg)}
    assert list(fields) == ["label." + k for k in LABEL_KEYS]
    assert fields["label.points"].type == pa.list_(pa.float32(), 48)
    assert fields["label.occ"].type == pa.list_(pa.uint8(), 24)
    assert fields["label.speed"].type == pa.float32() and fields["label.signal"].type == pa.int8()
    for f in fields.values():
        assert f.metadata[b"description"] and b"shape" in f.metadata


def test_row_of_the_wrong_size_is_a_clear_error():
    cfg = LabelConfig(nd=2, np=4)
    row = labels_to_columns(stack_labels([DoubleEdgeLabel.empty(cfg)], cfg))
    row = {k: v[0] for k, v in row.items()}
    with pytest.raises(ValueError, match=r"label\.points has 16 values, config expects shape \[3, 4, 2\]"):
        label_from_row(row, LabelConfig(nd=3, np=4))
