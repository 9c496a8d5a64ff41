"""php_cli.cli.config: typed flags from a dataclass, --config, --set, precedence, one-line errors."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

import click
import pytest
from click.testing import CliRunner

from php_cli.cli.config import config_options, field_comments, resolve_config
from php_cli.dataset.config_io import ConfigError


@dataclass
class Inner:
    width: int = 64  # hidden width [units]
    dropout: float = 0.1


@dataclass
class Toy:
    steps: int = 10  # optimiser steps
    lr: float = 0.5  # learning rate
    name: str = "toy"  # run name
    shuffle: bool = True  # shuffle the data
    box: tuple[float, float, float, float] = (
        -1.0,
        -2.0,
        3.0,
        4.0,
    )  # x_min, y_min, x_max, y_max [m]
    tags: list[str] = field(default_factory=lambda: ["a", "b"])  # labels
    inner: Inner = field(default_factory=Inner)

    def check(self) -> None:
        if self.steps < 1:
            raise ConfigError("steps", f"must be at least 1, not {self.steps}")
        if self.inner.width < 1:
            raise ConfigError("inner.width", f"must be at least 1, not {self.inner.width}")


@click.command()
@config_options(Toy, rename={"lr": ("-l", "--learning-rate")})
def toy(**params: Any) -> None:
    cfg = resolve_config(Toy, params, click.get_current_context())
    click.echo(json.dumps(asdict(cfg)))


def run(*args: Any) -> tuple[int, dict | None, str]:
    result = CliRunner().invoke(toy, [str(a) for a in args])
    doc = json.loads(result.stdout) if result.exit_code == 0 else None
    return result.exit_code, doc, result.stderr


def test_defaults_when_nothing_is_given():
    code, doc, _ = run()
    assert code == 0
    assert doc == {"steps": 10, "lr": 0.5, "name": "toy", "shuffle": True, "box": [-1.0, -2.0, 3.0, 4.0],
                   "tags": ["a", "b"], "inner": {"width": 64, "dropout": 0.1}}  # fmt: skip


def test_precedence_defaults_file_set_flags(tmp_path):
    config = tmp_path / "toy.json"
    config.write_text(json.dumps({"steps": 20, "lr": 0.25, "name": "file", "inner": {"width": 8}}))
    code, doc, err = run("--config", config, "--set", "lr=0.125", "--set", "name=set", "--name", "flag")
    assert code == 0, err
    # steps from the file, lr from --set over the file, name from the flag over --set and file,
    # inner.width from the file, inner.dropout and box from the defaults
    assert (doc["steps"], doc["lr"], doc["name"], doc["inner"], doc["box"]) == (
        20, 0.125, "flag", {"width": 8, "dropout": 0.1}, [-1.0, -2.0, 3.0, 4.0])  # fmt: skip


def test_flag_not_given_does_not_override_the_file(tmp_path):
    config = tmp_path / "toy.json"
    config.write_text(json.dumps({"shuffle": False, "box": [0, 0, 1, 1]}))
    code, doc, _ = run("--config", config)
    assert (doc["shuffle"], doc["box"]) == (False, [0.0, 0.0, 1.0, 1.0])
    code, doc, _ = run("--config", config, "--shuffle", "--box", "-5,-5,5,5.5", "-l", "2")
    assert (doc["shuffle"], doc["box"], doc["lr"]) == (True, [-5.0, -5.0, 5.0, 5.5], 2.0)


def test_dashed_keys_in_the_file_and_in_set(tmp_path):
    @dataclass
    class Dashed:
        max_steps: int = 1

    @click.command()
    @config_options(Dashed)
    def cmd(**params: Any) -> None:
        click.echo(resolve_config(Dashed, params, click.get_current_context()).max_steps)

    config = tmp_path / "d.json"
    config.write_text('{"max-steps": 7}')
    assert CliRunner().invoke(cmd, ["--config", str(config)]).stdout == "7\n"
    assert CliRunner().invoke(cmd, ["--set", "max-steps=9"]).stdout == "9\n"
    assert CliRunner().invoke(cmd, ["--max-steps", "3", "--set", "max_steps=9"]).stdout == "3\n"


def test_nested_field_via_set():
    code, doc, err = run("--set", "inner.width=128", "--set", "inner.dropout=0.5", "--set", 'tags=["x"]')
    assert code == 0, err
    assert (doc["inner"], doc["tags"]) == ({"width": 128, "dropout": 0.5}, ["x"])
    code, doc, _ = run("--set", "tags=p,q", "--set", "name=[not json")
    assert (doc["tags"], doc["name"]) == (["p", "q"], "[not json")


BAD = [
    (["--steps", "many"], "--steps: must be a number, not 'many'"),
    (["--steps", "2.5"], "--steps: must be a whole number, not 2.5"),
    (["--steps", "nan"], "--steps: must be a whole number, not nan"),
    (["--set", "steps=NaN"], "--set steps: must be a whole number, not nan"),
    (["--steps", "0"], "--steps: must be at least 1, not 0"),
    (["--box", "1,2,3"], "--box: must be 4 values, not 3 ('1,2,3')"),
    (["--box", "a,b,c,d"], "--box: must be a number, not 'a'"),
    (["--set", "stepz=3"], "--set: unknown key 'stepz'; known keys: box, inner, lr, name, shuffle, steps, tags"),
    (["--set", "inner.depth=3"], "--set: unknown key 'inner.depth'; known keys: dropout, width"),
    (["--set", "steps.x=3"], "--set: 'steps' is not a nested config; it has no key 'x'"),
    (["--set", "steps"], "--set: 'steps' is not KEY=VALUE"),
    (["--set", 'steps="ten"'], "--set steps: must be a number, not 'ten'"),
    (["--set", "inner.width=0"], "--set inner.width: must be at least 1, not 0"),
    (["--set", "shuffle=1"], "--set shuffle: must be true or false, not 1"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_flag_or_set_is_one_error_line(args, message):
    code, _, err = run(*args)
    assert code == 2
    assert err.startswith(f"Error: {message}"), err
    assert err.count("\n") == 1, err


def test_bad_file_names_the_file_and_key(tmp_path):
    cases = {
        '{"steps": "ten"}': "{f}: steps: must be a number, not 'ten'",
        '{"inner": {"width": 0}}': "{f}: inner.width: must be at least 1, not 0",
        '{"inner": {"depth": 2}}': "{f}: unknown key 'inner.depth'; known keys: dropout, width",
        '{"stepz": 2}': "{f}: unknown key 'stepz'; known keys: box, inner, lr, name, shuffle, steps, tags",
        '{"inner": 3}': "{f}: inner: must be an object, not int",
        "[1]": "{f}: not a JSON object",
        '{"steps": ': "{f}: not valid JSON (Expecting value at line 1, column 11)",
    }
    config = tmp_path / "bad.json"
    for text, message in cases.items():
        config.write_text(text)
        code, _, err = run("--config", config)
        assert code == 2, text
        assert err == f"Error: {message.format(f=config)}\n", (text, err)
    code, _, err = run("--config", tmp_path / "missing.json")
    assert code == 2 and err.startswith(f"Error: {tmp_path / 'missing.json'}: cannot read the config file")


def test_a_flag_over_a_bad_file_value_wins(tmp_path):
    config = tmp_path / "toy.json"
    config.write_text('{"steps": 0}')
    assert run("--config", config)[0] == 2
    assert run("--config", config, "--steps", 4)[1]["steps"] == 4


def test_help_shows_comments_defaults_and_types():
    result = CliRunner().invoke(toy, ["--help"])
    assert result.exit_code == 0
    text = " ".join(result.output.split())  # help wraps lines
    assert "--steps INTEGER optimiser steps [default: 10]" in text
    assert "-l, --learning-rate FLOAT learning rate [default: 0.5]" in text
    assert "--shuffle / --no-shuffle shuffle the data [default: --shuffle]" in text
    assert "--box FLOAT,FLOAT,FLOAT,FLOAT x_min, y_min, x_max, y_max [m] [default: -1.0,-2.0,3.0,4.0]" in text
    assert "--tags TEXT,... labels [default: a,b]" in text
    assert "--inner" not in text  # nested: --set inner.width=... or the file
    assert "--config FILE" in text and "--set KEY=VALUE" in text


def test_field_comments_skip_method_bodies():
    assert field_comments(Toy) == {
        "steps": "optimiser steps",
        "lr": "learning rate",
        "name": "run name",
        "shuffle": "shuffle the data",
        "box": "x_min, y_min, x_max, y_max [m]",
        "tags": "labels",
    }


def test_only_exclude_and_unknown_field():
    @click.command()
    @config_options(Toy, only=("steps", "lr"), exclude=("lr",))
    def cmd(**params: Any) -> None:
        pass

    names = {p.name for p in cmd.params}
    assert names == {"steps", "config_file", "set_items"}
    with pytest.raises(ValueError, match="Toy has no field 'stepz'"):
        config_options(Toy, only=("stepz",))
