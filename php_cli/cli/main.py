"""The ``php`` click group; subcommands live in their own modules and load lazily."""

from __future__ import annotations

import importlib

import click

from php_cli import __version__

# name -> "module:attribute"; a subcommand is listed here once it is built.
COMMANDS: dict[str, str] = {
    "towns": "php_cli.cli.towns:towns",
    "info": "php_cli.cli.info:info",
    "merge": "php_cli.cli.merge:merge",
    "gen-data": "php_cli.cli.gen_data:gen_data",
    "view": "php_cli.cli.view:view",
    "label": "php_cli.cli.label:label",
    "eval": "php_cli.cli.eval:eval_cmd",
    "train": "php_cli.cli.train:train",
    "export": "php_cli.cli.export:export",
}


class LazyGroup(click.Group):
    """Imports a subcommand's module only when it runs, so ``php --help`` stays fast."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attr = COMMANDS[name].split(":")
        return getattr(importlib.import_module(module), attr)

    def invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except BaseException:
            from php_cli.cli.common import end_bars

            end_bars()  # before click prints the error
            raise


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="php")
def cli() -> None:
    """Perception Helps Planning on highway-env.

    \b
    Example:
      php gen-data -o raw | php label - -o labelled
    """
