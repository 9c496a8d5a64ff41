"""php train --model e2e and php eval --agent e2e: the run, a route driven, and every wrong checkpoint as one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from tests.cli.helpers import one_error_line
from tests.evaluate.suite_helpers import write_tiny_suite
from tests.label.raw_fixture import write_raw

TINY = ["--preset", "tiny", "--batch-size", "2", "--device", "cpu", "--workers", "1"]
FAST = ["--timeout-per-m", "0.001", "--no-pedestrians", "--set", "traffic.density=0"]


def invoke(*args):
    return CliRunner().invoke(cli, [*map(str, args)])


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """A labelled dataset, a 3-step e2e run validated on it, and a 1-step php run."""
    root = tmp_path_factory.mktemp("e2e")
    raw = write_raw(root / "raw")
    assert invoke("label", raw, "-o", root / "lab").exit_code == 0
    r = invoke(
        "train", root / "lab", "--val", root / "lab", "--model", "e2e", "--steps", "3", *TINY, "-o", root / "e2e"
    )
    assert r.exit_code == 0, r.output
    assert invoke("train", root / "lab", "--steps", "1", *TINY, "-o", root / "php").exit_code == 0
    return root


def test_the_e2e_run_is_validated_by_its_waypoints_and_keeps_the_best(runs):
    summary = json.loads((runs / "e2e" / "config.json").read_text())
    assert summary["model_config"]["kind"] == "e2e" and summary["model_config"]["backbone"] == "resnet18"
    records = [json.loads(line) for line in (runs / "e2e" / "metrics.jsonl").read_text().splitlines()]
    val = [r["val"] for r in records if "val" in r]
    assert val and {"l1_m", "ade_m", "fde_m"} <= set(val[-1]) and "map" not in val[-1]
    assert {"wp", "ade_m", "fde_m"} <= set(next(r for r in records if "val" not in r))
    assert {p.name for p in (runs / "e2e").iterdir()} >= {"best.pt", "last.pt", "curves.png"}


def test_resume_and_init_keep_the_runs_kind(runs, tmp_path):
    one_error_line(invoke("train", runs / "lab", "--val", runs / "lab", "--steps", "4", *TINY, "--resume",
                          "-o", runs / "e2e"), 'model.kind = "e2e", this command "php"')  # fmt: skip
    one_error_line(invoke("train", runs / "lab", "--model", "e2e", "--steps", "1", *TINY,
                          "--set", f"init={runs / 'php' / 'last.pt'}", "-o", tmp_path / "run"),
                   "php/last.pt: holds a network of model.kind = php; give --model php")  # fmt: skip
    assert not (tmp_path / "run").exists()


def test_the_e2e_agent_drives_a_route(runs, tmp_path):
    suite = write_tiny_suite(tmp_path / "tiny.json")
    out = tmp_path / "eval"
    r = invoke("eval", "--agent", "e2e", "--checkpoint", runs / "e2e" / "best.pt", "--suite", suite, "--routes", "0:1",
               "-o", out, "--device", "cpu", *FAST)  # fmt: skip
    assert r.exit_code == 0, r.output
    line = json.loads(r.stdout)
    assert line["agent"] == "e2e" and line["routes"] == 1
    record = json.loads((out / "routes" / "000.json").read_text())
    assert record["latency"]["model"]["n"] == record["outcome"]["steps"] > 0  # it planned every step


def test_a_checkpoint_of_the_other_kind_is_one_line_naming_it(runs, tmp_path):
    suite = write_tiny_suite(tmp_path / "tiny.json")
    e2e, php = runs / "e2e" / "best.pt", runs / "php" / "best.pt"
    one_error_line(invoke("eval", "--agent", "e2e", "--checkpoint", php, "--suite", suite, "-o", tmp_path / "a"),
                   f"{php}: holds a php network (model.kind = php), not an e2e one")  # fmt: skip
    one_error_line(invoke("eval", "--agent", "php", "--checkpoint", e2e, "--suite", suite, "-o", tmp_path / "b"),
                   f"{e2e}: holds an e2e network (model.kind = e2e), not a php one")  # fmt: skip
    one_error_line(invoke("eval", "--open-loop", runs / "lab", "--checkpoint", e2e),
                   f"{e2e}: holds an e2e network", "--open-loop measures a php network's perception")  # fmt: skip
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_the_e2e_agent_needs_a_checkpoint_and_takes_no_interpreter_options(runs, tmp_path):
    suite = write_tiny_suite(tmp_path / "tiny.json")
    base = ("eval", "--agent", "e2e", "--suite", suite, "-o", tmp_path / "c")
    one_error_line(invoke(*base), "--checkpoint: the e2e agent needs one")
    ckpt = runs / "e2e" / "best.pt"
    one_error_line(invoke(*base, "--checkpoint", ckpt, "--min-score", "0.3"), "--min-score: only the php agent")
    one_error_line(invoke(*base, "--checkpoint", ckpt, "--plan-fallback", "0.3"), "--plan-fallback: only the php agent")
    one_error_line(invoke("eval", "--agent", "autopilot", "--checkpoint", ckpt, "--suite", suite, "-o", tmp_path / "d"),
                   "--checkpoint: only the php and e2e agents take one, not autopilot")  # fmt: skip
