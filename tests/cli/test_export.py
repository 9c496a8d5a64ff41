"""php export: documents on stdout or in a folder, a real checkpoint, stdin, and bad input as one Error line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.export import read_double_edges
from php_cli.label.config import LabelConfig
from php_cli.model.checkpoint import save_checkpoint
from php_cli.sensors.camera import CameraRig
from tests.cli.helpers import one_error_line
from tests.cli.places import unwritable_folder
from tests.export.helpers import build_datasets

ROOT = Path(__file__).parents[2]


def run(*args, input=None):
    return CliRunner().invoke(cli, ["export", *map(str, args)], input=input)


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> tuple[Path, Path]:
    return build_datasets(tmp_path_factory.mktemp("export"))


@pytest.fixture(scope="module")
def raw(datasets) -> Path:
    return datasets[0]


@pytest.fixture(scope="module")
def labelled(datasets) -> Path:
    return datasets[1]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A real checkpoint of an untrained tiny network for the default label config."""
    from php_cli.model.inference import Predictor

    net = Predictor.untrained("tiny", LabelConfig())
    state = {
        "model": net.model.state_dict(),
        "model_config": net.config.to_dict(),
        "label_config": net.label_config.to_dict(),
        "camera_rig": CameraRig.default().to_dict(),
    }
    return save_checkpoint(state, tmp_path_factory.mktemp("ckpt") / "best.pt")


def test_ground_truth_to_stdout_is_json_lines_only(labelled):
    result = run(labelled, "--ground-truth", "-o", "-", "--episodes", "1")
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == 4 and [json.loads(s)["frame"]["frame_index"] for s in lines] == [0, 1, 2, 3]


def test_without_checkpoint_the_shipped_model_predicts(labelled, checkpoint, tmp_path, monkeypatch):
    from php_cli.model import shipped

    monkeypatch.setattr(shipped, "shipped_path", lambda: checkpoint)
    result = run(labelled, "-o", "-", "--episodes", "1")
    assert result.exit_code == 0, result.output
    docs = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(docs) == 4 and {d["frame"]["checkpoint"] for d in docs} == {str(checkpoint)}
    assert all(d["trajectory"] is not None for d in docs)  # predictions, through the interpreter


def test_predictions_with_a_real_checkpoint_from_stdin(labelled, checkpoint, tmp_path):
    out = tmp_path / "out"
    line = json.dumps({"run": str(checkpoint.parent), "best": str(checkpoint), "last": "x"})
    result = run(labelled, "--checkpoint", "-", "-o", out, "--frames", "0", "--min-score", "0", input=line + "\n")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert (summary["out"], summary["frames"], summary["format"], summary["source"]) == (
        str(out),
        2,
        "json",
        "prediction",
    )
    frames = read_double_edges(out)
    # --min-score 0 keeps every query: all N_d = 30 double-edges, each with a trajectory
    assert [f.key for f in frames] == [(0, 0), (1, 0)]
    assert all(f.label.num_valid == 30 and f.trajectory is not None and f.ground_truth is not None for f in frames)
    assert frames[0].frame["checkpoint"] == str(checkpoint)


def test_shell_pipe_into_head_prints_one_line(labelled):
    # The export writes more than a pipe holds; head closes it after one line: no traceback, exit 0.
    cmd = f"{sys.executable} -m php_cli export {labelled} --ground-truth -o - | head -1; exit ${{PIPESTATUS[0]}}"
    done = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    lines = done.stdout.splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["frame"] == {
        **json.loads(lines[0])["frame"],
        "episode_index": 0,
        "frame_index": 0,
        "source": "ground_truth",
    }


def test_bad_input_is_one_error_line_and_writes_nothing(raw, labelled, checkpoint, tmp_path, monkeypatch):
    from php_cli.model import shipped

    monkeypatch.setattr(shipped, "shipped_path", lambda: tmp_path / "models" / "php-small.pt")  # a checkout without it
    out = tmp_path / "out"
    cases = [
        ([raw, "--ground-truth", "-o", out], f"{raw}: is a raw dataset; the ground truth needs a labelled one (php label)"),
        ([labelled, "--ground-truth", "--episodes", "7", "-o", out], f"{labelled}: no episode 7 (episodes: 0..1)"),
        ([labelled, "--ground-truth", "--frames", "0,9", "-o", out], f"{labelled}: episode 0 has 3 frames (0..2), not frame 9"),
        ([labelled, "--checkpoint", tmp_path / "no.pt", "-o", out], f"{tmp_path / 'no.pt'}: no such checkpoint file"),
        ([labelled, "--ground-truth", "--episodes", "x", "-o", out], "--episodes: 'x' is not a list of indexes >= 0 like 0,2,5..7"),
        ([labelled, "-o", out], f"{tmp_path / 'models' / 'php-small.pt'}: no --checkpoint given and the shipped model is not there; give --checkpoint CKPT"),
        ([labelled, "--ground-truth", "--checkpoint", tmp_path / "no.pt", "-o", out], "--ground-truth and --checkpoint: the labels or a network's predictions, not both"),
        ([labelled, "--ground-truth", "--format", "json", "-o", "-"], "-o -: stdout takes --format jsonl; name an output folder for --format json"),
        ([labelled, "--ground-truth", "--png", "-o", "-"], "-o -: --png needs an output folder"),
        ([labelled, "--ground-truth", "--format", "xml", "-o", out], "--format: must be one of json, jsonl, not 'xml'"),
        ([labelled, "--ground-truth", "--min-score", "2", "-o", out], "--min-score: must be in [0, 1], not 2.0"),
        ([labelled, "--ground-truth", "--device", "tpu", "-o", out], "--device: must be cpu, cuda, cuda:N or auto, not 'tpu'"),
    ]  # fmt: skip
    for args, message in cases:
        one_error_line(run(*args), whole=message)
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(checkpoint.read_bytes()[:100])
    result = run(labelled, "--checkpoint", corrupt, "-o", out)
    assert result.exit_code == 2 and result.stderr.startswith(f"Error: {corrupt}: not a readable checkpoint")
    # a checkpoint for N_d = 10 against a dataset labelled with N_d = 30
    from php_cli.model.inference import Predictor

    small = Predictor.untrained("tiny", LabelConfig(nd=10))
    state = {"model": small.model.state_dict(), "model_config": small.config.to_dict(),
             "label_config": small.label_config.to_dict()}  # fmt: skip
    other = save_checkpoint(state, tmp_path / "nd10.pt")
    result = run(labelled, "--checkpoint", other, "-o", out)
    assert result.exit_code == 2 and result.stderr.startswith(f"Error: {other}: does not fit {labelled}: N_d x N_p")
    assert result.stderr.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corrupt.pt", "nd10.pt"]
    out.mkdir()
    (out / "x").write_text("")
    one_error_line(
        run(labelled, "--ground-truth", "-o", out), whole=f"{out}: is not empty; add --overwrite to replace it"
    )
    assert [p.name for p in out.iterdir()] == ["x"]


def test_an_output_under_a_file_is_one_error_line(labelled, tmp_path):
    (tmp_path / "afile").write_text("")
    out = tmp_path / "afile" / "x"
    one_error_line(
        run(labelled, "--ground-truth", "-o", out),
        whole=f"-o/--output {out}: {tmp_path / 'afile'} is a file, not a folder",
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_an_output_in_an_unwritable_folder_is_one_error_line(labelled, tmp_path, monkeypatch):
    ro = unwritable_folder(tmp_path / "ro", monkeypatch)
    try:
        one_error_line(
            run(labelled, "--ground-truth", "-o", ro / "x"),
            whole=f"-o/--output {ro / 'x'}: cannot write in {ro} (permission denied)",
        )
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_a_cuda_device_that_is_not_there_is_one_line(labelled, checkpoint, tmp_path, monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # a CPU-only torch
    out = tmp_path / "out"
    one_error_line(run(labelled, "--checkpoint", checkpoint, "-o", out, "--device", "cuda:1"),
                   whole="--device cuda:1: no CUDA device is available here; use --device cpu or auto")  # fmt: skip
    assert not out.exists()


def test_the_staging_folder_of_a_killed_export_is_removed_by_the_next(labelled, tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # a process that no longer runs, as a killed export
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        out = tmp_path / "x-json"
        stale = [tmp_path / f".x-json.tmp-{gone.pid}", tmp_path / f".x-json.old-{gone.pid}"]
        busy = tmp_path / f".x-json.tmp-{alive.pid}"  # an export still running
        for folder in (*stale, busy):
            folder.mkdir()
            (folder / "episode-00000-frame-00000.json").write_text("{")
        r = run(labelled, "--ground-truth", "--episodes", "0", "-o", out)
        assert r.exit_code == 0, r.output
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, busy.name])
    finally:
        alive.kill()
        alive.wait()


def test_dash_reads_the_dataset_from_stdin(labelled, checkpoint):
    line = json.dumps({"out": str(labelled), "frames": 6}) + "\n"  # php label's line
    result = run("-", "--ground-truth", "--episodes", "0", "-o", "-", input=line)
    assert result.exit_code == 0, result.output
    assert {json.loads(doc)["frame"]["dataset"] for doc in result.stdout.splitlines()} == {str(labelled)}
    one_error_line(run("-", "--checkpoint", "-", "-o", "-", input=line),
                   whole="DATASET and --checkpoint: only one of them can be - (stdin holds one line to read)")  # fmt: skip


def test_timestamps_are_rounded_to_the_frame_period(labelled, monkeypatch):
    from php_cli.export.run import frame_time
    from php_cli.export.source import ExportSource

    assert frame_time(sum([0.1] * 10), 10.0) == 1.0 and frame_time(0.1 + 0.2, 10.0) == 0.3
    assert frame_time(0.7000000000000001, 2.0) == 0.7  # off the 0.5 s grid: to the microsecond
    read = ExportSource.read

    def summed(self, *args, **kwargs):  # timestamps as a sum of steps reads them: 0.9999999999999999
        batch = read(self, *args, **kwargs)
        for m in batch.meta:
            m["timestamp"] = m["timestamp"] * (1 - 1e-16)
        return batch

    monkeypatch.setattr(ExportSource, "read", summed)
    result = run(labelled, "--ground-truth", "--episodes", "0", "-o", "-")
    assert result.exit_code == 0, result.output
    assert '"timestamp": 0.9999' not in result.stdout
    assert [json.loads(doc)["frame"]["timestamp"] for doc in result.stdout.splitlines()] == [0.0, 0.5, 1.0]
