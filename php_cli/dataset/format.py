"""The on-disk dataset format: version, paths, features, errors and atomic file writes.

A dataset is a folder shared by the raw dataset (``php gen-data``) and the labelled one
(``php label``)::

    meta/info.json                   written last: a dataset without it is unfinished
    meta/episodes.parquet            one row per episode: episode_index, key columns,
                                     shard, row_start, row_stop, frames
    data/shard-NNNNN.parquet         frames; every row has episode_index and frame_index;
                                     a shard holds whole episodes only
    data/_shard-NNNNN.episodes.json  sidecar, written after its shard: the episodes it
                                     holds, their row ranges, the shard's size and sha256

``format_version`` is ``"major.minor"``. A reader refuses another major version and
warns on another minor one (LeRobot's rule). Features are described per column by
``dtype`` (innermost value type), ``shape`` (``None`` for a ragged axis), ``arrow_type``
(field names of list items left out, so files written by any Arrow version compare
equal), ``description`` and ``unit`` (from the field metadata keys ``description`` and
``unit``).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import pyarrow as pa

FORMAT_VERSION = "1.0"
KINDS = ("raw", "labelled")

INFO_PATH = "meta/info.json"
EPISODES_PATH = "meta/episodes.parquet"
DATA_DIR = "data"
SHARD_TEMPLATE = "data/shard-{shard:05d}.parquet"
SIDECAR_TEMPLATE = "data/_shard-{shard:05d}.episodes.json"  # "_": pyarrow.dataset skips it
SHARD_NAME_RE = re.compile(r"^shard-(\d{5,})\.parquet$")
SIDECAR_NAME_RE = re.compile(r"^_shard-(\d{5,})\.episodes\.json$")
TEMP_NAME_RE = re.compile(r"^\..*\.tmp-[^/]*$")  # what temp_name() makes
PATH_TEMPLATES = {"info": INFO_PATH, "episodes": EPISODES_PATH, "data": SHARD_TEMPLATE, "sidecar": SIDECAR_TEMPLATE}

# Columns every frame row carries; the writer adds them when a table lacks them.
INDEX_FIELDS = [
    pa.field("episode_index", pa.int64(), nullable=False, metadata={"description": "episode of this frame"}),
    pa.field(
        "frame_index", pa.int64(), nullable=False, metadata={"description": "frame number within its episode, from 0"}
    ),
]
# Columns of meta/episodes.parquet besides the caller's key columns.
EPISODE_META_COLUMNS = ("episode_index", "shard", "row_start", "row_stop", "frames")


class DatasetError(Exception):
    """A dataset on disk is missing, unreadable or inconsistent; ``str`` is ``"<path>: <problem>"``."""

    def __init__(self, path: str | os.PathLike, message: str) -> None:
        self.path = Path(path)
        self.message = " ".join(str(message).split())  # always one line
        super().__init__(f"{self.path}: {self.message}")


def shard_path(root: Path, shard: int) -> Path:
    return Path(root) / SHARD_TEMPLATE.format(shard=shard)


def sidecar_path(root: Path, shard: int) -> Path:
    return Path(root) / SIDECAR_TEMPLATE.format(shard=shard)


def parse_version(version: Any, path: str | os.PathLike) -> tuple[int, int]:
    """``"1.0"`` -> ``(1, 0)``; anything else is a DatasetError about ``path``."""
    parts = str(version).split(".") if isinstance(version, str) else []
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise DatasetError(path, f"format_version {version!r} is not 'major.minor'")
    return int(parts[0]), int(parts[1])


def check_version(version: Any, path: str | os.PathLike) -> None:
    """Another major version than ours is an error; another minor one a warning."""
    major, minor = parse_version(version, path)
    ours_major, ours_minor = parse_version(FORMAT_VERSION, path)
    if major != ours_major:
        raise DatasetError(
            path, f"format version {version} is not readable by this php (format {FORMAT_VERSION}, major {ours_major})"
        )
    if minor < ours_minor:
        warnings.warn(f"{path}: older format version {version} (this php writes {FORMAT_VERSION})", stacklevel=3)
    elif minor > ours_minor:
        warnings.warn(
            f"{path}: newer format version {version} (this php writes {FORMAT_VERSION}); unknown fields are ignored",
            stacklevel=3,
        )


def read_info(root: str | os.PathLike) -> dict[str, Any]:
    """``meta/info.json`` of the dataset at ``root``, after the version check."""
    root = Path(root)
    if not root.exists():
        raise DatasetError(root, "no such folder")
    if not root.is_dir():
        raise DatasetError(root, "not a folder")
    path = root / INFO_PATH
    if not path.is_file():
        raise DatasetError(root, f"not a dataset (no {INFO_PATH})")
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(path, f"unreadable JSON ({e})") from e
    if not isinstance(info, dict):
        raise DatasetError(path, "not a JSON object")
    check_version(info.get("format_version"), path)
    for key in ("kind", "features", "counts"):
        if key not in info:
            raise DatasetError(path, f"missing key {key!r}")
    return info


def type_to_str(t: pa.DataType) -> str:
    """Arrow type as text, without list item names: ``list<fixed_size_list<float32, 2>>``."""
    if pa.types.is_fixed_size_list(t):
        return f"fixed_size_list<{type_to_str(t.value_type)}, {t.list_size}>"
    if pa.types.is_large_list(t):
        return f"large_list<{type_to_str(t.value_type)}>"
    if pa.types.is_list(t):
        return f"list<{type_to_str(t.value_type)}>"
    if pa.types.is_struct(t):
        return "struct<" + ", ".join(f"{f.name}: {type_to_str(f.type)}" for f in t) + ">"
    if pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_boolean(t):
        return np.dtype(t.to_pandas_dtype()).name
    return str(t)


def _dtype_shape(t: pa.DataType) -> tuple[str, list[int | None]]:
    if pa.types.is_fixed_size_list(t):
        dtype, shape = _dtype_shape(t.value_type)
        return dtype, [t.list_size, *shape]
    if pa.types.is_list(t) or pa.types.is_large_list(t):
        dtype, shape = _dtype_shape(t.value_type)
        return dtype, [None, *shape]
    return type_to_str(t), []


def _meta(field: pa.Field, key: bytes) -> str | None:
    value = (field.metadata or {}).get(key)
    return value.decode() if value is not None else None


def feature_of(field: pa.Field) -> dict[str, Any]:
    """The ``features`` entry of one column."""
    dtype, shape = _dtype_shape(field.type)
    feature: dict[str, Any] = {"dtype": dtype, "shape": shape, "arrow_type": type_to_str(field.type)}
    feature["description"] = _meta(field, b"description") or ""
    unit = _meta(field, b"unit")
    if unit is not None:
        feature["unit"] = unit
    return feature


def features_from_schema(schema: pa.Schema) -> dict[str, dict[str, Any]]:
    return {f.name: feature_of(f) for f in schema}


def schema_difference(features: dict[str, dict], expected: dict[str, dict]) -> str | None:
    """First difference between two ``features`` maps (names, order, types), or None."""
    names, expected_names = list(features), list(expected)
    missing = [n for n in expected_names if n not in features]
    if missing:
        return f"missing column {missing[0]!r}"
    extra = [n for n in names if n not in expected]
    if extra:
        return f"unexpected column {extra[0]!r}"
    for name in expected_names:
        got, want = features[name].get("arrow_type"), expected[name].get("arrow_type")
        if got != want:
            return f"column {name!r} is {got}, expected {want}"
    if names != expected_names:
        return "columns are in another order"
    return None


def to_jsonable(obj: Any) -> Any:
    """numpy scalars and arrays, Paths and tuples to plain JSON values (for caller dicts)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def temp_name(path: Path) -> Path:
    """A hidden temporary name beside ``path`` that no reader mistakes for the real file."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def staging_path(root: str | os.PathLike) -> Path:
    """The hidden sibling ``.<name>.partial`` a dataset is built in before it is swapped in at ``root``."""
    root = Path(root)
    return root.with_name(f".{root.name}.partial")


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """A binary file to write ``path`` through: the temporary name :func:`temp_name` beside it
    (made with ``open()``, so the user's umask sets its mode), synced and renamed over ``path`` when
    the block ends; removed when the block raises, so ``path`` is the old file or the whole new one."""
    path = Path(path)
    tmp = temp_name(path)
    try:
        with open(tmp, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary name and ``os.replace`` (:func:`atomic_file`)."""
    with atomic_file(path) as f:
        f.write(data)


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """``obj`` (numpy values, paths and tuples allowed: :func:`to_jsonable`) as indented JSON at
    ``path``, atomically; NaN and infinity are refused (they are not JSON)."""
    atomic_write_bytes(path, (json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n").encode())
