"""Arrow columns of the labelled dataset: one ``label.*`` column per double-edge field.

Every column holds one value per frame. Arrays are flattened row-major into
``fixed_size_list`` values; each field's metadata gives its ``shape`` (per frame, JSON),
``dtype``, ``unit`` and ``description``, so a reader needs nothing else to rebuild them.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import pyarrow as pa

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import LABEL_KEYS, DoubleEdgeLabel

PREFIX = "label."

# key: (numpy dtype, arrow type, shape in terms of nd / np, unit, description)
_SPEC: dict[str, tuple[str, pa.DataType, tuple[str, ...], str, str]] = {
    "points": (
        "float32",
        pa.float32(),
        ("nd", "np", "2"),
        "m",
        "double-edge points in the ego frame (x forward, y left); per double-edge, rows 0..np/2-1 are the "
        "left edge and rows np/2..np-1 the right edge, each in the lane's driving direction; points k and "
        "np/2+k are the ends of one cross-section of the lane",
    ),
    "valid": ("bool", pa.bool_(), ("nd",), "", "true for a real double-edge, false for padding (all zeros)"),
    "lane_id": ("int32", pa.int32(), ("nd",), "", "the town's stable lane id, -1 for padding"),
    "int": ("uint8", pa.uint8(), ("nd",), "", "lane level: 1 if the lane lies in a junction"),
    "dir": (
        "uint8",
        pa.uint8(),
        ("nd",),
        "",
        "lane level: 1 if the lane's heading is within 90 degrees of the ego's, at its point nearest the ego",
    ),
    "occ": (
        "uint8",
        pa.uint8(),
        ("nd", "np"),
        "",
        "point level: 1 = free, 0 = a traffic participant covers the lane's cross-section at that point",
    ),
    "plan": (
        "uint8",
        pa.uint8(),
        ("nd", "np"),
        "",
        "point level: 1 if the cross-section is on a route lane and meets the expert's next plan_distance metres",
    ),
    "speed": ("float32", pa.float32(), (), "m/s", "speed limit of the planned lane at the ego"),
    "signal": ("int8", pa.int8(), (), "", "light governing the route ahead: 0 none, 1 green, 2 yellow, 3 red"),
    "target_point": ("float32", pa.float32(), ("2",), "m", "next sparse route waypoint in the ego frame"),
}


def _shape(key: str, nd: int, n_points: int) -> tuple[int, ...]:
    dims = {"nd": nd, "np": n_points}
    return tuple(dims[d] if d in dims else int(d) for d in _SPEC[key][2])


def label_fields(cfg: LabelConfig) -> list[pa.Field]:
    """The ``label.*`` fields for labels made with ``cfg``, with shape/unit/meaning metadata."""
    out = []
    for key in LABEL_KEYS:
        dtype, arrow, _, unit, description = _SPEC[key]
        shape = _shape(key, cfg.nd, cfg.np)
        size = int(np.prod(shape)) if shape else 0
        meta = {"shape": json.dumps(list(shape)), "dtype": dtype, "unit": unit, "description": description}
        out.append(pa.field(PREFIX + key, pa.list_(arrow, size) if shape else arrow, nullable=False, metadata=meta))
    return out


def label_schema(cfg: LabelConfig) -> pa.Schema:
    return pa.schema(label_fields(cfg))


def labels_to_columns(batch: Mapping[str, np.ndarray]) -> dict[str, pa.Array]:
    """Stacked labels (:func:`~php_cli.label.double_edge.label_batch`) to Arrow arrays named ``label.<key>``."""
    nd, n_points = batch["occ"].shape[1:]
    cfg = LabelConfig(nd=int(nd), np=int(n_points))
    out: dict[str, pa.Array] = {}
    for field in label_fields(cfg):
        key = field.name[len(PREFIX) :]
        values = np.ascontiguousarray(batch[key], dtype=_SPEC[key][0])
        if pa.types.is_fixed_size_list(field.type):
            flat = pa.array(values.reshape(-1), type=field.type.value_type)
            out[field.name] = pa.FixedSizeListArray.from_arrays(flat, field.type.list_size)
        else:
            out[field.name] = pa.array(values, type=field.type)
    return out


def columns_to_batch(columns: Mapping[str, pa.Array | pa.ChunkedArray], cfg: LabelConfig) -> dict[str, np.ndarray]:
    """Arrow ``label.*`` columns back to stacked arrays, frames first (inverse of :func:`labels_to_columns`)."""
    out = {}
    for key in LABEL_KEYS:
        col = columns[PREFIX + key]
        if isinstance(col, pa.ChunkedArray):
            col = col.combine_chunks()
        shape = _shape(key, cfg.nd, cfg.np)
        flat = col.flatten() if shape else col
        values = flat.to_numpy(zero_copy_only=False).astype(_SPEC[key][0], copy=False)
        out[key] = values.reshape((len(col), *shape))
    return out


def label_from_row(row: Mapping[str, Any], cfg: LabelConfig) -> DoubleEdgeLabel:
    """One frame's label from a row: ``label.*`` values as Python lists (``Table.to_pylist``),
    numpy arrays or Arrow scalars.

    :raises ValueError: a value whose size does not match ``cfg``
    """
    kw: dict[str, Any] = {}
    for key in LABEL_KEYS:
        value = row[PREFIX + key]
        if isinstance(value, pa.Scalar):
            value = value.as_py()
        shape = _shape(key, cfg.nd, cfg.np)
        arr = np.asarray(value, dtype=_SPEC[key][0])
        if arr.size != int(np.prod(shape)):
            raise ValueError(f"column {PREFIX + key} has {arr.size} values, config expects shape {list(shape)}")
        kw[key] = arr.reshape(shape)
    kw["speed"] = float(kw["speed"])
    kw["signal"] = int(kw["signal"])
    return DoubleEdgeLabel(**kw)
