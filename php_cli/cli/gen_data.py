"""``php gen-data``: simulate episodes with the expert and write the raw dataset.

Parsing only: ``php_cli.cli.config`` turns ``--config``, ``--set`` and the flags into a
``GenConfig``; the run flags become ``RunOptions``; ``php_cli.gen.run`` checks both
(``check_run``, before anything is written) and does the work.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import click

from php_cli.cli.common import BadInput, echo_warnings, emit, output_option, overwrite_option, resume_option
from php_cli.cli.config import config_options, field_option, resolve_config
from php_cli.dataset.config_io import ConfigError
from php_cli.dataset.format import DatasetError
from php_cli.gen.config import GenConfig
from php_cli.gen.run import RunOptions

FLAGS = ("towns", "episodes", "frames", "weathers", "image_size", "image_format", "fps", "seed")


def build(params: dict[str, Any], ctx: click.Context):
    """``(GenConfig, RunOptions)`` from the flags, the config file and the defaults, checked (BadInput)."""
    from php_cli.gen.run import check_run

    cfg = resolve_config(GenConfig, params, ctx)
    opts = RunOptions(
        out=Path(params["output"]),
        workers=params["workers"],
        num_shards=params["num_shards"],
        shard_index=params["shard_index"],
        resume=params["resume"],
        overwrite=params["overwrite"],
    )
    if params.get("max_shard_mb") is not None:
        if not params["max_shard_mb"] > 0:
            raise BadInput(f"--max-shard-mb: must be positive, not {params['max_shard_mb']}")
        opts.max_shard_bytes = max(1, int(params["max_shard_mb"] * 2**20))
    try:
        check_run(cfg, opts)
    except ConfigError as e:
        raise BadInput(f"--{e.key.replace('_', '-')}: {e}") from e
    except DatasetError as e:
        raise BadInput(str(e)) from e
    return cfg, opts


@click.command(name="gen-data")
@output_option("--out")
@config_options(GenConfig, only=FLAGS)
@field_option(RunOptions, "workers")
@field_option(RunOptions, "num_shards", help="Split the work plan into N parts ...")
@field_option(RunOptions, "shard_index", help="... and make part I (i % N == I).")
@resume_option
@overwrite_option
@click.option("--max-shard-mb", type=float, default=None, hidden=True, help="Close shards at this size [MiB].")
@click.pass_context
def gen_data(ctx: click.Context, **params: Any) -> None:
    """Simulate episodes with the expert and write a raw dataset to OUTPUT.

    Episode i of the work plan drives town i % len(towns) with seed SEED * 100003 + i
    and a weather drawn from its seed. A generated town is named proc-<seed>; the towns
    entry procedural gives each of its episodes a fresh one (proc-<episode seed>), and
    procedural:N takes proc-0 .. proc-(N-1) in turn (--set procedural.KEY=VALUE changes
    what they are drawn from, php_cli.world.towns.procedural.ProceduralSpec). A frame (four camera images, speed, IMU, GPS,
    target point, expert controls, scene state) is recorded every 1/FPS s after a 1 s
    warm-up, for FRAMES frames or until the episode ends. Any GenConfig key (traffic,
    render and sensor settings included) can be given in the --config file or with
    --set. Prints one JSON line: out, episodes, frames, seconds, ...; a progress bar
    goes to stderr.

    \b
    Example:
      php gen-data -o raw
      php gen-data --towns highway,suburb --episodes 40 --frames 60 --workers 2 -o raw
      php gen-data --towns procedural:200,suburb --episodes 400 -o raw-proc
      php gen-data -o raw-part1 --num-shards 4 --shard-index 1 --seed 7
      php gen-data -o raw --set traffic.max_cars=20 --set pedestrians=false
      php gen-data -o raw --resume          # after a crash: finish the same run
    """
    from php_cli.gen.run import GenerationError, generate_dataset

    cfg, opts = build(params, ctx)
    with echo_warnings():
        try:
            summary = generate_dataset(cfg, opts)
        except DatasetError as e:
            raise BadInput(str(e)) from e
        except GenerationError as e:
            raise click.ClickException(str(e)) from e
        for what, indexes in (("ended with under half the frames", summary["short_episodes"]),
                              ("ended before their first frame and were left out", summary["empty_episodes"])):  # fmt: skip
            if indexes:
                warnings.warn(f"episodes {indexes} {what}", stacklevel=1)
    emit(summary)
