"""Reading a dataset folder (see ``format``) and validating every shard against its meta.

``Dataset(root)`` reads ``meta/`` eagerly and frames lazily: ``episode`` and
``read_frame`` read only the row groups that hold the rows asked for; ``arrow_dataset``
is a ``pyarrow.dataset`` over the shards listed in the meta (a shard of an unfinished
resumed run that the meta does not list is never seen). ``validate(root)`` decodes every
shard, with Parquet page checksums verified, and compares it with the meta.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from php_cli.dataset.format import (
    DATA_DIR,
    EPISODE_META_COLUMNS,
    EPISODES_PATH,
    INFO_PATH,
    SHARD_NAME_RE,
    DatasetError,
    features_from_schema,
    file_sha256,
    read_info,
    schema_difference,
    shard_path,
    sidecar_path,
)


def _problem(e: BaseException) -> str:
    lines = str(e).strip().splitlines()
    return lines[0] if lines else type(e).__name__


def read_episodes(root: Path) -> pa.Table:
    """``meta/episodes.parquet``, checked for its bookkeeping columns."""
    path = Path(root) / EPISODES_PATH
    if not path.is_file():
        raise DatasetError(path, "missing")
    try:
        table = pq.ParquetFile(path).read()  # a quarter of read_table's fixed cost on a file this small
    except (OSError, pa.ArrowException) as e:
        raise DatasetError(path, f"not readable as Parquet ({_problem(e)})") from e
    missing = [c for c in EPISODE_META_COLUMNS if c not in table.column_names]
    if missing:
        raise DatasetError(path, f"lacks columns {missing}")
    return table


class Dataset:
    """A finished dataset folder: ``info``, ``episodes`` and lazy frame access."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        self.info: dict[str, Any] = read_info(self.root)
        self.episodes: pa.Table = read_episodes(self.root)
        rows = self.episodes.to_pylist()
        self._by_index = {r["episode_index"]: r for r in rows}
        if len(self._by_index) != len(rows):
            raise DatasetError(self.root / EPISODES_PATH, "episode_index values repeat")
        self._file: tuple[Path, pq.ParquetFile] | None = None

    # -- meta ----------------------------------------------------------------------

    @property
    def kind(self) -> str:
        return self.info["kind"]

    @property
    def features(self) -> dict[str, dict[str, Any]]:
        return self.info["features"]

    @property
    def key_fields(self) -> tuple[str, ...]:
        return tuple(self.info.get("key_fields", ("town", "seed")))

    @property
    def num_episodes(self) -> int:
        return self.episodes.num_rows

    def __len__(self) -> int:
        """Number of frames."""
        return int(np.sum(self.episodes.column("frames").to_numpy())) if self.episodes.num_rows else 0

    def episode_indexes(self) -> list[int]:
        return sorted(self._by_index)

    def episode_meta(self, episode_index: int) -> dict[str, Any]:
        """The ``meta/episodes.parquet`` row of an episode."""
        try:
            return dict(self._by_index[episode_index])
        except KeyError:
            raise KeyError(f"{self.root}: no episode {episode_index}") from None

    def episode_key(self, episode_index: int) -> dict[str, Any]:
        """An episode's key as the writer got it (episode_index and the caller's key entries)."""
        meta = self.episode_meta(episode_index)
        return {k: v for k, v in meta.items() if k == "episode_index" or k not in EPISODE_META_COLUMNS}

    def shard_numbers(self) -> list[int]:
        if not self.episodes.num_rows:
            return []
        return sorted({int(s) for s in self.episodes.column("shard").to_pylist()})

    def shard_paths(self) -> list[Path]:
        return [shard_path(self.root, s) for s in self.shard_numbers()]

    # -- frames --------------------------------------------------------------------

    def _parquet(self, path: Path) -> pq.ParquetFile:
        if self._file is None or self._file[0] != path:
            self.close()
            try:
                self._file = (path, pq.ParquetFile(path, page_checksum_verification=True))
            except (OSError, pa.ArrowException) as e:
                raise DatasetError(path, f"not readable as Parquet ({_problem(e)})") from e
        return self._file[1]

    def _rows(self, shard: int, start: int, stop: int, columns: Sequence[str] | None) -> pa.Table:
        path = shard_path(self.root, shard)
        pf = self._parquet(path)
        md = pf.metadata
        groups, first, offset = [], None, 0
        for g in range(md.num_row_groups):
            n = md.row_group(g).num_rows
            if offset < stop and offset + n > start:
                groups.append(g)
                first = offset if first is None else first
            offset += n
        if stop > offset:
            raise DatasetError(path, f"has {offset} rows, the meta expects at least {stop}")
        try:
            table = pf.read_row_groups(groups, columns=list(columns) if columns is not None else None)
        except (OSError, pa.ArrowException) as e:
            raise DatasetError(path, f"not readable as Parquet ({_problem(e)})") from e
        return table.slice(start - first, stop - start)

    def episode(self, episode_index: int, columns: Sequence[str] | None = None) -> pa.Table:
        """All frames of one episode, in order."""
        m = self.episode_meta(episode_index)
        return self._rows(m["shard"], m["row_start"], m["row_stop"], columns)

    def read_frame(self, episode_index: int, frame_index: int, columns: Sequence[str] | None = None) -> dict[str, Any]:
        """One frame as Python values."""
        m = self.episode_meta(episode_index)
        if not 0 <= frame_index < m["frames"]:
            raise IndexError(f"{self.root}: episode {episode_index} has {m['frames']} frames, not {frame_index + 1}")
        row = m["row_start"] + frame_index
        return self._rows(m["shard"], row, row + 1, columns).to_pylist()[0]

    def iter_episodes(self, columns: Sequence[str] | None = None) -> Iterator[tuple[dict[str, Any], pa.Table]]:
        """``(episode key, frames)`` for every episode, by episode_index."""
        for index in self.episode_indexes():
            yield self.episode_key(index), self.episode(index, columns)

    def arrow_dataset(self) -> pads.Dataset:
        """A ``pyarrow.dataset`` over the shards the meta lists, for lazy scans and filters."""
        paths = [str(p) for p in self.shard_paths()]
        schema = pq.read_schema(paths[0]) if paths else None
        return pads.dataset(paths, format="parquet", schema=schema)

    def table(self, columns: Sequence[str] | None = None) -> pa.Table:
        """All frames (rows in shard order), read through ``arrow_dataset``."""
        if not self.episodes.num_rows:
            raise DatasetError(self.root, "has no episodes")
        return self.arrow_dataset().to_table(columns=list(columns) if columns is not None else None)

    def close(self) -> None:
        self._file = None

    def __enter__(self) -> Dataset:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def size_on_disk(root: Path) -> int:
    """Bytes of all files under ``root``."""
    total = 0
    for folder, _, files in os.walk(root):
        for name in files:
            try:
                total += os.stat(os.path.join(folder, name)).st_size
            except OSError:
                pass
    return total


def _check_shard(
    root: Path, shard: int, features: dict[str, dict], ranges: list[tuple[int, int, int]], decode: bool = True
) -> None:
    """Decode one shard fully and check it against the meta's features and row ranges.

    :param ranges: ``(row_start, row_stop, episode_index)`` of the episodes the meta puts here
    """
    path = shard_path(root, shard)
    if not path.is_file():
        raise DatasetError(path, "shard is missing")
    try:
        pf = pq.ParquetFile(path, page_checksum_verification=True)
        diff = schema_difference(features_from_schema(pf.schema_arrow), features)
        if diff:
            raise DatasetError(path, f"columns do not match the features in {INFO_PATH}: {diff}")
        rows = pf.metadata.num_rows
        expected = ranges[-1][1]
        if rows != expected:
            raise DatasetError(path, f"has {rows} rows, {EPISODES_PATH} expects {expected}")
        episode_index, frame_index = [], []
        if decode:
            for g in range(pf.num_row_groups):
                group = pf.read_row_group(g)
                episode_index.append(group.column("episode_index").to_numpy())
                frame_index.append(group.column("frame_index").to_numpy())
        else:  # the index columns of all row groups in one read
            index = pf.read(columns=["episode_index", "frame_index"])
            episode_index.append(index.column("episode_index").to_numpy())
            frame_index.append(index.column("frame_index").to_numpy())
    except (OSError, ValueError, pa.ArrowException) as e:  # a corrupt footer can fail to decode (ValueError)
        raise DatasetError(path, f"not readable as Parquet, truncated or corrupt ({_problem(e)})") from e
    episode_index = np.concatenate(episode_index) if episode_index else np.zeros(0, np.int64)
    frame_index = np.concatenate(frame_index) if frame_index else np.zeros(0, np.int64)
    for start, stop, index in ranges:
        if not np.all(episode_index[start:stop] == index):
            raise DatasetError(path, f"rows {start}:{stop} are not all episode {index}")
        if not np.array_equal(frame_index[start:stop], np.arange(stop - start)):
            raise DatasetError(path, f"episode {index}: frame_index does not run 0..{stop - start - 1}")
    size, digest = _check_sidecar(root, shard, ranges)
    if path.stat().st_size != size:
        raise DatasetError(path, f"has {path.stat().st_size} bytes, its sidecar says {size} (truncated or changed)")
    if file_sha256(path) != digest:
        raise DatasetError(path, "sha256 differs from its sidecar (corrupt)")


def _check_sidecar(root: Path, shard: int, ranges: list[tuple[int, int, int]]) -> tuple[int, str]:
    """The shard's size [bytes] and sha256 from its sidecar, which must exist and agree with the meta.

    A shard is finished only once its sidecar is written (``writer``), and ``php label``
    fingerprints a raw dataset from the sidecars, so a missing one makes the dataset invalid.
    """
    side = sidecar_path(root, shard)
    if not side.is_file():
        raise DatasetError(side, "shard sidecar is missing (the shard is unfinished or the sidecar was deleted)")
    try:
        meta = json.loads(side.read_text())
        size, digest, rows = int(meta["bytes"]), str(meta["sha256"]), int(meta["rows"])
        listed = sorted(
            (int(e["row_start"]), int(e["row_stop"]), int(e["key"]["episode_index"])) for e in meta["episodes"]
        )
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise DatasetError(side, f"unreadable sidecar ({_problem(e)})") from e
    if rows != ranges[-1][1] or listed != sorted(ranges):
        raise DatasetError(side, f"its episodes and row ranges differ from {EPISODES_PATH}")
    return size, digest


def validate(root: str | os.PathLike, decode: bool = True, shards: Iterable[int] | None = None) -> dict[str, Any]:
    """Check every shard against the meta; raise DatasetError naming the first bad file.

    The one validation of every command that reads a dataset (``php info``, ``label``,
    ``merge``, ``view``), so they agree on what is valid. ``decode=False`` reads only the
    index columns and relies on the sidecar's sha256 for the rest of the bytes (any change
    is still caught, only named less precisely): the quick check a consumer such as
    ``php label`` runs before it reads. ``shards`` limits the reading of shard files to
    those (``php view`` reads one frame); the meta and every shard's sidecar are checked
    regardless.

    :return: a report: path, kind, format_version, episodes, frames, shards, towns,
        weathers, fps, size_bytes, valid (True), unreferenced (shard files the meta does not list)
    """
    root = Path(root)
    wanted = None if shards is None else set(shards)
    with Dataset(root) as ds:
        info, episodes = ds.info, ds.episodes
    info_path, episodes_path = root / INFO_PATH, root / EPISODES_PATH
    features = info["features"]
    for name in ("episode_index", "frame_index"):
        if name not in features:
            raise DatasetError(info_path, f"features lack {name!r}")
    cols = episodes.select(list(EPISODE_META_COLUMNS)).to_pydict()
    n = episodes.num_rows
    by_shard: dict[int, list[tuple[int, int, int]]] = {}
    for i in range(n):
        index, shard, start, stop, frames = (cols[c][i] for c in EPISODE_META_COLUMNS)
        if None in (index, shard, start, stop, frames) or frames <= 0 or stop - start != frames or start < 0:
            raise DatasetError(episodes_path, f"episode {index}: bad row range {start}:{stop} for {frames} frames")
        by_shard.setdefault(shard, []).append((start, stop, index))
    counts = info["counts"]
    frames_total = int(sum(cols["frames"]))
    for what, got in (("episodes", n), ("frames", frames_total), ("shards", len(by_shard))):
        if counts.get(what) != got:
            raise DatasetError(info_path, f"counts.{what} is {counts.get(what)}, {EPISODES_PATH} gives {got}")
    for shard in sorted(by_shard):
        ranges = sorted(by_shard[shard])
        at = 0
        for start, stop, index in ranges:
            if start != at:
                raise DatasetError(episodes_path, f"shard {shard}: episode {index} starts at row {start}, not {at}")
            at = stop
        if wanted is None or shard in wanted:
            _check_shard(root, shard, features, ranges, decode=decode)
        else:
            _check_sidecar(root, shard, ranges)
            if not shard_path(root, shard).is_file():
                raise DatasetError(shard_path(root, shard), "shard is missing")
    listed = {shard_path(root, s).name for s in by_shard}
    data = root / DATA_DIR
    unreferenced = (
        sorted(p.name for p in data.iterdir() if SHARD_NAME_RE.match(p.name) and p.name not in listed)
        if data.is_dir()
        else []
    )
    return {
        "path": str(root),
        "kind": info["kind"],
        "format_version": info["format_version"],
        "episodes": n,
        "frames": frames_total,
        "shards": len(by_shard),
        "towns": info.get("towns", []),
        "weathers": info.get("weathers", []),
        "fps": info.get("fps"),
        "size_bytes": size_on_disk(root),
        "valid": True,
        "unreferenced": unreferenced,
    }
