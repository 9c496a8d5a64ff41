"""``php train``: train the PHP network on labelled datasets and write a run folder.

Parsing only: the flags, ``--config`` and ``--set`` become a ``TrainConfig`` (its nested
``model`` holds the overrides of the preset's ``ModelConfig``), inputs are checked
before anything is written, and ``php_cli.train.loop.train`` does the work.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

import click

from php_cli.cli.common import BadInput, echo_warnings, emit, output_option
from php_cli.cli.config import SET_PARAM, config_options, read_config_file, resolve_config
from php_cli.dataset.format import DatasetError


def datasets_from_stdin(text: str) -> list[str]:
    """Dataset folders named on stdin: path lines, or JSON lines with an ``out`` entry (php label's)."""
    paths = []
    for line in (line.strip() for line in text.splitlines()):
        if not line:
            continue
        if line.startswith("{"):
            try:
                doc = json.loads(line)
            except json.JSONDecodeError as e:
                raise BadInput(f"stdin: not a JSON line ({e.msg})") from e
            if not isinstance(doc, dict) or not isinstance(doc.get("out"), str):
                raise BadInput('stdin: the JSON line has no "out" entry naming a labelled dataset')
            paths.append(doc["out"])
        else:
            paths.append(line)
    if not paths:
        raise BadInput("stdin is empty: expected labelled dataset folders or the JSON line php label prints")
    return paths


def model_overrides(params: dict[str, Any]) -> dict[str, Any]:
    """The ``model.*`` keys the user set (file, then ``--set``), to lay over the preset."""
    from php_cli.cli.config import CONFIG_PARAM

    out: dict[str, Any] = {}
    if params.get(CONFIG_PARAM):
        model = read_config_file(params[CONFIG_PARAM]).get("model") or {}
        out.update(model if isinstance(model, dict) else {})
    for item in params.get(SET_PARAM) or ():
        key, _, value = item.partition("=")
        key = key.strip().replace("-", "_")
        if key.startswith("model."):
            try:
                parsed = json.loads(value)
            except json.JSONDecodeError:
                parsed = value
            node = out
            parts = key.split(".")[1:]
            for p in parts[:-1]:
                node = node.setdefault(p, {})
            node[parts[-1]] = parsed
    return out


def _train_config_class():
    from php_cli.train.loop import TrainConfig

    return TrainConfig


@click.command(context_settings={"show_default": True})
@click.argument("datasets", nargs=-1, required=True)
@output_option(what="run folder (checkpoints, metrics.jsonl, curves.png)")
@click.option("--val", "val", default=None, metavar="LABELLED", help="Labelled dataset validated on after each epoch.")
@click.option("--resume", is_flag=True, help="Continue the run in -o from its last.pt.")
@click.option("--overwrite", is_flag=True, help="Replace a non-empty run folder.")
@click.option("--limit", type=click.IntRange(min=1), default=None, help="Use only the first N training frames.")
@config_options(_train_config_class(), exclude=("model",))
def train(datasets: tuple[str, ...], output: str, val: str | None, resume: bool, overwrite: bool, limit: int | None,
          **params: Any) -> None:  # fmt: skip
    """Train the PHP network on labelled DATASETS (``-``: read them from stdin) into a run folder.

    The model starts from --preset (paper | small | tiny); --set model.KEY=VALUE changes
    any ModelConfig field (model.loss.plan=2 for a loss weight), --no-hef and --no-tgp
    switch off the fusion and the target-guided planning (Table IV). Prints one JSON line
    (run, best, last, steps, ...); metrics go to RUN/metrics.jsonl, a progress bar to stderr.

    \b
    Example:
      php train labelled -o runs/small --val city_labelled --epochs 10
      php label raw -o labelled | php train - -o runs/small --steps 2000
      php train labelled -o runs/small --resume
      torchrun --nproc-per-node 2 -m php_cli train labelled -o runs/ddp --steps 50
    """
    from php_cli.model.checkpoint import CheckpointError
    from php_cli.model.config import ModelConfig, preset
    from php_cli.train.loop import TrainConfig
    from php_cli.train.loop import train as run_training

    ctx = click.get_current_context()
    cfg: TrainConfig = resolve_config(TrainConfig, params, ctx)
    paths = list(datasets)
    if "-" in paths:
        paths = [p for p in paths if p != "-"] + datasets_from_stdin(sys.stdin.read())
    try:
        base = preset(cfg.preset)
    except ValueError as e:
        raise BadInput(f"--preset: {e}") from e
    overrides = model_overrides(params)
    merged = base.to_dict()
    for key, value in overrides.items():
        if key == "loss" and isinstance(value, dict):
            merged["loss"].update(value)
        else:
            merged[key] = value
    merged["hef"], merged["tgp"] = cfg.hef, cfg.tgp
    try:
        model_cfg = ModelConfig.from_dict(merged)
    except (TypeError, ValueError) as e:
        raise BadInput(f"--set model: {e}") from e
    known = {f.name for f in fields(ModelConfig)}
    for key in overrides:
        if key not in known:
            raise BadInput(f"--set model.{key}: unknown model config key")
    try:
        with echo_warnings():
            summary = run_training(
                paths, Path(output), model_cfg, cfg, val=val, resume=resume, overwrite=overwrite, limit=limit
            )
    except (DatasetError, CheckpointError) as e:
        raise BadInput(str(e)) from e
    except ValueError as e:
        raise BadInput(str(e)) from e
    if int(os.environ.get("RANK", "0")) == 0:  # under torchrun, rank 0 alone reports
        emit(summary)
