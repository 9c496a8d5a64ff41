"""Every command has help with an example, and the group lists them all."""

from __future__ import annotations

import re

import pytest
from click.testing import CliRunner

from php_cli.cli.main import COMMANDS, cli


def help_text(name: str) -> str:
    """``php NAME --help`` on one line, runs of white space as one space (200 columns wide)."""
    return " ".join(CliRunner().invoke(cli, [name, "--help"], terminal_width=200).output.split())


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


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_no_option_shows_two_defaults(name):
    text = help_text(name)
    assert not re.search(r"\[default: [^]]*\]\s*\[default:", text), text


def test_export_help_says_what_format_and_min_score_default_to():
    text = help_text("export")
    assert "--format [json|jsonl] json (a file per frame) or jsonl (a line per frame) [default: jsonl to stdout" in text
    assert "drop double-edges scoring below this [default: the checkpoint's min_score]" in text


def test_train_preset_is_a_choice_and_eval_marks_agent_and_suite_required():
    train = help_text("train")
    assert "--preset [paper|small|tiny]" in train
    bad = CliRunner().invoke(cli, ["train", "x", "-o", "y", "--preset", "huge"])
    assert bad.exit_code == 2 and bad.stderr == "Error: --preset: must be one of paper, small, tiny, not 'huge'\n"
    text = help_text("eval")
    for option in ("--agent php|e2e|privileged|autopilot", "--suite TEXT"):
        assert re.search(re.escape(option) + r" [^[]*\[required but with --open-loop or --merge\]", text), option


def test_train_has_the_models_switches_and_says_what_cameras_default_to():
    text = help_text("train")
    assert "--hef / --no-hef hierarchical feature early fusion, model.hef" in text
    assert "--tgp / --no-tgp target-guided planning, model.tgp" in text
    assert "--cameras NAME,... cameras the network reads [default: every camera of the datasets]" in text
