"""A php eval run folder: the checkpoint read once, records first and the summary derived from them alone."""

from __future__ import annotations

import hashlib
import json

import pytest

from php_cli.evaluate import closed_loop as cl
from php_cli.evaluate import run_folder as rf
from php_cli.evaluate.suites import load_suite
from php_cli.model.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from php_cli.world.traffic import TrafficConfig
from tests.evaluate.suite_helpers import write_tiny_suite

FAST = cl.EvalConfig(timeout_per_m=0.001, traffic=TrafficConfig(density=0.0), pedestrians=False)


def test_read_checkpoint_gives_the_state_and_the_identity_of_one_read(tmp_path):
    import torch

    path = save_checkpoint({"model": {"w": torch.ones(3)}, "model_config": {}, "label_config": {}}, tmp_path / "c.pt")
    state, identity = rf.read_checkpoint(str(path))
    data = path.read_bytes()
    assert identity == {
        "path": str(path.resolve()),
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest()[:16],
    }
    assert torch.equal(state["model"]["w"], load_checkpoint(path)["model"]["w"])
    (tmp_path / "bad.pt").write_bytes(data[:50])
    with pytest.raises(CheckpointError, match="bad.pt: not a readable checkpoint"):
        rf.read_checkpoint(str(tmp_path / "bad.pt"))


@pytest.fixture(scope="module")
def driven(tmp_path_factory):
    """The tiny suite's two routes driven by the autopilot into a run folder (no summary yet)."""
    suite = load_suite(str(write_tiny_suite(tmp_path_factory.mktemp("suite") / "tiny.json")))
    out = tmp_path_factory.mktemp("run") / "run"
    identity = rf.run_identity(suite, cl.AgentSpec("autopilot"), FAST, None)
    assert rf.check_output(out, identity, resume=False, overwrite=False) is False
    rf.start_run(out, identity, replace=False)
    cl.evaluate(suite, [0, 1], out, spec=cl.AgentSpec("autopilot"), config=FAST, progress=False)
    return out, identity


def test_the_summary_is_a_function_of_run_json_and_the_records_alone(driven, tmp_path):
    out, identity = driven
    records = rf.load_records(out)
    assert sorted(records) == [0, 1] and json.loads((out / "run.json").read_text()) == identity
    summary = rf.write_summary(out, identity, records)
    assert json.loads((out / "summary.json").read_text()) == summary
    # the records moved elsewhere, with run.json, give the same summary
    copy = tmp_path / "copy"
    rf.start_run(copy, rf.read_run(out), replace=False)
    for rec in records.values():
        rf.write_record(copy, rec)
    assert rf.summary_of(rf.read_run(copy), rf.load_records(copy)) == summary
    assert list(summary)[:6] == list(rf.SUMMARY_KEYS) and summary["routes"] == 2
    assert rf.table(summary, "t").splitlines()[0] == "t" and "all" in rf.table(summary, "t")


def test_resume_and_merge_refuse_another_run_and_a_damaged_record(driven, tmp_path):
    out, identity = driven
    assert rf.check_output(out, identity, resume=True, overwrite=False) is False
    other = {**identity, "config": {**identity["config"], "dt": 0.05}}
    with pytest.raises(rf.RunFolderError, match="holds a run of another suite, agent, checkpoint or config"):
        rf.check_output(out, other, resume=True, overwrite=False)
    with pytest.raises(rf.RunFolderError, match="not empty; use --resume"):
        rf.check_output(out, identity, resume=False, overwrite=False)
    assert rf.check_output(out, identity, resume=False, overwrite=True) is True
    merged = rf.merge_runs([out], tmp_path / "m", overwrite=False)
    assert merged["routes"] == 2 and rf.load_records(tmp_path / "m") == rf.load_records(out)
    with pytest.raises(rf.RunFolderError, match="must not be one of the folders merged"):
        rf.merge_runs([out], out, overwrite=True)


def test_clean_temporaries_drops_half_written_records_of_both_namings(tmp_path):
    routes = tmp_path / "routes"
    routes.mkdir()
    for name in ("000.json", ".001.json.tmp-123", ".002.json.k3j2.tmp"):
        (routes / name).write_text("{}")
    rf.clean_temporaries(tmp_path)
    assert [p.name for p in routes.iterdir()] == ["000.json"]
