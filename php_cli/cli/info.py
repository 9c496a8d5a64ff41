"""``php info``: summarise a dataset and validate every shard against its meta."""

from __future__ import annotations

import warnings

import click

from php_cli.cli.common import BadInput, emit
from php_cli.dataset.format import DatasetError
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


def _echo_warnings(caught: list[warnings.WarningMessage]) -> None:
    for w in caught:
        click.echo(f"Warning: {w.message}", err=True)


@click.command(name="info")
@click.argument("dataset", type=click.Path(file_okay=True, dir_okay=True, path_type=str))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a table.")
def info(dataset: str, as_json: bool) -> None:
    """Summarise DATASET (raw or labelled) and check every shard against its meta.

    Prints kind, episodes, frames, towns, weathers, format version, shards and size on
    disk. Exit 0 when the dataset is valid; 2 with one ``Error:`` line naming the bad
    file otherwise.

    \b
    Example:
      php info raw
      php info labelled --json | jq .frames
    """
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            report = validate(dataset)
    except DatasetError as e:
        raise BadInput(str(e)) from e
    finally:
        _echo_warnings(caught)
    if as_json:
        emit(report)
    else:
        click.echo(_summary(report))
