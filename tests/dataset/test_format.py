"""Format: errors, version checks, features."""

from __future__ import annotations

import json

import pyarrow as pa
import pytest

from php_cli.dataset import format as fmt
from php_cli.dataset.format import DatasetError, check_version, feature_of, read_info, type_to_str


def _write_info(root, **info):
    (root / "meta").mkdir(parents=True)
    base = {"format_version": fmt.FORMAT_VERSION, "kind": "raw", "features": {}, "counts": {}}
    (root / "meta" / "info.json").write_text(json.dumps({**base, **info}))


def test_dataset_error_is_one_line_with_path(tmp_path):
    e = DatasetError(tmp_path / "x.parquet", "bad\nthing")
    assert str(e) == f"{tmp_path / 'x.parquet'}: bad thing"
    assert e.path == tmp_path / "x.parquet"


def test_read_info_missing_folder(tmp_path):
    with pytest.raises(DatasetError, match="no such folder") as e:
        read_info(tmp_path / "nope")
    assert str(e.value).startswith(str(tmp_path / "nope"))


def test_read_info_not_a_dataset(tmp_path):
    with pytest.raises(DatasetError, match=r"not a dataset \(no meta/info.json\)") as e:
        read_info(tmp_path)
    assert str(e.value) == f"{tmp_path}: not a dataset (no meta/info.json)"


def test_read_info_file_is_not_a_folder(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(DatasetError, match="not a folder"):
        read_info(tmp_path / "f")


def test_read_info_bad_json(tmp_path):
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "info.json").write_text("{")
    with pytest.raises(DatasetError, match="unreadable JSON"):
        read_info(tmp_path)


def test_read_info_other_major_is_an_error(tmp_path):
    _write_info(tmp_path, format_version="2.0")
    with pytest.raises(DatasetError, match="format version 2.0 is not readable") as e:
        read_info(tmp_path)
    assert e.value.path == tmp_path / "meta" / "info.json"


def test_read_info_bad_version_string(tmp_path):
    _write_info(tmp_path, format_version="v1")
    with pytest.raises(DatasetError, match="not 'major.minor'"):
        read_info(tmp_path)


def test_older_minor_warns(tmp_path, monkeypatch):
    _write_info(tmp_path, format_version="1.0")
    monkeypatch.setattr(fmt, "FORMAT_VERSION", "1.2")
    with pytest.warns(UserWarning, match="older format version 1.0"):
        assert read_info(tmp_path)["kind"] == "raw"


def test_newer_minor_warns(tmp_path):
    with pytest.warns(UserWarning, match="newer format version 1.7"):
        check_version("1.7", tmp_path)


def test_same_version_is_silent(tmp_path, recwarn):
    check_version(fmt.FORMAT_VERSION, tmp_path)
    assert not recwarn.list


def test_read_info_missing_key(tmp_path):
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "info.json").write_text(json.dumps({"format_version": "1.0", "kind": "raw"}))
    with pytest.raises(DatasetError, match="missing key 'features'"):
        read_info(tmp_path)


def test_features_dtype_shape_description_unit():
    f = pa.field("p", pa.list_(pa.list_(pa.float32(), 2)), metadata={"description": "points", "unit": "m"})
    assert feature_of(f) == {
        "dtype": "float32",
        "shape": [None, 2],
        "arrow_type": "list<fixed_size_list<float32, 2>>",
        "description": "points",
        "unit": "m",
    }
    assert feature_of(pa.field("b", pa.binary())) == {
        "dtype": "binary",
        "shape": [],
        "arrow_type": "binary",
        "description": "",
    }
    assert feature_of(pa.field("c", pa.list_(pa.list_(pa.int8(), 4), 3)))["shape"] == [3, 4]


def test_type_to_str_ignores_list_item_names():
    a = pa.list_(pa.field("item", pa.int32()))
    b = pa.list_(pa.field("element", pa.int32()))
    assert type_to_str(a) == type_to_str(b) == "list<int32>"
    assert type_to_str(pa.struct([("x", pa.float64()), ("ok", pa.bool_())])) == "struct<x: float64, ok: bool>"


def test_schema_difference():
    a = fmt.features_from_schema(pa.schema([("x", pa.int32()), ("y", pa.float32())]))
    assert fmt.schema_difference(a, a) is None
    b = fmt.features_from_schema(pa.schema([("x", pa.int64()), ("y", pa.float32())]))
    assert fmt.schema_difference(b, a) == "column 'x' is int64, expected int32"
    c = fmt.features_from_schema(pa.schema([("y", pa.float32()), ("x", pa.int32())]))
    assert fmt.schema_difference(c, a) == "columns are in another order"
    assert fmt.schema_difference(fmt.features_from_schema(pa.schema([("x", pa.int32())])), a) == "missing column 'y'"


def test_atomic_file_replaces_the_whole_file_or_leaves_the_old_one(tmp_path):
    import os

    from php_cli.dataset.format import atomic_file, atomic_write_json

    path = tmp_path / "x.bin"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_file(path) as f:
            f.write(b"half")
            raise RuntimeError("killed")
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["x.bin"]
    old = os.umask(0o027)
    try:
        atomic_write_json(tmp_path / "y.json", {"a": (1, 2)})
    finally:
        os.umask(old)
    assert (tmp_path / "y.json").read_text() == '{\n  "a": [\n    1,\n    2\n  ]\n}\n'
    assert (tmp_path / "y.json").stat().st_mode & 0o777 == 0o640  # the user's umask
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "z.json", {"a": float("nan")})  # not JSON
    assert not (tmp_path / "z.json").exists()
