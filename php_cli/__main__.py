"""``python -m php_cli``: the same as the ``php`` command."""

from php_cli.cli.main import cli

if __name__ == "__main__":
    cli()
