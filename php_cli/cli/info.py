"""``php info``: summarise a dataset and validate every shard against its meta."""

from __future__ import annotations

from pathlib import Path

import click

from php_cli.cli.common import BadInput, dataset_from, echo_warnings, emit, output_option
from php_cli.dataset.format import DatasetError, atomic_write_json
from php_cli.dataset.reader import validate


def _summary(report: dict) -> str:
    rows = [
        ("path", report["path"]),
        ("kind", report["kind"]),
        ("format version", report["format_version"]),
        ("episodes", report["episodes"]),
        ("frames", report["frames"]),
        ("shards", report["shards"]),
        ("fps", report["fps"]),
        ("towns", ", ".join(map(str, report["towns"])) or "-"),
        ("weathers", ", ".join(map(str, report["weathers"])) or "-"),
        ("size", f"{report['size_bytes'] / 1e6:.1f} MB"),
        ("valid", "yes"),
    ]
    if report["unreferenced"]:
        rows.append(("unreferenced", ", ".join(report["unreferenced"])))
    return "\n".join(f"{name + ':':<16}{value}" for name, value in rows)


@click.command(name="info")
@click.argument("dataset", type=click.Path(file_okay=True, dir_okay=True, path_type=str))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a table.")
@output_option(required=False, what="JSON file the report is also written to; its path is printed")
def info(dataset: str, as_json: bool, output: str | None) -> None:
    """Summarise DATASET (raw or labelled; ``-``: read it from stdin) and check every shard against its meta.

    Prints kind, episodes, frames, towns, weathers, format version, shards and size on
    disk. Exit 0 when the dataset is valid; 2 with one ``Error:`` line naming the bad
    file otherwise. The check is the one every command runs before it reads a dataset
    (php_cli.dataset.reader.validate), here with every shard decoded.

    \b
    Example:
      php info raw
      php info labelled --json | jq .frames
      php info raw -o runs/raw-report.json
      php label raw -o labelled | php info -
    """
    dataset = dataset_from(dataset)
    try:
        with echo_warnings():
            report = validate(dataset)
    except DatasetError as e:
        raise BadInput(str(e)) from e
    if output is not None:
        out = Path(output)
        if out.is_dir():
            raise BadInput(f"{out}: is a folder; name a JSON file")
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out, report)
        click.echo(str(out))
    elif as_json:
        emit(report)
    else:
        click.echo(_summary(report))
