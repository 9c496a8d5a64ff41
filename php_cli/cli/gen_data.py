"""``php gen-data``: simulate episodes with the expert and write the raw dataset.

Parsing only: a ``--config`` JSON file and the flags become a ``GenConfig`` and
``RunOptions`` (flags given on the command line win over the file), everything is
checked before the first episode runs, and ``php_cli.gen.run.generate_dataset`` does
the work.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

import click
from click.core import ParameterSource

from php_cli.cli.common import BadInput, emit, overwrite_option, parse_list, resume_option, seed_option, workers_option
from php_cli.dataset.format import DatasetError

# flag name -> GenConfig key (the flags that set the dataset's content)
CONFIG_FLAGS = {
    "towns": "towns",
    "episodes": "episodes",
    "frames": "frames",
    "weathers": "weathers",
    "image_size": "image_size",
    "image_format": "image_format",
    "fps": "fps",
    "seed": "seed",
}
RUN_KEYS = ("out", "workers", "num_shards", "shard_index", "resume", "overwrite")


def _option_name(key: str) -> str:
    return "--" + key.replace("_", "-")


def read_config_file(path: str) -> dict[str, Any]:
    """The JSON object of a ``--config`` file, keys with ``-`` spelled ``_``."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise BadInput(f"{path}: cannot read the config file ({getattr(e, 'strerror', None) or e})") from e
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise BadInput(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from e
    if not isinstance(data, dict):
        raise BadInput(f"{path}: not a JSON object")
    return {str(k).replace("-", "_"): v for k, v in data.items()}


def build(params: dict[str, Any], explicit: set[str], config_path: str | None):
    """``(GenConfig, RunOptions)`` from the flags, the config file and the defaults.

    :param explicit: the flags given on the command line
    """
    from php_cli.gen.config import ConfigError, GenConfig
    from php_cli.gen.run import RunOptions
    from php_cli.sensors.weather import WEATHERS
    from php_cli.world.towns import train_towns

    file = read_config_file(config_path) if config_path else {}
    gen_keys = {f.name for f in fields(GenConfig)}
    unknown = [k for k in file if k not in gen_keys and k not in RUN_KEYS]
    if unknown:
        known = ", ".join(sorted(gen_keys | set(RUN_KEYS)))
        raise BadInput(f"{config_path}: unknown key {unknown[0]!r}; known keys: {known}")

    source: dict[str, str] = {}  # GenConfig or run key -> where its value came from, for messages
    values: dict[str, Any] = {}
    for key, value in file.items():
        values[key], source[key] = value, str(config_path)
    for flag, key in (*CONFIG_FLAGS.items(), *((k, k) for k in RUN_KEYS)):
        if flag in explicit or key not in values:
            value = params[flag]
            if flag in ("towns", "weathers") and value is not None:
                value = parse_list(value)
            if value is None:
                continue
            values[key] = value
            if flag in explicit:
                source[key] = _option_name(flag)
    values.setdefault("towns", train_towns())
    values.setdefault("weathers", list(WEATHERS))

    def where(key: str) -> str:
        """The flag, or the config file and key, that a value came from."""
        top = key.split(".")[0]
        if config_path and source.get(top) == str(config_path):
            return f"{config_path}: {key}"
        return source.get(top, _option_name(top))

    try:
        cfg = GenConfig.from_dict({k: v for k, v in values.items() if k in gen_keys})
        cfg.check()
    except ConfigError as e:
        raise BadInput(f"{where(e.key)}: {e}") from e

    run = {k: values.get(k) for k in RUN_KEYS}
    if not run["out"] or not isinstance(run["out"], str):
        raise BadInput("-o/--out: missing; name the output dataset folder")
    for key in ("workers", "num_shards", "shard_index"):
        if isinstance(run[key], bool) or not isinstance(run[key], int):
            raise BadInput(f"{where(key)}: must be a whole number, not {run[key]!r}")
    for key in ("resume", "overwrite"):
        if not isinstance(run[key], bool):
            raise BadInput(f"{where(key)}: must be true or false, not {run[key]!r}")
    if run["workers"] < 1:
        raise BadInput(f"{where('workers')}: must be at least 1, not {run['workers']}")
    if run["num_shards"] < 1:
        raise BadInput(f"{where('num_shards')}: must be at least 1, not {run['num_shards']}")
    if not 0 <= run["shard_index"] < run["num_shards"]:
        raise BadInput(f"{where('shard_index')}: {run['shard_index']} is not in 0..{run['num_shards'] - 1}")
    if run["resume"] and run["overwrite"]:
        raise BadInput("--resume and --overwrite exclude each other")
    opts = RunOptions(
        out=Path(run["out"]),
        workers=run["workers"],
        num_shards=run["num_shards"],
        shard_index=run["shard_index"],
        resume=run["resume"],
        overwrite=run["overwrite"],
    )
    if params.get("max_shard_mb") is not None:
        if not params["max_shard_mb"] > 0:
            raise BadInput(f"--max-shard-mb: must be positive, not {params['max_shard_mb']}")
        opts.max_shard_bytes = max(1, int(params["max_shard_mb"] * 2**20))
    return cfg, opts


@click.command(name="gen-data")
@click.option("-o", "--out", type=click.Path(path_type=str), default=None, help="Output dataset folder (required).")
@click.option("--towns", default=None, help="Comma-separated towns (php towns)  [default: all training towns]")
@click.option("--episodes", type=int, default=9, show_default=True, help="Episodes in the work plan.")
@click.option("--frames", type=int, default=20, show_default=True, help="Recorded frames per episode (at most).")
@click.option("--weathers", default=None, help="Comma-separated weather presets  [default: all 13]")
@click.option("--image-size", default="224", show_default=True, help="Camera image size: W or WxH [px].")
@click.option("--image-format", type=click.Choice(["jpg", "png"]), default="jpg", show_default=True,
              help="Image encoding.")  # fmt: skip
@click.option("--fps", type=float, default=2.0, show_default=True, help="Recorded frames per simulated second.")
@seed_option
@workers_option
@click.option("--num-shards", type=int, default=1, show_default=True, help="Split the work plan into N parts ...")
@click.option("--shard-index", type=int, default=0, show_default=True, help="... and make part I (i % N == I).")
@resume_option
@overwrite_option
@click.option("--config", "config_path", type=str, default=None, help="JSON file with the same keys as the flags.")
@click.option("--max-shard-mb", type=float, default=None, hidden=True, help="Close shards at this size [MiB].")
@click.pass_context
def gen_data(ctx: click.Context, config_path: str | None, **params: Any) -> None:
    """Simulate episodes with the expert and write a raw dataset to OUT.

    Episode i of the work plan drives town i % len(towns) with seed SEED * 100003 + i
    and a weather drawn from its seed. A frame (four camera images, speed, IMU, GPS,
    target point, expert controls, scene state) is recorded every 1/FPS s after a 1 s
    warm-up, for FRAMES frames or until the episode ends. Prints one JSON line: out,
    episodes, frames, seconds, ...; a progress bar goes to stderr.

    \b
    Example:
      php gen-data -o raw
      php gen-data --towns highway,suburb --episodes 40 --frames 60 --workers 2 -o raw
      php gen-data -o raw-part1 --num-shards 4 --shard-index 1 --seed 7
      php gen-data -o raw --resume          # after a crash: finish the same run
    """
    from php_cli.gen.run import GenerationError, generate_dataset

    explicit = {name for name in params if ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE}
    cfg, opts = build(params, explicit, config_path)
    try:
        summary = generate_dataset(cfg, opts)
    except DatasetError as e:
        raise BadInput(str(e)) from e
    except GenerationError as e:
        raise click.ClickException(str(e)) from e
    for what, indexes in (("ended with under half the frames", summary["short_episodes"]),
                          ("ended before their first frame and were left out", summary["empty_episodes"])):  # fmt: skip
        if indexes:
            click.echo(f"Warning: episodes {indexes} {what}", err=True)
    emit(summary)
