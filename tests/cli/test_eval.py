"""php eval: a run's files and lines, resume after SIGKILL, slices merged, workers, and every bad input as exit 2."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from tests.cli.helpers import one_error_line
from tests.cli.places import unwritable_folder
from tests.evaluate.suite_helpers import write_tiny_suite

ROOT = Path(__file__).resolve().parents[2]
# No traffic or walkers and a timeout of 0.001 s/m + 5 s: each route is about 50 cheap steps.
FAST = ["--timeout-per-m", "0.001", "--no-pedestrians", "--set", "traffic.density=0"]
RESULT_KEYS = ["out", "summary", "suite", "agent", "DS", "RC", "IS", "routes", "suite_routes", "complete", "fps",
               "wall_s"]  # fmt: skip


@pytest.fixture(scope="module")
def suite(tmp_path_factory) -> Path:
    return write_tiny_suite(tmp_path_factory.mktemp("suite") / "tiny.json")


def run(*args, input=None):
    return CliRunner().invoke(cli, ["eval", *map(str, args)], input=input)


def autopilot(suite, out, *extra):
    return run("--agent", "autopilot", "--suite", suite, "-o", out, *FAST, *extra)


def result_of(result) -> dict:
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    assert list(doc) == RESULT_KEYS
    return doc


def scores(out: Path) -> dict:
    """summary.json without what depends on the clock or the folder."""
    s = json.loads((out / "summary.json").read_text())
    s.pop("wall_s")
    s.pop("latency")
    return s


@pytest.fixture(scope="module")
def whole(suite, tmp_path_factory) -> Path:
    """The whole tiny suite driven by two worker processes; the other runs here use one, so every
    comparison with this run also checks that workers drive the same routes."""
    out = tmp_path_factory.mktemp("whole") / "run"
    result_of(autopilot(suite, out, "--workers", "2"))
    return out


def test_a_run_writes_records_summary_picture_table_and_a_line(whole, suite):
    assert sorted(p.name for p in (whole / "routes").iterdir()) == ["000.json", "001.json"]
    assert (whole / "summary.png").stat().st_size > 0
    s = json.loads((whole / "summary.json").read_text())
    per_route = [json.loads((whole / "routes" / f"00{i}.json").read_text())["scores"]["DS"] for i in (0, 1)]
    assert s["DS"] == pytest.approx(sum(per_route) / 2)
    assert s["routes"] == 2 and s["complete"] and s["suite"]["name"] == "tiny"
    assert s["agent"]["kind"] == "autopilot" and s["config"]["timeout_per_m"] == 0.001
    assert set(s["towns"]) == {"city"} and s["ends"] == {"timeout": 2}


def test_table_on_stderr(suite, tmp_path):
    result = autopilot(suite, tmp_path / "run", "--routes", "0:1")
    doc = result_of(result)
    assert doc["routes"] == 1 and doc["suite_routes"] == 2 and not doc["complete"]
    assert "city" in result.stderr and "partial: 1 of 2 routes" in result.stderr


def test_resume_after_sigkill_mid_route_ends_with_the_same_summary(whole, suite, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "php_cli", "eval", "--agent", "autopilot", "--suite", str(suite), "-o", str(out),
           *FAST]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = out / "routes" / "000.json"
    while not first.exists() and proc.poll() is None:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)  # route 001 is under way
    proc.wait()
    assert not (out / "routes" / "001.json").exists() and not (out / "summary.json").exists()
    result_of(autopilot(suite, out, "--resume"))
    assert scores(out) == scores(whole)


def test_two_slices_merged_equal_the_whole_suite(whole, suite, tmp_path):
    result_of(autopilot(suite, tmp_path / "a", "--routes", "0:1"))
    result_of(autopilot(suite, tmp_path / "b", "--routes", "1:"))
    doc = result_of(run("--merge", tmp_path / "a", tmp_path / "b", "-o", tmp_path / "m"))
    assert doc["complete"] and doc["routes"] == 2
    assert scores(tmp_path / "m") == scores(whole)


def test_resume_skips_finished_routes(whole, suite, tmp_path):
    out = tmp_path / "again"
    result_of(autopilot(suite, out, "--routes", "0:1"))
    before = (out / "routes" / "000.json").read_text()
    result_of(autopilot(suite, out, "--resume"))
    assert (out / "routes" / "000.json").read_text() == before  # not driven again
    assert scores(out) == scores(whole)


def bad_suite(tmp_path, edit, name: str) -> Path:
    data = json.loads(write_tiny_suite(tmp_path / "ok.json").read_text())
    edit(data)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def test_bad_input_is_one_line_and_writes_nothing(suite, tmp_path, monkeypatch):
    from php_cli.model import shipped

    monkeypatch.setattr(shipped, "shipped_path", lambda: tmp_path / "models" / "php-small.pt")  # a checkout without it
    out = tmp_path / "out"
    cases = [
        (["--agent", "autopilot", "--suite", "medium"], "medium: no such suite file"),
        (["--agent", "autopilot", "--suite", bad_suite(tmp_path, lambda d: d["routes"][0].pop("seed"), "a")], "'seed'"),
        (["--agent", "autopilot", "--suite", bad_suite(tmp_path, lambda d: d["routes"][1]["lanes"].append(10**6), "b")],
         "lane 1000000 does not exist"),
        (["--agent", "autopilot", "--suite", bad_suite(tmp_path, lambda d: d["routes"][0].update(town="nowhere"), "c")],
         "unknown town 'nowhere'"),
        (["--agent", "php", "--suite", suite], "no --checkpoint given and the shipped model is not there"),
        (["--agent", "php", "--checkpoint", tmp_path / "none.pt", "--suite", suite], "none.pt"),
        (["--agent", "flying", "--suite", suite], "--agent: unknown agent 'flying'"),
        (["--suite", suite], "--agent: missing"),
        (["--agent", "autopilot", "--suite", suite, "--routes", "5:9"], "--routes '5:9'"),
        (["--agent", "autopilot", "--suite", suite, "--agent-hz", "0"], "--agent-hz"),
        (["--agent", "autopilot", "--checkpoint", suite, "--suite", suite], "--checkpoint: only the php and e2e agents"),
        (["--agent", "privileged", "--min-score", "0.3", "--suite", suite], "--min-score: only the php agent"),
        (["--agent", "autopilot", "--min-score", "1.5", "--suite", suite], "--min-score"),
        (["--agent", "privileged", "--plan-fallback", "0.3", "--suite", suite], "--plan-fallback: only the php agent"),
        (["--agent", "php", "--plan-fallback", "0", "--suite", suite], "--plan-fallback: must lie strictly between"),
    ]  # fmt: skip
    for args, message in cases:
        one_error_line(run(*args, "-o", out), message)
        assert not out.exists(), args
    one_error_line(run("--agent", "autopilot", "--suite", suite), "-o/--output: missing")


def test_a_corrupt_checkpoint_is_refused(suite, tmp_path):
    ckpt = tmp_path / "model.pt"
    ckpt.write_bytes(b"not a checkpoint at all")
    one_error_line(run("--agent", "php", "--checkpoint", ckpt, "--suite", suite, "-o", tmp_path / "out"),
                   str(ckpt))  # fmt: skip
    assert not (tmp_path / "out").exists()
    line = json.dumps({"run": "r", "best": str(tmp_path / "gone.pt")}) + "\n"  # php train's line, stale
    one_error_line(run("--agent", "php", "--checkpoint", "-", "--suite", suite, "-o", tmp_path / "out", input=line),
                   "gone.pt")  # fmt: skip


def test_a_folder_holding_another_run_is_left_alone(whole, suite, tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    one_error_line(autopilot(suite, out), "not empty", "--resume", "--overwrite")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    # --resume of a run with another config
    one_error_line(run("--agent", "autopilot", "--suite", suite, "-o", whole, "--resume"), "another suite")
    assert scores(whole)["routes"] == 2


def test_merge_refuses_runs_of_different_suites(whole, tmp_path):
    other = write_tiny_suite(tmp_path / "one.json", n=1)
    result_of(run("--agent", "autopilot", "--suite", other, "-o", tmp_path / "x", *FAST))
    one_error_line(run("--merge", whole, tmp_path / "x", "-o", tmp_path / "m"), "cannot merge")
    assert not (tmp_path / "m").exists()
    one_error_line(run("--merge", whole), "-o/--output")


def test_open_loop_without_a_checkpoint_takes_the_shipped_model_and_says_when_it_is_missing(tmp_path, monkeypatch):
    from php_cli.model import shipped

    monkeypatch.setattr(shipped, "shipped_path", lambda: tmp_path / "models" / "php-small.pt")
    one_error_line(run("--open-loop", tmp_path), "no --checkpoint given and the shipped model is not there")


def test_min_score_reaches_the_php_agents_predictor(tmp_path):
    from php_cli.evaluate.closed_loop import AgentSpec
    from php_cli.label.config import LabelConfig
    from php_cli.model.checkpoint import save_checkpoint
    from php_cli.model.inference import Predictor
    from php_cli.sensors.camera import CameraRig

    net = Predictor.untrained("tiny", LabelConfig())
    state = {"model": net.model.state_dict(), "model_config": net.config.to_dict(),
             "label_config": net.label_config.to_dict(), "camera_rig": CameraRig.default().to_dict()}  # fmt: skip
    ckpt = save_checkpoint(state, tmp_path / "best.pt")
    assert net.config.min_score == 0.5
    assert AgentSpec(kind="php", checkpoint=str(ckpt)).make().predictor.min_score == 0.5
    assert AgentSpec(kind="php", checkpoint=str(ckpt), min_score=0.2).make().predictor.min_score == 0.2


def test_an_output_under_a_file_is_one_error_line(suite, tmp_path):
    (tmp_path / "afile").write_text("")
    one_error_line(autopilot(suite, tmp_path / "afile" / "run"), "afile is a file, not a folder")
    assert (tmp_path / "afile").read_text() == ""


def test_an_output_in_an_unwritable_folder_is_one_error_line(suite, tmp_path, monkeypatch):
    ro = unwritable_folder(tmp_path / "ro", monkeypatch)
    try:
        one_error_line(autopilot(suite, ro / "run"), "cannot write in", "permission denied")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_resume_over_a_corrupt_route_record_is_one_line_naming_it(whole, suite, tmp_path):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(whole, out)
    record = out / "routes" / "000.json"
    for damage in ("{not json", '{"format": "something else"}'):
        record.write_text(damage)
        before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
        one_error_line(autopilot(suite, out, "--resume"), f"{record}: not", "delete it", "--overwrite")
        assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_a_device_that_is_not_there_is_one_line(suite, tmp_path, monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # a CPU-only torch
    one_error_line(run("--open-loop", tmp_path, "--checkpoint", "c.pt", "--device", "tpu"),
                   "--device: must be cpu, cuda, cuda:N or auto, not 'tpu'")  # fmt: skip
    one_error_line(run("--open-loop", tmp_path, "--checkpoint", "c.pt", "--device", "cuda:1"),
                   "--device cuda:1: no CUDA device is available")  # fmt: skip
    out = tmp_path / "out"
    one_error_line(run("--agent", "php", "--checkpoint", "c.pt", "--suite", suite, "-o", out, "--device", "cuda:1"),
                   "--device cuda:1: no CUDA device is available")  # fmt: skip
    assert not out.exists()


def test_open_loop_writes_its_report_to_the_output_folder(tmp_path):
    from php_cli.label.config import LabelConfig
    from php_cli.model.checkpoint import save_checkpoint
    from php_cli.model.inference import Predictor
    from php_cli.sensors.camera import CameraRig
    from tests.label.raw_fixture import write_raw

    raw = write_raw(tmp_path / "raw")
    assert CliRunner().invoke(cli, ["label", str(raw), "-o", str(tmp_path / "lab")]).exit_code == 0
    net = Predictor.untrained("tiny", LabelConfig())
    state = {"model": net.model.state_dict(), "model_config": net.config.to_dict(),
             "label_config": net.label_config.to_dict(), "camera_rig": CameraRig.default().to_dict()}  # fmt: skip
    ckpt = save_checkpoint(state, tmp_path / "best.pt")
    out = tmp_path / "open"
    args = ("--open-loop", tmp_path / "lab", "--checkpoint", ckpt, "--device", "cpu", "-o", out)
    result = run(*args)
    assert result.exit_code == 0, result.output
    line = json.loads(result.stdout)
    assert line["out"] == str(out) and line["report"] == str(out / "open_loop.json")
    report = json.loads((out / "open_loop.json").read_text())
    assert report == {k: v for k, v in line.items() if k not in ("out", "report")}
    one_error_line(run(*args), f"{out}: not empty; use --overwrite")
    assert run(*args, "--overwrite").exit_code == 0


def test_run_files_are_written_with_the_users_umask(suite, tmp_path):
    out = tmp_path / "run"
    old = os.umask(0o027)
    try:
        result_of(autopilot(suite, out, "--routes", "0:1"))
    finally:
        os.umask(old)
    modes = {str(p.relative_to(out)): p.stat().st_mode & 0o777 for p in out.rglob("*") if p.is_file()}
    assert {"run.json", "routes/000.json", "summary.json"} <= set(modes)
    assert modes == dict.fromkeys(modes, 0o640), modes  # not mkstemp's 0600


def test_the_php_agent_reads_its_checkpoint_once(suite, tmp_path, monkeypatch):
    # the run's identity (size and hash) and the network both come from one read of the file
    import builtins
    import io

    from php_cli.label.config import LabelConfig
    from php_cli.model.checkpoint import save_checkpoint
    from php_cli.model.inference import Predictor
    from php_cli.sensors.camera import CameraRig

    net = Predictor.untrained("tiny", LabelConfig())
    state = {"model": net.model.state_dict(), "model_config": net.config.to_dict(),
             "label_config": net.label_config.to_dict(), "camera_rig": CameraRig.default(width=64, height=48).to_dict()}  # fmt: skip
    ckpt = save_checkpoint(state, tmp_path / "best.pt")
    opened = []
    for module in (builtins, io):
        real = module.open

        def counting(file, *args, real=real, **kwargs):
            if isinstance(file, (str, os.PathLike)) and Path(file).resolve() == ckpt.resolve():
                opened.append(args[0] if args else kwargs.get("mode", "r"))
            return real(file, *args, **kwargs)

        monkeypatch.setattr(module, "open", counting)
    out = tmp_path / "run"
    doc = result_of(run("--agent", "php", "--checkpoint", ckpt, "--suite", suite, "--routes", "0:1", "-o", out,
                        "--device", "cpu", *FAST))  # fmt: skip
    assert doc["routes"] == 1 and opened == ["rb"]
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["checkpoint"]["bytes"] == ckpt.stat().st_size
