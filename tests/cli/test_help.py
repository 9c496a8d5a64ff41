"""Every command has help with an example, and the group lists them all."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from php_cli.cli.main import COMMANDS, cli


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_help_with_an_example(name):
    result = CliRunner().invoke(cli, [name, "--help"])
    assert result.exit_code == 0, result.output
    assert "Example" in result.output
    assert result.output.startswith(f"Usage: cli {name}") or result.output.startswith(f"Usage: php {name}")


def test_group_lists_every_command():
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    for name in COMMANDS:
        assert name in result.output


def test_unknown_command_is_a_usage_error():
    result = CliRunner().invoke(cli, ["no-such-command"])
    assert result.exit_code == 2
    assert "No such command" in result.output


@pytest.mark.parametrize("name", ["train", "eval", "export"])
def test_device_defaults_to_auto_everywhere_and_says_so(name):
    result = CliRunner().invoke(cli, [name, "--help"], terminal_width=200)
    assert result.exit_code == 0, result.output
    line = next(
        line for line in result.output.splitlines() if line.strip().startswith(("--device TEXT", "--device DEVICE"))
    )
    assert "cpu, cuda, cuda:N or auto (cuda when there is one)" in line and "[default: auto]" in line, line
