"""``php merge``: merge datasets made apart (machines, ``--shard-index`` parts) into one."""

from __future__ import annotations

import click

from php_cli.cli.common import BadInput, echo_warnings, emit, output_option, overwrite_option
from php_cli.dataset.format import DatasetError
from php_cli.dataset.merge import merge as merge_datasets


@click.command(name="merge")
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=str))
@output_option()
@overwrite_option
def merge(sources: tuple[str, ...], output: str, overwrite: bool) -> None:
    """Merge the datasets SOURCES into one dataset at OUTPUT.

    The sources must have the same kind, format major version and columns, and no
    episode (e.g. town and seed) twice. Episodes are renumbered in key order. Prints one
    JSON line: path, kind, episodes, frames, shards, sources. On an error nothing is
    left at OUTPUT.

    \b
    Example:
      php merge raw-part0 raw-part1 raw-part2 -o raw
    """
    try:
        with echo_warnings():
            summary = merge_datasets(list(sources), output, overwrite=overwrite)
    except DatasetError as e:
        raise BadInput(str(e)) from e
    emit(summary)
