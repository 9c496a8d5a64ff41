"""``php label``: label a raw dataset with the double-edge ground truth (a labelled dataset)."""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path
from typing import Any

import click

from php_cli.cli.common import BadInput, emit, overwrite_option, resume_option, workers_option
from php_cli.dataset.format import DatasetError
from php_cli.label.config import LabelConfig
from php_cli.label.dataset import label_dataset


def raw_from_stdin(text: str) -> str:
    """The raw dataset named on stdin: a path line, or the JSON summary line of ``php gen-data`` (its ``out``)."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if not lines:
        raise BadInput("stdin is empty: expected a raw dataset folder or the JSON line php gen-data prints")
    line = lines[-1]
    if not line.startswith("{"):
        return line
    try:
        doc = json.loads(line)
    except json.JSONDecodeError as e:
        raise BadInput(f"stdin: not a JSON line ({e.msg})") from e
    if not isinstance(doc, dict) or not isinstance(doc.get("out"), str) or not doc["out"]:
        raise BadInput('stdin: the JSON line has no "out" entry naming the raw dataset')
    return doc["out"]


def _number(option: str, text: str, kind: type) -> Any:
    try:
        value = kind(text)
    except ValueError:
        raise BadInput(f"{option}: {text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if kind is float and not math.isfinite(value):
        raise BadInput(f"{option}: {text!r} is not a finite number")
    return value


def parse_bev_range(text: str) -> tuple[float, float, float, float]:
    """``"xmin,ymin,xmax,ymax"`` [m] -> a 4-tuple (emptiness is checked by ``LabelConfig.validate``)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 4 or not all(parts):
        raise BadInput(f"--bev-range: {text!r} is not xmin,ymin,xmax,ymax (e.g. -20,-30,40,30)")
    return tuple(_number("--bev-range", p, float) for p in parts)  # type: ignore[return-value]


def build_config(
    config_file: str | None, bev_range: str | None, nd: str | None, n_points: str | None, plan_distance: str | None
) -> LabelConfig:
    """The config file (if any), then the flags given over it."""
    data: dict[str, Any] = {}
    if config_file is not None:
        try:
            data = json.loads(Path(config_file).read_text())
        except OSError as e:
            raise BadInput(f"{config_file}: cannot read ({e.strerror or e})") from e
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise BadInput(f"{config_file}: not valid JSON ({e})") from e
        if not isinstance(data, dict):
            raise BadInput(f"{config_file}: not a JSON object of label config keys")
    if bev_range is not None:
        data["bev_range"] = list(parse_bev_range(bev_range))
    if nd is not None:
        data["nd"] = _number("--nd", nd, int)
    if n_points is not None:
        data["np"] = _number("--np", n_points, int)
    if plan_distance is not None:
        data["plan_distance"] = _number("--plan-distance", plan_distance, float)
    try:
        return LabelConfig.from_dict(data)
    except (TypeError, ValueError) as e:
        where = f"{config_file}: " if config_file is not None else ""
        raise BadInput(f"{where}{e}") from e


def _progress(total: int):
    from tqdm import tqdm

    bar = tqdm(total=total, desc="label", unit="frame", file=sys.stderr, disable=None)
    return bar.update


@click.command(name="label")
@click.argument("raw", type=str)
@click.option(
    "-o", "--output", "output", required=True, type=click.Path(path_type=str), help="Labelled dataset folder."
)
@click.option(
    "--bev-range", metavar="XMIN,YMIN,XMAX,YMAX", help="BEV range in the ego frame [m]. [default: -20,-30,40,30]"
)
@click.option("--nd", metavar="N", help="Double-edges per frame (N_d), >= 1. [default: 30]")
@click.option("--np", "n_points", metavar="N", help="Points per double-edge (N_p), even, >= 4. [default: 20]")
@click.option(
    "--plan-distance", metavar="M", help="Look-ahead that plan=1 marks along the expert's path [m]. [default: 40]"
)
@workers_option
@resume_option
@overwrite_option
@click.option("--config", "config_file", type=str, help="JSON file of label config keys; flags override it.")
def label(
    raw: str,
    output: str,
    bev_range: str | None,
    nd: str | None,
    n_points: str | None,
    plan_distance: str | None,
    workers: int,
    resume: bool,
    overwrite: bool,
    config_file: str | None,
) -> None:
    """Label the raw dataset RAW (- reads its folder from stdin) into a labelled dataset.

    Labels come from the scene state stored with every raw frame, so a raw dataset can
    be relabelled with another config without simulating again. The labelled dataset
    holds the labels only and refers to RAW for the images
    (php_cli.label.reader.LabelledDataset reads both as one). Prints one JSON line: out,
    frames, seconds, mean_lanes_per_frame, plan_fraction (valid points with plan=1),
    occupied_fraction (valid points with occ=0). On bad input nothing is written (exit
    2). OUT appears only when it is finished; an interrupted run keeps its finished
    episodes in .OUT.partial beside it, and --resume continues from there.

    \b
    Example:
      php label raw -o labelled
      php gen-data --towns city --episodes 4 -o raw | php label - -o labelled --workers 4
      php label raw -o labelled-small --nd 10 --np 10 --bev-range -10,-15,30,15
    """
    cfg = build_config(config_file, bev_range, nd, n_points, plan_distance)
    if raw == "-":
        raw = raw_from_stdin(sys.stdin.read())
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            summary = label_dataset(
                raw, output, cfg, workers=workers, resume=resume, overwrite=overwrite, progress=_progress
            )
    except DatasetError as e:
        raise BadInput(str(e)) from e
    except KeyboardInterrupt:
        click.echo(
            "Interrupted: the finished episodes are kept; add --resume to the same command to continue.", err=True
        )
        raise SystemExit(130) from None
    finally:
        for w in caught:
            click.echo(f"Warning: {w.message}", err=True)
    emit(summary)
