"""The dataset writer: whole episodes into size-bounded shards, atomic, resumable.

Typical use (one writer per dataset folder; worker processes hand their episodes to it)::

    w = DatasetWriter("raw", "raw", schema, {"fps": 2, "cameras": cams, "config": cfg},
                      key_fields=("town", "seed"), resume=True)
    for i, (town, seed) in enumerate(plan):
        key = {"episode_index": i, "town": town, "seed": seed}
        if not w.is_done(key):
            w.write_episode({**key, "weather": weather, "route_length": 812.5}, table)
    w.finalize()

**Episode index.** The caller assigns it: every key carries ``episode_index`` (an int
>= 0, unique in the dataset), normally the episode's position in a deterministic work
plan, so a resumed run, an uninterrupted run and a run split over machines number
episodes alike, and a labelled dataset keeps the indexes of its raw dataset. Indexes
need not be contiguous (one machine's part of a split plan); ``merge`` renumbers
``0..N-1``. ``meta/episodes.parquet`` lists episodes sorted by ``episode_index``.
``key_fields`` (default ``("town", "seed")``) name the key entries that identify an
episode; other key entries (weather, route_length, ...) are extra columns of
``meta/episodes.parquet``.

**Atomicity.** Frames go to a hidden temporary file ``data/.shard-NNNNN.parquet.tmp-PID``;
once it reaches ``max_shard_bytes`` (so a shard exceeds the bound by at most one
episode) it is closed, fsynced and renamed to ``data/shard-NNNNN.parquet``, and then its
sidecar ``data/_shard-NNNNN.episodes.json`` is written (atomically). Only a shard with a
sidecar is finished. ``finalize`` writes ``meta/episodes.parquet`` and then
``meta/info.json`` last: a folder without ``meta/info.json`` is not a dataset yet.

**Resume** (``resume=True``) keeps the finished shards whose file exists, reads as
Parquet and has the size its sidecar records; it deletes temporary files, shards without
a sidecar and sidecars without a shard. ``done_keys()`` lists the episodes kept; the
caller writes the others again.

**Staging** (``overwrite=True`` or ``atomic=True``): the whole dataset is built in the
hidden sibling ``format.staging_path(root)`` (``.<name>.partial``) and ``finalize``
renames it to ``root``, swapping out what was there only then, so until then the old
content stays untouched and a reader never sees half a dataset. This is the one
staging mechanism of every dataset write (``php gen-data --overwrite``, ``php label``,
``php merge``). A new run removes a staging folder left by an earlier one;
``atomic=True, resume=True`` continues it instead (its finished shards are kept, as
above), and ``abort(keep_staging=True)`` leaves it for that.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import uuid
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from php_cli import __version__
from php_cli.dataset.format import (
    DATA_DIR,
    EPISODE_META_COLUMNS,
    EPISODES_PATH,
    FORMAT_VERSION,
    INDEX_FIELDS,
    INFO_PATH,
    KINDS,
    PATH_TEMPLATES,
    SHARD_NAME_RE,
    SIDECAR_NAME_RE,
    TEMP_NAME_RE,
    DatasetError,
    atomic_write_json,
    features_from_schema,
    file_sha256,
    fsync_dir,
    fsync_file,
    read_info,
    schema_difference,
    shard_path,
    sidecar_path,
    staging_path,
    temp_name,
    to_jsonable,
    type_to_str,
)

MAX_SHARD_BYTES = 64 * 2**20
ROW_GROUP_BYTES = 8 * 2**20  # row groups this size (in memory) keep single-frame reads cheap
COMPRESSION = "zstd"


# info.json entries the writer owns; the caller's info cannot set them.
OWNED_INFO_KEYS = (
    "format_version",
    "kind",
    "key_fields",
    "features",
    "counts",
    "path_templates",
    "created_by",
    "created",
)
# info.json entries unioned with the values of these key entries.
_KEY_LISTS = {"towns": "town", "weathers": "weather", "seeds": "seed"}

Key = dict[str, Any]


@dataclass
class EpisodeRecord:
    key: Key  # the caller's key, episode_index included
    shard: int
    row_start: int
    row_stop: int

    @property
    def episode_index(self) -> int:
        return self.key["episode_index"]


@dataclass
class _OpenShard:
    number: int
    tmp: Path
    writer: pq.ParquetWriter
    episodes: list[EpisodeRecord] = field(default_factory=list)
    rows: int = 0


def full_schema(schema: pa.Schema) -> pa.Schema:
    """``episode_index`` and ``frame_index`` first, then the caller's columns (field metadata kept)."""
    names = schema.names
    if len(set(names)) != len(names):
        raise ValueError(f"schema has duplicate column names: {names}")
    index = []
    for base in INDEX_FIELDS:
        if base.name in names:
            f = schema.field(base.name)
            if f.type != pa.int64():
                raise ValueError(f"column {base.name!r} must be int64, not {f.type}")
            index.append(f.with_nullable(False))
        else:
            index.append(base)
    rest = [f for f in schema if f.name not in ("episode_index", "frame_index")]
    return pa.schema(index + rest)


def sort_token(value: Any) -> tuple[str, Any]:
    """Sorts values of mixed types (by type name first) and None."""
    return (type(value).__name__, 0 if value is None else value)


def _python_scalar(value: Any, what: str) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if value is not None and not isinstance(value, str | int | float | bool):
        raise ValueError(f"{what} must be a str, int, float, bool or None, not {type(value).__name__}")
    return value


class DatasetWriter:
    """Writes one dataset folder; see the module docstring for the guarantees."""

    def __init__(
        self,
        root: str | os.PathLike,
        kind: str,
        schema: pa.Schema,
        info: dict[str, Any] | None = None,
        *,
        key_fields: Sequence[str] = ("town", "seed"),
        max_shard_bytes: int = MAX_SHARD_BYTES,
        overwrite: bool = False,
        resume: bool = False,
        atomic: bool = False,
        dictionary: bool = True,
    ) -> None:
        """
        :param root: the dataset folder
        :param kind: ``"raw"`` or ``"labelled"``
        :param schema: the frame columns (``episode_index``/``frame_index`` are added when absent)
        :param info: caller entries of ``meta/info.json``: fps, cameras, config, towns, ...
        :param key_fields: key entries that identify an episode
        :param max_shard_bytes: a shard is closed once its file reaches this size [bytes]
        :param overwrite: replace a non-empty ``root`` (at finalize; built in the staging sibling)
        :param resume: keep the finished shards already in ``root`` (with ``atomic``: in the staging sibling)
        :param atomic: build in the staging sibling even when ``root`` is empty
        :param dictionary: let Parquet dictionary-encode columns (False for data with few repeats, such as
            labels: writing is then about twice as fast and the files smaller)
        """
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, not {kind!r}")
        if not key_fields or "episode_index" in key_fields:
            raise ValueError("key_fields must name at least one key entry other than episode_index")
        if max_shard_bytes <= 0:
            raise ValueError("max_shard_bytes must be positive")
        self.root = Path(root)
        self.kind = kind
        self.schema = full_schema(schema)
        self.info = to_jsonable(dict(info or {}))
        self.key_fields = tuple(key_fields)
        self.max_shard_bytes = int(max_shard_bytes)
        self.dictionary = bool(dictionary)
        self._finished: dict[int, list[EpisodeRecord]] = {}
        self._ids: dict[tuple, int] = {}  # identity -> episode_index, every episode written or kept
        self._indexes: set[int] = set()
        self._done: set[tuple] = set()  # identities in finished shards
        self._open: _OpenShard | None = None
        self._next_shard = 0
        self._closed = False
        self._overwrite = overwrite

        if overwrite and resume:
            raise DatasetError(self.root, "overwrite and resume exclude each other")
        if self.root.exists() and not self.root.is_dir():
            raise DatasetError(self.root, "exists and is not a folder")
        non_empty = self.root.is_dir() and any(self.root.iterdir())
        staged = overwrite or atomic
        if non_empty and not (overwrite or (resume and not staged)):
            raise DatasetError(
                self.root, "folder is not empty (use --overwrite to replace it or --resume to continue it)"
            )
        self.work = staging_path(self.root) if staged else self.root
        if staged and not resume and self.work.exists():
            shutil.rmtree(self.work)  # a run abandoned earlier and not resumed
        had_work = self.work.is_dir() and any(self.work.iterdir())
        (self.work / DATA_DIR).mkdir(parents=True, exist_ok=True)
        (self.work / "meta").mkdir(parents=True, exist_ok=True)
        if resume and had_work:
            self._recover()

    # -- identity ------------------------------------------------------------------

    def identity(self, key: Key) -> tuple:
        """The canonical tuple of a key: its ``key_fields`` values, in order."""
        missing = [f for f in self.key_fields if f not in key]
        if missing:
            raise ValueError(f"episode key {key!r} lacks {missing}")
        return tuple(_python_scalar(key[f], f"key entry {f!r}") for f in self.key_fields)

    def done_keys(self) -> list[Key]:
        """Keys of the episodes in finished shards (kept by resume or written by this writer)."""
        records = [r for recs in self._finished.values() for r in recs]
        return [dict(r.key) for r in sorted(records, key=lambda r: r.episode_index)]

    def is_done(self, key: Key) -> bool:
        """Whether the episode with this identity is in a finished shard."""
        return self.identity(key) in self._done

    # -- writing ---------------------------------------------------------------------

    def write_episode(self, key: Key, table: pa.Table) -> None:
        """Append a whole episode: all its frames in order; ``key`` carries ``episode_index``."""
        if self._closed:
            raise RuntimeError("the writer is finalized or aborted")
        key = self._normalise_key(key)
        ident, index = self.identity(key), key["episode_index"]
        if ident in self._ids:
            raise ValueError(f"episode {dict(zip(self.key_fields, ident, strict=True))} is written twice")
        if index in self._indexes:
            raise ValueError(f"episode_index {index} is already used")
        table = self._conform(table, index)
        if self._open is None:
            self._open_shard()
        shard = self._open
        n = table.num_rows
        rows_per_group = max(1, min(n, int(n * ROW_GROUP_BYTES / max(table.nbytes, 1))))
        shard.writer.write_table(table, row_group_size=rows_per_group)
        shard.episodes.append(EpisodeRecord(key, shard.number, shard.rows, shard.rows + n))
        shard.rows += n
        self._ids[ident] = index
        self._indexes.add(index)
        if os.path.getsize(shard.tmp) >= self.max_shard_bytes:
            self._close_shard()

    def _normalise_key(self, key: Key) -> Key:
        if "episode_index" not in key:
            raise ValueError(f"episode key {key!r} lacks 'episode_index'")
        clash = [k for k in key if k in EPISODE_META_COLUMNS and k != "episode_index"]
        if clash:
            raise ValueError(f"episode key entries {clash} are reserved")
        out = {str(k): _python_scalar(v, f"key entry {k!r}") for k, v in key.items()}
        index = out["episode_index"]
        if not isinstance(index, int) or isinstance(index, bool) or index < 0:
            raise ValueError(f"episode_index must be an int >= 0, not {index!r}")
        return out

    def _conform(self, table: pa.Table, index: int) -> pa.Table:
        n = table.num_rows
        if n == 0:
            raise ValueError(f"episode {index} has no frames")
        extra = [c for c in table.column_names if c not in self.schema.names]
        if extra:
            raise ValueError(f"episode {index}: columns {extra} are not in the schema")
        columns = []
        for f in self.schema:
            if f.name not in table.column_names:
                if f.name == "episode_index":
                    columns.append(pa.array(np.full(n, index, np.int64)))
                    continue
                if f.name == "frame_index":
                    columns.append(pa.array(np.arange(n, dtype=np.int64)))
                    continue
                raise ValueError(f"episode {index}: column {f.name!r} is missing")
            col = table.column(f.name)
            if not col.type.equals(f.type):
                if type_to_str(col.type) != type_to_str(f.type):
                    raise ValueError(f"episode {index}: column {f.name!r} is {col.type}, the schema says {f.type}")
                col = col.cast(f.type)
            if f.name == "episode_index" and not np.all(col.to_numpy() == index):
                raise ValueError(f"episode {index}: its episode_index column disagrees with its key")
            if f.name == "frame_index" and not np.array_equal(col.to_numpy(), np.arange(n)):
                raise ValueError(f"episode {index}: frame_index must run 0..{n - 1} in order")
            columns.append(col)
        return pa.Table.from_arrays(columns, schema=self.schema)

    def _open_shard(self) -> None:
        number = self._next_shard
        self._next_shard += 1
        tmp = temp_name(shard_path(self.work, number))
        writer = pq.ParquetWriter(
            tmp, self.schema, compression=COMPRESSION, write_page_checksum=True, use_dictionary=self.dictionary
        )
        self._open = _OpenShard(number, tmp, writer)

    def _close_shard(self) -> None:
        shard, self._open = self._open, None
        shard.writer.close()
        fsync_file(shard.tmp)
        final = shard_path(self.work, shard.number)
        os.replace(shard.tmp, final)
        fsync_dir(final.parent)
        sidecar = {
            "shard": shard.number,
            "rows": shard.rows,
            "bytes": final.stat().st_size,
            "sha256": file_sha256(final),
            "key_fields": list(self.key_fields),
            "episodes": [{"key": r.key, "row_start": r.row_start, "row_stop": r.row_stop} for r in shard.episodes],
        }
        atomic_write_json(sidecar_path(self.work, shard.number), sidecar)
        self._finished[shard.number] = shard.episodes
        self._done |= {self.identity(r.key) for r in shard.episodes}

    # -- resume --------------------------------------------------------------------

    def _recover(self) -> None:
        if (self.work / INFO_PATH).exists():
            old = read_info(self.work)
            if old.get("kind") != self.kind:
                raise DatasetError(self.root, f"is a {old.get('kind')} dataset, not {self.kind}")
            if list(old.get("key_fields", [])) != list(self.key_fields):
                raise DatasetError(
                    self.root, f"identifies episodes by {old.get('key_fields')}, not {list(self.key_fields)}"
                )
        for folder in (self.work / DATA_DIR, self.work / "meta"):
            for p in folder.iterdir():
                if TEMP_NAME_RE.match(p.name) and p.is_file():
                    p.unlink()
        shards, sidecars = {}, {}
        for p in (self.work / DATA_DIR).iterdir():
            if m := SHARD_NAME_RE.match(p.name):
                shards[int(m.group(1))] = p
            elif m := SIDECAR_NAME_RE.match(p.name):
                sidecars[int(m.group(1))] = p
        for number in sorted(set(shards) | set(sidecars)):
            records = self._finished_shard(shards.get(number), sidecars.get(number), number)
            if records is None:
                for p in (shards.get(number), sidecars.get(number)):
                    if p is not None:
                        p.unlink()
                continue
            for r in records:
                ident = self.identity(r.key)
                if ident in self._ids or r.episode_index in self._indexes:
                    raise DatasetError(sidecars[number], f"episode {r.key} is also in another shard")
                self._ids[ident] = r.episode_index
                self._indexes.add(r.episode_index)
                self._done.add(ident)
            self._finished[number] = records
        self._next_shard = max([*shards, *sidecars], default=-1) + 1

    def _finished_shard(self, shard: Path | None, sidecar: Path | None, number: int) -> list[EpisodeRecord] | None:
        """The episodes of a finished shard, or None when it is not finished (it is rewritten)."""
        if shard is None or sidecar is None:
            return None
        try:
            meta = json.loads(sidecar.read_text())
            records = [EpisodeRecord(e["key"], number, e["row_start"], e["row_stop"]) for e in meta["episodes"]]
            rows, size = int(meta["rows"]), int(meta["bytes"])
            if not all(isinstance(r.episode_index, int) for r in records):
                raise TypeError("episode_index")
        except (OSError, ValueError, KeyError, TypeError):
            warnings.warn(f"{sidecar}: unreadable sidecar; its shard will be written again", stacklevel=3)
            return None
        try:
            ok = shard.stat().st_size == size and pq.read_metadata(shard).num_rows == rows
            schema = pq.read_schema(shard)
        except (OSError, pa.ArrowException):
            ok = False
        if not ok:
            warnings.warn(f"{shard}: damaged shard; its episodes will be written again", stacklevel=3)
            return None
        diff = schema_difference(features_from_schema(schema), features_from_schema(self.schema))
        if diff:
            raise DatasetError(shard, f"cannot resume: the shard has other columns ({diff})")
        if list(meta.get("key_fields", [])) != list(self.key_fields):
            raise DatasetError(sidecar, f"cannot resume: episodes keyed by {meta.get('key_fields')}")
        return records

    # -- finalize ------------------------------------------------------------------

    def finalize(self, extra_info: dict[str, Any] | None = None) -> dict[str, Any]:
        """Close the last shard, write ``meta/episodes.parquet`` and then ``meta/info.json``.

        :return: the info written
        """
        if self._closed:
            raise RuntimeError("the writer is finalized or aborted")
        if self._open is not None:
            self._close_shard()
        self._compact()
        records = sorted((r for recs in self._finished.values() for r in recs), key=lambda r: r.episode_index)
        episodes = _episodes_table(records)
        tmp = temp_name(self.work / EPISODES_PATH)
        pq.write_table(episodes, tmp, compression=COMPRESSION)
        fsync_file(tmp)
        os.replace(tmp, self.work / EPISODES_PATH)
        info = self._info(records, to_jsonable(dict(extra_info or {})))
        atomic_write_json(self.work / INFO_PATH, info)
        if self.work != self.root:
            self._swap()
        self._closed = True
        return info

    def _compact(self) -> None:
        """Renumber shards 0..S-1 (a damaged shard dropped by resume leaves a gap)."""
        for new, old in enumerate(sorted(self._finished)):
            if new == old:
                continue
            os.replace(shard_path(self.work, old), shard_path(self.work, new))
            side = json.loads(sidecar_path(self.work, old).read_text())
            side["shard"] = new
            atomic_write_json(sidecar_path(self.work, new), side)
            sidecar_path(self.work, old).unlink()
            records = self._finished.pop(old)
            for r in records:
                r.shard = new
            self._finished[new] = records

    def _info(self, records: list[EpisodeRecord], extra: dict[str, Any]) -> dict[str, Any]:
        given = {**self.info, **extra}
        lists = {}
        for name, key_entry in _KEY_LISTS.items():
            values = set(given.get(name) or [])
            values |= {r.key[key_entry] for r in records if r.key.get(key_entry) is not None}
            lists[name] = sorted(values, key=sort_token)
        info: dict[str, Any] = {
            "format_version": FORMAT_VERSION,
            "kind": self.kind,
            "fps": given.get("fps"),
            "cameras": given.get("cameras", {}),
            **lists,
            "key_fields": list(self.key_fields),
            "features": features_from_schema(self.schema),
            "counts": {
                "episodes": len(records),
                "frames": sum(r.row_stop - r.row_start for r in records),
                "shards": len(self._finished),
            },
            "config": given.get("config", {}),
            "path_templates": PATH_TEMPLATES,
            "created_by": f"php-cli {__version__}",
        }
        info.update({k: v for k, v in given.items() if k not in info and k not in OWNED_INFO_KEYS})
        info["created"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        return info

    def _swap(self) -> None:
        old = None
        if self.root.exists():
            if not self.root.is_dir():
                raise DatasetError(self.root, "exists and is not a folder")
            if any(self.root.iterdir()):
                if not self._overwrite:
                    raise DatasetError(self.root, "folder became non-empty while the dataset was written")
                old = self.root.with_name(f".{self.root.name}.old-{uuid.uuid4().hex[:8]}")
                os.rename(self.root, old)
            else:
                self.root.rmdir()
        os.rename(self.work, self.root)
        fsync_dir(self.root.parent)
        if old is not None:
            shutil.rmtree(old)

    # -- abort ---------------------------------------------------------------------

    def abort(self, keep_staging: bool = False) -> None:
        """Stop without finalizing: drop the open shard; in the staging sibling, drop everything
        unless ``keep_staging`` (so that ``atomic=True, resume=True`` can continue it)."""
        if self._closed:
            return
        self._closed = True
        if self._open is not None:
            try:
                self._open.writer.close()
            finally:
                self._open.tmp.unlink(missing_ok=True)
                self._open = None
        if self.work != self.root and not keep_staging:
            shutil.rmtree(self.work, ignore_errors=True)

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.abort()


def _episodes_table(records: Iterable[EpisodeRecord]) -> pa.Table:
    records = list(records)
    key_columns: list[str] = []
    for r in records:
        key_columns += [k for k in r.key if k != "episode_index" and k not in key_columns]
    columns: dict[str, pa.Array] = {"episode_index": pa.array([r.episode_index for r in records], pa.int64())}
    for k in key_columns:
        try:
            columns[k] = pa.array([r.key.get(k) for r in records])
        except (pa.ArrowInvalid, pa.ArrowTypeError) as e:
            raise ValueError(f"episode key entry {k!r} mixes types: {e}") from e
    columns["shard"] = pa.array([r.shard for r in records], pa.int64())
    columns["row_start"] = pa.array([r.row_start for r in records], pa.int64())
    columns["row_stop"] = pa.array([r.row_stop for r in records], pa.int64())
    columns["frames"] = pa.array([r.row_stop - r.row_start for r in records], pa.int64())
    return pa.table(columns)
