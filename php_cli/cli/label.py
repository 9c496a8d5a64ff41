"""``php label``: label a raw dataset with the double-edge ground truth (a labelled dataset)."""

from __future__ import annotations

import sys
from typing import Any

import click

from php_cli.cli.common import (
    BadInput,
    echo_warnings,
    emit,
    names_from_stdin,
    output_option,
    overwrite_option,
    resume_option,
    workers_option,
)
from php_cli.cli.config import config_options, resolve_config
from php_cli.dataset.config_io import ConfigError
from php_cli.dataset.format import DatasetError
from php_cli.label.config import LabelConfig
from php_cli.label.dataset import label_dataset


def _progress(total: int):
    from tqdm import tqdm

    bar = tqdm(total=total, desc="label", unit="frame", file=sys.stderr, disable=None)
    return bar.update


@click.command(name="label")
@click.argument("raw", type=str)
@output_option(what="labelled dataset folder")
@config_options(LabelConfig, only=("bev_range", "nd", "np", "plan_distance"))
@workers_option
@resume_option
@overwrite_option
@click.pass_context
def label(
    ctx: click.Context, raw: str, output: str, workers: int, resume: bool, overwrite: bool, **params: Any
) -> None:
    """Label the raw dataset RAW (- reads its folder from stdin) into a labelled dataset.

    Labels come from the scene state stored with every raw frame, so a raw dataset can
    be relabelled with another config without simulating again. The labelled dataset
    holds the labels only and refers to RAW for the images
    (php_cli.label.reader.LabelledDataset reads both as one). Prints one JSON line: out,
    frames, seconds, mean_lanes_per_frame, plan_fraction (valid points with plan=1),
    occupied_fraction (valid points with occ=0). On bad input nothing is written (exit
    2). OUTPUT appears only when it is finished; an interrupted run keeps its finished
    episodes in .OUTPUT.partial beside it, and --resume continues from there.

    \b
    Example:
      php label raw -o labelled
      php gen-data --towns city --episodes 4 -o raw | php label - -o labelled --workers 4
      php label raw -o labelled-small --nd 10 --np 10 --bev-range -10,-15,30,15
    """
    cfg = resolve_config(LabelConfig, params, ctx)
    if raw == "-":
        raw = names_from_stdin("out", "a raw dataset folder", "php gen-data")[0]
    try:
        with echo_warnings():
            summary = label_dataset(
                raw, output, cfg, workers=workers, resume=resume, overwrite=overwrite, progress=_progress
            )
    except DatasetError as e:
        raise BadInput(str(e)) from e
    except ConfigError as e:
        raise BadInput(f"--{e.key.replace('_', '-')}: {e}") from e
    except KeyboardInterrupt:
        click.echo(
            "Interrupted: the finished episodes are kept; add --resume to the same command to continue.", err=True
        )
        raise SystemExit(130) from None
    emit(summary)
