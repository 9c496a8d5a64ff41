"""``php train``: train the PHP network on labelled datasets and write a run folder.

Parsing only: the flags, ``--config`` and ``--set`` become a ``TrainConfig`` whose nested
``model`` is the preset's ``ModelConfig`` with the user's ``model.*`` keys over it, inputs are checked
before anything is written, and ``php_cli.train.loop.train`` does the work. ``--hef/--no-hef``
and ``--tgp/--no-tgp`` are short for ``--set model.hef=...`` and ``--set model.tgp=...``, ``--model
e2e`` for ``--set model.kind=e2e`` (the end-to-end baseline on the preset's backbone).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import click

from php_cli.cli.common import BadInput, check_device, echo_warnings, emit, names_from_stdin, output_option
from php_cli.cli.config import EXPLICIT, SET_PARAM, config_options, resolve_config
from php_cli.dataset.format import DatasetError


def preset_under(data: dict[str, Any]) -> dict[str, Any]:
    """The preset that ``--preset`` (or the config's ``preset``) names, as the model's defaults."""
    from php_cli.dataset.config_io import ConfigError
    from php_cli.model.config import preset
    from php_cli.train.loop import TrainConfig

    name = data.get("preset", TrainConfig.preset)
    try:
        return {"model": preset(str(name)).to_dict()}
    except ValueError as e:
        raise ConfigError("preset", str(e)) from e


MODEL_SWITCHES = {  # flag -> help: each sets model.<flag>
    "hef": "hierarchical feature early fusion, model.hef (Eq. 4-6; off: Table IV rows A/B)",
    "tgp": "target-guided planning, model.tgp (Eq. 7-8; off: Table IV rows A/C)",
}


def model_switches(fn):
    """``--hef/--no-hef`` and ``--tgp/--no-tgp``: ``model.hef`` and ``model.tgp`` as flags."""
    for name, text in reversed(MODEL_SWITCHES.items()):
        fn = click.option(f"--{name}/--no-{name}", name, default=None, help=f"{text}  [default: --{name}]")(fn)
    return fn


def _switches_as_set_items(params: dict[str, Any], ctx: click.Context) -> dict[str, Any]:
    """``params`` with each switch and ``--model`` given on the command line as a last ``--set
    model.NAME=...`` (so it overrides the file and ``--set``, as every flag given does)."""
    params = dict(params)
    items = list(params.get(SET_PARAM) or ())
    kind = params.pop("model_kind", None)
    if kind is not None and ctx.get_parameter_source("model_kind") in EXPLICIT:
        items.append(f"model.kind={kind}")
    for name in MODEL_SWITCHES:
        value = params.pop(name, None)
        if value is not None and ctx.get_parameter_source(name) in EXPLICIT:
            items.append(f"model.{name}={'true' if value else 'false'}")
    params[SET_PARAM] = tuple(items)
    return params


def _train_config_class():
    from php_cli.train.loop import TrainConfig

    return TrainConfig


@click.command(context_settings={"show_default": True})
@click.argument("datasets", nargs=-1, required=True)
@output_option(what="run folder (checkpoints, metrics.jsonl, curves.png)")
@click.option("--val", "val", default=None, metavar="LABELLED", help="Labelled dataset validated on after each epoch.")
@click.option("--resume", is_flag=True, help="Continue the run in -o from its last.pt, on the same datasets with the "
              "same settings; only --steps, --epochs, --stop-after, --checkpoint-every, --log-every, --workers, "
              "--device and --image-cache may change.")  # fmt: skip
@click.option("--overwrite", is_flag=True, help="Replace a non-empty run folder.")
@click.option("--limit", type=click.IntRange(min=1), default=None, help="Use only the first N training frames.")
@click.option("--model", "model_kind", type=click.Choice(("php", "e2e")), default=None,
              help="The network: php (the paper's) or e2e (the end-to-end waypoint baseline on the preset's "
              "backbone, model.e2e.*); short for --set model.kind=...  [default: php]")  # fmt: skip
@model_switches
@config_options(_train_config_class(), exclude=("model",))
def train(datasets: tuple[str, ...], output: str, val: str | None, resume: bool, overwrite: bool, limit: int | None,
          **params: Any) -> None:  # fmt: skip
    """Train the PHP network on labelled DATASETS (``-``: read them from stdin) into a run folder.

    The model starts from --preset (paper | small | tiny); --set model.KEY=VALUE changes
    any ModelConfig field (model.loss.plan=2 for a loss weight), --no-hef and --no-tgp
    switch off the fusion and the target-guided planning (Table IV); --model e2e trains
    the end-to-end baseline (waypoints, model.e2e.*) instead. Prints one JSON line
    (run, best, last, steps, ...); metrics go to RUN/metrics.jsonl, a progress bar to stderr.

    \b
    Example:
      php train labelled -o runs/small --val city_labelled --epochs 10
      php label raw -o labelled | php train - -o runs/small --steps 2000
      php train labelled -o runs/small --resume
      php train labelled -o runs/e2e --val city_labelled --model e2e --steps 2000
      torchrun --nproc-per-node 2 -m php_cli train labelled -o runs/ddp --steps 50
    """
    from php_cli.model.checkpoint import CheckpointError
    from php_cli.train.loop import TrainConfig
    from php_cli.train.loop import train as run_training

    ctx = click.get_current_context()
    cfg: TrainConfig = resolve_config(TrainConfig, _switches_as_set_items(params, ctx), ctx, base=preset_under)
    check_device(cfg.device)
    paths = list(datasets)
    if "-" in paths:
        paths = [p for p in paths if p != "-"] + names_from_stdin(
            "out", "labelled dataset folders", "php label", every_line=True
        )
    try:
        with echo_warnings():
            summary = run_training(
                paths, Path(output), cfg.model, cfg, val=val, resume=resume, overwrite=overwrite, limit=limit
            )
    except (DatasetError, CheckpointError) as e:
        raise BadInput(str(e)) from e
    except ValueError as e:
        raise BadInput(str(e)) from e
    except OSError as e:  # what the -o check cannot foresee (a full disk, a read-only file system)
        raise BadInput(f"{e.filename or output}: {e.strerror or e}") from e
    if int(os.environ.get("RANK", "0")) == 0:  # under torchrun, rank 0 alone reports
        emit(summary)
