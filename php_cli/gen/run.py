"""A whole raw dataset: the work plan (or one part of it) generated into a ``DatasetWriter``.

Workers (``spawn`` processes) generate episodes in parallel; the parent writes them in
work-plan order, so the content does not depend on the worker count. A part
(``num_shards``, ``shard_index``) is a valid dataset of the episodes ``i % N == I``;
``php merge`` of all parts holds the episodes of one whole run. Resume skips the
episodes in the writer's finished shards; ``meta/gen_config.json``, written before the
first episode, lets a resume check that it continues the same config (only
``episodes`` may grow: the plan's first episodes do not change).
"""

from __future__ import annotations

import json
import multiprocessing
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from php_cli.dataset.format import DatasetError, atomic_write_json
from php_cli.dataset.writer import MAX_SHARD_BYTES, DatasetWriter
from php_cli.gen.config import ConfigError, GenConfig
from php_cli.gen.episode import EpisodeResult, WorkUnit, camera_rig, generate_episode, work_plan
from php_cli.gen.schema import raw_frame_fields
from php_cli.progress import progress_bar

RUN_CONFIG_PATH = "meta/gen_config.json"
KEY_FIELDS = ("town", "seed")


class GenerationError(RuntimeError):
    """An episode failed while it was generated (a runtime failure, not bad input)."""


@dataclass
class RunOptions:
    """How a generation runs; none of it changes the dataset's frames."""

    out: Path
    workers: int = 1  # processes generating episodes
    num_shards: int = 1  # the plan is split into this many parts ...
    shard_index: int = 0  # ... and this run makes part i % num_shards == shard_index
    resume: bool = False
    overwrite: bool = False
    max_shard_bytes: int = MAX_SHARD_BYTES  # shards are closed at this size [bytes]
    progress: bool = True  # a tqdm bar on stderr (a line every 15 s when stderr is not a terminal)

    def check(self) -> None:
        """Raise ConfigError naming the first bad option."""
        if self.workers < 1:
            raise ConfigError("workers", f"must be at least 1, not {self.workers}")
        if self.num_shards < 1:
            raise ConfigError("num_shards", f"must be at least 1, not {self.num_shards}")
        if not 0 <= self.shard_index < self.num_shards:
            raise ConfigError("shard_index", f"{self.shard_index} is not in 0..{self.num_shards - 1}")
        if self.resume and self.overwrite:
            raise ConfigError("resume", "cannot be combined with overwrite")
        if self.max_shard_bytes < 1:
            raise ConfigError("max_shard_bytes", f"must be positive, not {self.max_shard_bytes}")


def check_run(cfg: GenConfig, opts: RunOptions) -> None:
    """Everything a run can refuse before it writes anything: ConfigError or DatasetError."""
    cfg.check()
    opts.check()
    out = Path(opts.out)
    if out.exists() and not out.is_dir():
        raise DatasetError(out, "exists and is not a folder")
    non_empty = out.is_dir() and any(out.iterdir())
    if not non_empty:
        return
    if not (opts.resume or opts.overwrite):
        raise DatasetError(out, "folder is not empty (use --overwrite to replace it or --resume to continue it)")
    if not ((out / "meta").is_dir() or (out / "data").is_dir()):
        raise DatasetError(out, "is not empty and holds no dataset; refusing to replace or continue it")
    if opts.resume:
        _check_resumable(cfg, opts)


def _run_identity(cfg: GenConfig, opts: RunOptions) -> dict[str, Any]:
    config = cfg.to_dict()
    config.pop("episodes")
    if cfg.procedural == GenConfig().procedural:
        config.pop("procedural")  # so that a run made before generated towns existed still resumes
    return {"config": config, "num_shards": opts.num_shards, "shard_index": opts.shard_index}


def _check_resumable(cfg: GenConfig, opts: RunOptions) -> None:
    out = Path(opts.out)
    path = out / RUN_CONFIG_PATH
    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise DatasetError(path, f"unreadable ({e})") from e
    new = json.loads(json.dumps(_run_identity(cfg, opts)))
    if old == new:
        return
    for key in ("num_shards", "shard_index"):
        if old.get(key) != new[key]:
            raise DatasetError(out, f"cannot resume: it was generated with {key} {old.get(key)}, not {new[key]}")
    key, was, now = _first_difference(old.get("config") or {}, new["config"])
    raise DatasetError(out, f"cannot resume: it was generated with {key} {was!r}, not {now!r}")


def _first_difference(old: dict, new: dict, prefix: str = "") -> tuple[str, Any, Any]:
    """``(dotted key, old value, new value)`` of the first leaf where two config dicts differ."""
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict) and a != b:
            return _first_difference(a, b, f"{prefix}{key}.")
        if a != b:
            return f"{prefix}{key}", a, b
    raise ValueError("the configs do not differ")


def dataset_info(cfg: GenConfig, opts: RunOptions) -> dict[str, Any]:
    """The caller entries of the raw dataset's ``meta/info.json`` (the writer lists the towns,
    weathers and seeds of the episodes written)."""
    return {
        "fps": cfg.fps,
        "cameras": camera_rig(cfg).to_dict(),
        "image_format": cfg.image_format,
        "config": cfg.to_dict(),
        "part": {"num_shards": opts.num_shards, "shard_index": opts.shard_index},
    }


def _generate(args: tuple[WorkUnit, GenConfig]) -> EpisodeResult:
    unit, cfg = args
    try:
        return generate_episode(unit, cfg)
    except Exception as e:
        raise GenerationError(
            f"episode {unit.episode_index} ({unit.town}, seed {unit.seed}) failed: {type(e).__name__}: {e}"
        ) from e


def generate_dataset(cfg: GenConfig, opts: RunOptions) -> dict[str, Any]:
    """Generate (this part of) the work plan into ``opts.out``; the summary of the run.

    :return: out, episodes, frames, seconds (wall clock), generated, skipped (kept by
        resume), shards, short_episodes (ended with under half the frames), empty_episodes
        (ended before their first frame, not written), num_shards, shard_index
    """
    start = time.perf_counter()
    check_run(cfg, opts)
    plan = work_plan(cfg, opts.num_shards, opts.shard_index)
    writer = DatasetWriter(
        opts.out,
        "raw",
        pa.schema(raw_frame_fields(camera_rig(cfg).names)),
        dataset_info(cfg, opts),
        key_fields=KEY_FIELDS,
        max_shard_bytes=opts.max_shard_bytes,
        overwrite=opts.overwrite,
        resume=opts.resume,
    )
    short, empty = [], []
    try:
        atomic_write_json(writer.work / RUN_CONFIG_PATH, _run_identity(cfg, opts))
        pending = [u for u in plan if not writer.is_done({"town": u.town, "seed": u.seed})]
        bar = progress_bar(len(pending), "gen-data", "episode", enabled=opts.progress)
        for result in _results(pending, cfg, opts.workers):
            if result.table is None:
                empty.append(result.unit.episode_index)
            else:
                writer.write_episode(result.key, result.table)
                if result.frames < cfg.frames / 2:
                    short.append(result.unit.episode_index)
            bar.update(1)
        bar.close()
        info = writer.finalize()
    except BaseException:
        writer.abort()
        raise
    return {
        "out": str(opts.out),
        "episodes": info["counts"]["episodes"],
        "frames": info["counts"]["frames"],
        "seconds": round(time.perf_counter() - start, 3),
        "generated": len(pending) - len(empty),
        "skipped": len(plan) - len(pending),
        "shards": info["counts"]["shards"],
        "short_episodes": short,
        "empty_episodes": empty,
        "num_shards": opts.num_shards,
        "shard_index": opts.shard_index,
    }


def _results(units: list[WorkUnit], cfg: GenConfig, workers: int):
    """Generated episodes in the order of ``units``."""
    jobs = [(u, cfg) for u in units]
    if workers == 1 or len(jobs) <= 1:
        yield from map(_generate, jobs)
        return
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(min(workers, len(jobs))) as pool:
        yield from pool.imap(_generate, jobs)
