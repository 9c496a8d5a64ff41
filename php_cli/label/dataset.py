"""Labelling a raw dataset into a labelled one: the library behind ``php label``.

A labelled dataset (kind ``"labelled"``, layout of :mod:`php_cli.dataset.format`) holds
the ``label.*`` columns of :mod:`php_cli.label.columns` only, one row per raw frame, and
points back at its raw dataset for the images (``docs/labelled_dataset.md`` says why).
Its episodes are the raw episodes: same keys, same ``episode_index``, same frames in the
same order. ``meta/info.json`` adds:

- ``config``: the :class:`~php_cli.label.config.LabelConfig` (``to_dict``) the labels follow;
- ``raw``: the raw dataset it came from (:func:`raw_reference`): its absolute path, its
  path relative to the labelled folder, format version, counts, key fields and a content
  fingerprint (the sha256 of every shard, as the shard sidecars record them);
- ``fps`` and ``cameras``, copied from the raw dataset.

Labels come from the stored scene state (``scene.*`` columns) alone; nothing is simulated.

**Atomicity and resume.** Every check of the input (raw dataset validated shard by shard,
config, output folder) runs before anything is written, so bad input leaves no trace.
The dataset is then built in the writer's staging sibling (``.<name>.partial``, see
:mod:`php_cli.dataset.writer`) and renamed to the output folder once finalized; a
non-empty output folder (``overwrite``) is swapped out only then. A run that stops
(interrupt, crash) leaves the sibling, which ``resume`` continues (it keeps the finished
shards); a run that fails with an error removes what it made. ``resume`` on a finished
labelled dataset labels the raw episodes it lacks.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from php_cli.dataset.config_io import ConfigError
from php_cli.dataset.format import (
    INFO_PATH,
    DatasetError,
    atomic_write_json,
    file_sha256,
    read_info,
    shard_path,
    sidecar_path,
    staging_path,
)
from php_cli.dataset.reader import Dataset, validate
from php_cli.dataset.scene_codec import RAW_SCENE_FIELDS
from php_cli.dataset.writer import MAX_SHARD_BYTES, DatasetWriter
from php_cli.label.columns import PREFIX, label_schema, labels_to_columns
from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import label_frames
from php_cli.label.frames import LABEL_SCENE_COLUMNS, SceneFrames

SCENE_COLUMNS = tuple(f.name for f in RAW_SCENE_FIELDS)
LABEL_COLUMNS = tuple("scene." + name for name in LABEL_SCENE_COLUMNS)  # what labelling reads of a raw episode
RUN_MARKER = "meta/label_run.json"  # inside the partial folder: what the unfinished run was labelling

Progress = Callable[[int], None]  # called with the number of frames just finished


# -- the raw side -------------------------------------------------------------------


def open_raw(root: str | os.PathLike, *, check: bool = True) -> Dataset:
    """The raw dataset at ``root``, refused unless it is one that can be labelled.

    :param check: decode and verify every shard against the meta first (``validate``)
    :raises DatasetError: not a dataset, another format major version, not raw, no scene
        state, a corrupt shard, ...
    """
    root = Path(root)
    info = read_info(root)
    if info.get("kind") != "raw":
        raise DatasetError(
            root, f"is a {info.get('kind')} dataset, not a raw one (php label reads php gen-data output)"
        )
    missing = [c for c in SCENE_COLUMNS if c not in info["features"]]
    if missing:
        raise DatasetError(root / INFO_PATH, f"has no scene state to label (no column {missing[0]!r})")
    if check:
        try:
            validate(root, decode=False)
        except DatasetError:
            raise
        except (ValueError, KeyError, TypeError) as e:  # what a damaged Parquet footer can still raise
            raise DatasetError(_damaged_shard(root), f"corrupt ({type(e).__name__}: {e})") from e
    return Dataset(root)


def _damaged_shard(root: Path) -> Path:
    """The first shard whose sha256 differs from its sidecar's, else the dataset folder."""
    with Dataset(root) as ds:
        for number in ds.shard_numbers():
            try:
                digest = json.loads(sidecar_path(root, number).read_text())["sha256"]
            except (OSError, ValueError, KeyError, TypeError):
                return sidecar_path(root, number)
            if file_sha256(shard_path(root, number)) != digest:
                return shard_path(root, number)
    return root


def _sidecar_digests(raw: Dataset) -> list[dict[str, Any]]:
    shards = []
    for number in raw.shard_numbers():
        path = sidecar_path(raw.root, number)
        try:
            side = json.loads(path.read_text())
            entry = {"shard": number, "bytes": int(side["bytes"]), "sha256": str(side["sha256"])}
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise DatasetError(path, f"unreadable shard sidecar ({e})") from e
        shards.append(entry)
    return shards


def fingerprint(shards: list[dict[str, Any]]) -> str:
    """One sha256 over the shards' own sha256s, in shard order."""
    text = "\n".join(f"{s['shard']} {s['bytes']} {s['sha256']}" for s in shards)
    return hashlib.sha256(text.encode()).hexdigest()


def raw_fingerprint(raw: Dataset) -> str:
    """The raw dataset's content fingerprint, from its shard sidecars (no shard is read)."""
    return fingerprint(_sidecar_digests(raw))


def raw_reference(raw: Dataset, out: str | os.PathLike) -> dict[str, Any]:
    """The ``raw`` entry of a labelled dataset's info: where its raw dataset is and what it holds."""
    root = raw.root.resolve()
    shards = _sidecar_digests(raw)
    return {
        "path": str(root),
        "relative_path": os.path.relpath(root, Path(out).resolve()),
        "format_version": raw.info["format_version"],
        "counts": dict(raw.info["counts"]),
        "key_fields": list(raw.key_fields),
        "shards": shards,
        "fingerprint": fingerprint(shards),
    }


# -- labelling one episode (in a worker or in-process) ------------------------------

_OPEN: dict[tuple[str, str], Dataset] = {}  # per process: raw datasets opened, by (folder, fingerprint)


def label_episode(
    raw_root: str, episode_index: int, cfg: dict[str, Any], fingerprint: str = ""
) -> dict[str, np.ndarray]:
    """The stacked labels of one raw episode (``label_batch`` form), from its scene columns.

    :param raw_root: the raw dataset folder
    :param cfg: ``LabelConfig.to_dict()`` (plain data, so it pickles to worker processes)
    :param fingerprint: the raw dataset's fingerprint; a process reopens a dataset whose fingerprint changed
    """
    key = (raw_root, fingerprint)
    if key not in _OPEN:
        _OPEN.clear()
        _OPEN[key] = Dataset(raw_root)
    return label_frames(read_episode(_OPEN[key], episode_index), LabelConfig.from_dict(cfg))


def read_episode(raw: Dataset, episode_index: int) -> SceneFrames:
    """What the labeller needs of one raw episode: its ``LABEL_COLUMNS``, no images."""
    return SceneFrames.from_columns(raw.episode(episode_index, columns=LABEL_COLUMNS))


def _labelled(
    source: Dataset, indexes: list[int], cfg: dict[str, Any], fingerprint: str, workers: int
) -> Iterator[dict[str, np.ndarray]]:
    """Labels of ``indexes`` in that order, from ``workers`` processes (``source``'s own process for one)."""
    if workers <= 1 or len(indexes) <= 1:
        label_cfg = LabelConfig.from_dict(cfg)
        # The next episode is read (Arrow decodes it without holding the GIL) while this one is labelled.
        with ThreadPoolExecutor(max_workers=1) as reader:
            ahead = reader.submit(read_episode, source, indexes[0]) if indexes else None
            for k in range(len(indexes)):
                frames = ahead.result()
                if k + 1 < len(indexes):
                    ahead = reader.submit(read_episode, source, indexes[k + 1])
                yield label_frames(frames, label_cfg)
        return
    n = len(indexes)
    raw_root = str(source.root)
    # spawn: the parent holds Arrow thread pools, which fork does not carry safely.
    pool = ProcessPoolExecutor(max_workers=min(workers, n), mp_context=multiprocessing.get_context("spawn"))
    try:
        yield from pool.map(label_episode, [raw_root] * n, indexes, [cfg] * n, [fingerprint] * n)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # on an error, drop the episodes not started


# -- statistics ------------------------------------------------------------------------


class LabelStats:
    """Running totals for the summary line: frames, lanes, valid points, plan=1 and occ=0 points."""

    def __init__(self) -> None:
        self.frames = self.lanes = self.points = self.planned = self.occupied = 0

    def add(self, batch: dict[str, np.ndarray]) -> None:
        valid = np.asarray(batch["valid"], bool)
        self.frames += len(valid)
        self.lanes += int(valid.sum())
        self.points += int(valid.sum()) * int(batch["occ"].shape[-1])
        self.planned += int(np.asarray(batch["plan"])[valid].sum())
        self.occupied += int((np.asarray(batch["occ"])[valid] == 0).sum())

    def summary(self) -> dict[str, float]:
        return {
            "frames": self.frames,
            "mean_lanes_per_frame": self.lanes / self.frames if self.frames else 0.0,
            "plan_fraction": self.planned / self.points if self.points else 0.0,
            "occupied_fraction": self.occupied / self.points if self.points else 0.0,
        }


def _stats_of(ds: Dataset, indexes: list[int], nd: int, n_points: int) -> Iterator[dict[str, np.ndarray]]:
    for index in indexes:
        t = ds.episode(index, columns=[PREFIX + "valid", PREFIX + "occ", PREFIX + "plan"])
        rows = t.num_rows

        def arr(name: str, shape: tuple[int, ...], t: pa.Table = t, rows: int = rows) -> np.ndarray:
            return (
                t.column(PREFIX + name).combine_chunks().flatten().to_numpy(zero_copy_only=False).reshape(rows, *shape)
            )

        yield {"valid": arr("valid", (nd,)), "occ": arr("occ", (nd, n_points)), "plan": arr("plan", (nd, n_points))}


# -- the output side -------------------------------------------------------------------


def _check_out(raw: Dataset, out: Path) -> None:
    raw_root = raw.root.resolve()
    target = out.resolve()
    if target == raw_root or raw_root in target.parents:
        raise DatasetError(out, f"is inside the raw dataset {raw.root}; write the labels elsewhere")
    if target in raw_root.parents:
        raise DatasetError(out, f"contains the raw dataset {raw.root}; write the labels elsewhere")
    if out.exists() and not out.is_dir():
        raise DatasetError(out, "exists and is not a folder")


def _run_marker(cfg: LabelConfig, ref: dict[str, Any]) -> dict[str, Any]:
    return {"config": cfg.to_dict(), "raw": ref["path"], "fingerprint": ref["fingerprint"]}


def _same_config(stored: Any, cfg: LabelConfig) -> bool:
    """Whether a stored ``LabelConfig.to_dict()`` is ``cfg``'s; keys added since it was written take
    their defaults (a dataset labelled before ``occupancy`` existed is a ``section`` one)."""
    try:
        return LabelConfig.from_dict(stored).to_dict() == cfg.to_dict()
    except (ConfigError, TypeError, ValueError, AttributeError):
        return False


def _check_resumable(info: dict[str, Any], cfg: LabelConfig, ref: dict[str, Any], where: Path) -> None:
    """A finished labelled dataset may be continued only with the same config and raw dataset.

    The raw dataset may have grown (new shards, as a resumed ``php gen-data`` adds them),
    but every shard it was labelled from must still be there unchanged.
    """
    if info.get("kind") != "labelled":
        raise DatasetError(where, f"is a {info.get('kind')} dataset, not a labelled one; cannot resume it")
    if not _same_config(info.get("config"), cfg):
        raise DatasetError(where, "was labelled with another config; use --overwrite to relabel")
    old = info.get("raw") or {}
    if old.get("path") != ref["path"]:
        raise DatasetError(where, f"was labelled from {old.get('path')}, not {ref['path']}; use --overwrite to relabel")
    kept = {s["sha256"] for s in ref["shards"]}
    if not all(s.get("sha256") in kept for s in old.get("shards", [])):
        raise DatasetError(
            where, f"its raw dataset {ref['path']} changed since it was labelled; use --overwrite to relabel"
        )


def label_dataset(
    raw: str | os.PathLike,
    out: str | os.PathLike,
    cfg: LabelConfig | None = None,
    *,
    workers: int = 1,
    resume: bool = False,
    overwrite: bool = False,
    progress: Callable[[int], Progress] | None = None,
    check_raw: bool = True,
    max_shard_bytes: int = MAX_SHARD_BYTES,
) -> dict[str, Any]:
    """Label every frame of the raw dataset ``raw`` into a labelled dataset at ``out``.

    :param cfg: labeller configuration (default ``LabelConfig()``)
    :param workers: processes labelling episodes in parallel; the output does not depend on it
    :param resume: continue an unfinished run, or add the raw episodes a finished one lacks
    :param overwrite: replace a non-empty ``out`` (only once the new dataset is finished)
    :param progress: called once with the number of frames to label; returns the callback
        that is then told how many frames each finished episode had
    :param check_raw: validate every raw shard first (skip only for data just validated)
    :param max_shard_bytes: a labelled shard is closed once it reaches this size [bytes]
    :return: summary: out, frames, seconds, mean_lanes_per_frame, plan_fraction, occupied_fraction
    :raises ConfigError: an invalid ``cfg``, or ``resume`` with ``overwrite`` (``key`` names which)
    :raises DatasetError: bad input (nothing is written then)
    """
    start = time.perf_counter()
    cfg = cfg or LabelConfig()
    cfg.check()
    out = Path(out)
    if resume and overwrite:
        raise ConfigError("resume", "cannot be combined with overwrite")
    source = open_raw(raw, check=check_raw)
    _check_out(source, out)
    ref = raw_reference(source, out)
    non_empty = out.is_dir() and any(out.iterdir())
    partial = staging_path(out)

    # Where to write: straight into a finished dataset being extended, or the staging sibling
    # (continued when an unfinished run of the same config and raw dataset left it).
    in_place = resume and non_empty
    if in_place:
        _check_resumable(read_info(out), cfg, ref, out)
    elif non_empty and not overwrite:
        raise DatasetError(out, "folder is not empty (use --overwrite to replace it or --resume to continue it)")
    continued = not in_place and resume and (partial / RUN_MARKER).is_file()
    if continued:
        try:
            marker = json.loads((partial / RUN_MARKER).read_text())
        except (OSError, ValueError) as e:
            raise DatasetError(partial / RUN_MARKER, f"unreadable ({e}); run without --resume to start over") from e
        expected = _run_marker(cfg, ref)
        same = (  # the config compared as _same_config does (new keys at their defaults), the rest exactly
            isinstance(marker, dict)
            and _same_config(marker.get("config"), cfg)
            and {**marker, "config": None} == {**expected, "config": None}
        )
        if not same:
            raise DatasetError(
                partial,
                "the unfinished run there used another config or raw dataset; run without --resume to start over",
            )

    info = {"fps": source.info.get("fps"), "cameras": source.info.get("cameras", {}), "config": cfg.to_dict()}
    writer = DatasetWriter(
        out,
        "labelled",
        label_schema(cfg),
        info,
        key_fields=source.key_fields,
        max_shard_bytes=max_shard_bytes,
        overwrite=overwrite and not in_place,
        resume=in_place or continued,
        atomic=not in_place,
        dictionary=False,  # labels hardly repeat
    )
    try:
        if not in_place:
            atomic_write_json(writer.work / RUN_MARKER, _run_marker(cfg, ref))
        stats = LabelStats()
        indexes = source.episode_indexes()
        done = [i for i in indexes if writer.is_done(source.episode_key(i))]
        todo = sorted(set(indexes) - set(done))
        tick = progress(sum(source.episode_meta(i)["frames"] for i in todo)) if progress else None
        labels = _labelled(source, todo, cfg.to_dict(), ref["fingerprint"], workers)
        try:
            for index, batch in zip(todo, labels, strict=True):
                writer.write_episode(source.episode_key(index), pa.table(labels_to_columns(batch)))
                stats.add(batch)
                if tick:
                    tick(len(batch["valid"]))
        finally:
            labels.close()
        (writer.work / RUN_MARKER).unlink(missing_ok=True)
        writer.finalize({"raw": ref})
    except BaseException as e:
        # An interrupted run, or a continued one that failed, stays for --resume.
        writer.abort(keep_staging=isinstance(e, KeyboardInterrupt) or continued)
        raise
    finally:
        source.close()
    if done:
        with Dataset(out) as ds:
            for batch in _stats_of(ds, done, cfg.nd, cfg.np):
                stats.add(batch)
    summary = stats.summary()
    return {
        "out": str(out),
        "frames": summary.pop("frames"),
        "seconds": round(time.perf_counter() - start, 3),
        **summary,
    }
