"""``php export``: a dataset's predicted (or ground-truth) double-edges as JSON, and pictures."""

from __future__ import annotations

import os
import sys
from typing import Any

import click

from php_cli.cli.common import (
    BadInput,
    check_device,
    dataset_from,
    echo_warnings,
    emit,
    names_from_stdin,
    output_option,
    overwrite_option,
)
from php_cli.cli.config import config_options, resolve_config
from php_cli.dataset.format import DatasetError
from php_cli.export.run import ExportConfig, export_dataset, load_predictor
from php_cli.model.shipped import default_checkpoint


def parse_indexes(option: str, text: str | None) -> list[int] | None:
    """``"0,2,5..7"`` -> ``[0, 2, 5, 6, 7]``; None -> None (everything)."""
    if text is None:
        return None
    out: list[int] = []
    try:
        for part in (p.strip() for p in text.split(",")):
            first, sep, last = part.partition("..")
            a, b = int(first), int(last) if sep else int(first)
            if a < 0 or b < a:
                raise ValueError
            out.extend(range(a, b + 1))
    except ValueError:
        raise BadInput(f"{option}: {text!r} is not a list of indexes >= 0 like 0,2,5..7") from None
    return out


def _progress(total: int):
    from tqdm import tqdm

    bar = tqdm(total=total, desc="export", unit="frame", file=sys.stderr, disable=None)
    return bar.update


@click.command(name="export")
@click.argument("dataset", type=str)
@click.option("--checkpoint", type=str, default=None, show_default=False,
              help="Checkpoint to predict with (- reads it from stdin). [default: the shipped model, "
              "models/php-small.pt]")  # fmt: skip
@click.option("--ground-truth", is_flag=True, help="Export the labels of a labelled dataset instead (no model).")
@output_option(what="output folder, or - for JSON lines on stdout")
@click.option("--episodes", metavar="LIST", default=None, help="Episode indexes, e.g. 0,2,5..7  [default: all]")
@click.option("--frames", metavar="LIST", default=None, help="Frame indexes within each episode  [default: all]")
@config_options(ExportConfig)
@overwrite_option
def export(
    dataset: str,
    checkpoint: str | None,
    ground_truth: bool,
    output: str,
    episodes: str | None,
    frames: str | None,
    overwrite: bool,
    **params: Any,
) -> None:
    """Export what the network predicts for DATASET's frames (or its labels) as double-edge JSON.

    Each frame becomes one document (schemas/double_edge.schema.json, format 1.1): the
    predicted double-edges in the ego frame [m] with existence score, int and dir
    probabilities and decisions, per-point occ and plan, speed, signal, and the
    interpreter's Path, Speed and Stop; the checkpoint, dataset, episode and frame it came
    from; and, for a labelled DATASET, the ground truth beside it. --ground-truth writes
    the labels of a labelled DATASET in the same form, with no model. OUT gets one
    episode-EEEEE-frame-FFFFF.json per frame (--format json) or frames.jsonl (--format
    jsonl), plus a PNG per frame with --png (the paper's Figure 5: prediction and ground
    truth side by side); it appears only when finished, and a summary JSON line is
    printed. With -o - the documents stream to stdout as JSON lines and nothing else
    goes there. php_cli.export.read_double_edges(OUT) loads them back. DATASET - reads
    the folder from stdin (php label's line), --checkpoint - php train's (not both).

    \b
    Example:
      php export labelled --checkpoint runs/small/best.pt -o exported --png
      php export labelled --ground-truth --episodes 0 -o - | jq '.double_edges | length'
      php train ... | php export labelled --checkpoint - -o - | jq .trajectory.stop
    """
    cfg = resolve_config(ExportConfig, params, click.get_current_context())
    check_device(cfg.device)
    episode_list, frame_list = parse_indexes("--episodes", episodes), parse_indexes("--frames", frames)
    if ground_truth and checkpoint is not None:
        raise BadInput("--ground-truth and --checkpoint: the labels or a network's predictions, not both")
    if dataset == "-" and checkpoint == "-":
        raise BadInput("DATASET and --checkpoint: only one of them can be - (stdin holds one line to read)")
    stream = output == "-"
    if stream and cfg.format == "json":
        raise BadInput("-o -: stdout takes --format jsonl; name an output folder for --format json")
    if stream and cfg.png:
        raise BadInput("-o -: --png needs an output folder")
    dataset = dataset_from(dataset)
    with echo_warnings():
        try:
            predictor = None
            if not ground_truth:
                checkpoint = default_checkpoint(checkpoint)
                path = (
                    names_from_stdin("best", "a checkpoint path", "php train")[0] if checkpoint == "-" else checkpoint
                )
                try:
                    predictor = load_predictor(path, cfg.device)
                except ValueError as e:  # a device that is not there
                    raise BadInput(str(e)) from e
            summary = export_dataset(
                dataset,
                None if stream else output,
                cfg,
                predictor=predictor,
                episodes=episode_list,
                frames=frame_list,
                overwrite=overwrite,
                stream=sys.stdout if stream else None,
                progress=_progress,
            )
        except DatasetError as e:
            raise BadInput(str(e)) from e
        except BrokenPipeError:
            # The reader stopped (``| head -1``): that ends the export; say nothing more on stdout.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            raise SystemExit(0) from None
        except OSError as e:  # what the -o check cannot foresee (a full disk, a read-only file system)
            raise BadInput(f"{e.filename or output}: {e.strerror or e}") from e
    if not stream:
        emit(summary)
