"""Merging datasets made apart (``--num-shards``/``--shard-index`` parts, several machines).

The sources are raw datasets (a labelled dataset names the one raw dataset it was
labelled from, so labelled parts are refused: merge their raw parts, then label) and must share kind, format major version (``Dataset`` refuses any major but
this php's), columns (names, order, Arrow types), key fields, fps and cameras. Episodes are identified by the key fields; one in two
sources is an error. The output renumbers episodes ``0..N-1`` in the order of their key
tuples (e.g. ``(town, seed)``) and rewrites the frames into fresh shards through
``DatasetWriter`` in its staging sibling folder, so a failure leaves no partial output.
Every source is validated first (``reader.validate``, as ``php info`` does).
Its info unions towns, weathers and seeds, recounts, keeps ``config`` when all sources
agree on it (else null) and lists every source's config in ``configs`` and each source
in ``sources``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from php_cli.dataset.format import DatasetError, schema_difference
from php_cli.dataset.reader import Dataset, validate
from php_cli.dataset.writer import MAX_SHARD_BYTES, OWNED_INFO_KEYS, DatasetWriter, sort_token

# info.json entries merge computes itself rather than carrying over from the sources.
_COMPUTED = set(OWNED_INFO_KEYS) | {"fps", "cameras", "towns", "weathers", "seeds", "config", "configs", "sources"}


def _check_compatible(first: Dataset, other: Dataset) -> None:
    if other.kind != first.kind:
        raise DatasetError(other.root, f"is a {other.kind} dataset, {first.root} is {first.kind}")
    diff = schema_difference(other.features, first.features)
    if diff:
        raise DatasetError(other.root, f"columns differ from {first.root}: {diff}")
    for name in ("key_fields", "fps", "cameras"):
        if other.info.get(name) != first.info.get(name):
            raise DatasetError(
                other.root, f"{name} {other.info.get(name)!r} differs from {first.root}'s {first.info.get(name)!r}"
            )


def _merged_info(datasets: list[Dataset]) -> dict[str, Any]:
    infos = [d.info for d in datasets]
    configs: list[Any] = []
    for info in infos:
        configs += info["configs"] if isinstance(info.get("configs"), list) else [info.get("config", {})]
    merged: dict[str, Any] = {
        "fps": infos[0].get("fps"),
        "cameras": infos[0].get("cameras", {}),
        "config": configs[0] if all(c == configs[0] for c in configs) else None,
        "configs": configs,
        "sources": [
            {"path": str(d.root), "format_version": d.info["format_version"], "episodes": d.num_episodes}
            for d in datasets
        ],
    }
    for name in ("towns", "weathers", "seeds"):
        merged[name] = sorted({v for info in infos for v in info.get(name) or []}, key=sort_token)
    for key, value in infos[0].items():
        if key not in _COMPUTED and all(info.get(key) == value for info in infos):
            merged[key] = value
    return merged


def merge(
    sources: Sequence[str | os.PathLike],
    out: str | os.PathLike,
    *,
    overwrite: bool = False,
    max_shard_bytes: int = MAX_SHARD_BYTES,
) -> dict[str, Any]:
    """Merge ``sources`` into a new dataset at ``out``.

    :return: summary: path, kind, episodes, frames, shards, sources
    """
    out = Path(out)
    if not sources:
        raise DatasetError(out, "nothing to merge: no source datasets")
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not overwrite:
        raise DatasetError(out, "folder is not empty (use --overwrite to replace it)")
    for s in sources:
        if Path(s).exists() and out.exists() and Path(s).resolve() == out.resolve():
            raise DatasetError(out, "is also one of the sources")
    for s in sources:
        validate(s, decode=False)  # the check every command runs; the frames are decoded as they are copied
    datasets = [Dataset(s) for s in sources]
    first = datasets[0]
    for d in datasets[1:]:
        _check_compatible(first, d)
    if first.kind == "labelled":  # its frames point at a raw dataset's (info "raw"); parts point at several
        raise DatasetError(first.root, "is a labelled dataset, which names the one raw dataset it was labelled "
                           "from; merge the raw datasets and label the merged one (php merge RAW... -o RAW, "
                           "then php label RAW -o LABELLED)")  # fmt: skip
    key_fields = first.key_fields

    entries: list[tuple[tuple, Dataset, int, dict[str, Any]]] = []
    seen: dict[tuple, Path] = {}
    for d in datasets:
        for index in d.episode_indexes():
            key = d.episode_key(index)
            missing = [f for f in key_fields if f not in key]
            if missing:
                raise DatasetError(d.root, f"episode {index} lacks key fields {missing}")
            ident = tuple(key[f] for f in key_fields)
            if ident in seen:
                named = dict(zip(key_fields, ident, strict=True))
                raise DatasetError(d.root, f"episode {named} is also in {seen[ident]}")
            seen[ident] = d.root
            entries.append((ident, d, index, key))
    entries.sort(key=lambda e: tuple(sort_token(v) for v in e[0]))
    with_shards = [d for d in datasets if d.shard_numbers()]
    if not with_shards:
        raise DatasetError(out, "nothing to merge: the sources hold no episodes")
    schema = pq.read_schema(with_shards[0].shard_paths()[0])

    writer = DatasetWriter(
        out,
        first.kind,
        schema,
        _merged_info(datasets),
        key_fields=key_fields,
        max_shard_bytes=max_shard_bytes,
        overwrite=overwrite,
        atomic=True,
    )
    try:
        for new_index, (_, d, index, key) in enumerate(entries):
            frames = d.episode(index).drop_columns(["episode_index"])
            writer.write_episode({**key, "episode_index": new_index}, frames)
        info = writer.finalize()
    except BaseException:
        writer.abort()
        raise
    finally:
        for d in datasets:
            d.close()
    return {
        "path": str(out),
        "kind": info["kind"],
        "episodes": info["counts"]["episodes"],
        "frames": info["counts"]["frames"],
        "shards": info["counts"]["shards"],
        "sources": len(datasets),
    }
