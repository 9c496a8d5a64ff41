"""php train: the summary line, stdin, and every bad input as a one-line Error, exit 2, nothing written."""

from __future__ import annotations

import json
import os
import shutil

import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from tests.cli.helpers import one_error_line
from tests.cli.places import unwritable_folder
from tests.label.raw_fixture import write_raw

TINY = ["--preset", "tiny", "--steps", "1", "--batch-size", "2", "--device", "cpu"]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("train-data")
    raw = write_raw(root / "raw")
    runner = CliRunner()
    for name, extra in (("lab", []), ("lab10", ["--nd", "10", "--np", "10"]), ("strip", ["--set", "occupancy=strip"])):
        r = runner.invoke(cli, ["label", str(raw), "-o", str(root / name), *extra])
        assert r.exit_code == 0, r.output
    return root


def run(*args, input=None):
    return CliRunner().invoke(cli, ["train", *map(str, args)], input=input)


def error_after_bars(result, *words):
    """One ``Error:`` line, the last of stderr, on a line of its own after any progress bar (closed first)."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.stderr and result.stdout == "", result.output
    assert result.stderr.count("Error: ") == 1, result.stderr
    before, _, line = result.stderr.rstrip("\n").rpartition("Error: ")
    assert before == "" or before.endswith(("\n", "\r")), repr(result.stderr)  # not glued onto a bar
    assert "\n" not in line and "\r" not in line, repr(line)
    for w in words:
        assert w in line, (w, line)


def test_trains_one_step_from_stdin_and_prints_one_json_line(data, tmp_path):
    out = tmp_path / "run"
    label_line = json.dumps({"out": str(data / "lab10"), "frames": 3})
    r = run("-", "-o", out, *TINY, input=label_line + "\n")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    assert doc["run"] == str(out) and doc["best"] == str(out / "best.pt") and doc["steps"] == 1
    assert {"last.pt", "best.pt", "metrics.jsonl", "config.json", "curves.png"} <= {p.name for p in out.iterdir()}
    config = json.loads((out / "config.json").read_text())
    assert config["model_config"]["nd"] == 10 and config["model_config"]["np"] == 10  # sized from the labels
    assert config["label_config"]["nd"] == 10


def test_a_raw_dataset_is_refused(data, tmp_path):
    out = tmp_path / "run"
    one_error_line(run(data / "raw", "-o", out, *TINY), str(data / "raw"), "labelled")
    assert not out.exists()


def test_datasets_with_other_double_edge_sizes_are_refused(data, tmp_path):
    out = tmp_path / "run"
    fit = f"does not fit {data / 'lab10'}: N_d x N_p 10x10 vs the network's 30x20"
    one_error_line(run(data / "lab", data / "lab10", "-o", out, *TINY), f"the network for {data / 'lab'}: {fit}")
    one_error_line(run(data / "lab", "--val", data / "lab10", "-o", out, *TINY), fit)  # the validation set too
    one_error_line(run(data / "lab", "-o", out, *TINY, "--set", "cameras=front,top"), "no camera(s) top, which")
    assert not out.exists()


def test_datasets_with_other_occupancy_labels_are_refused(data, tmp_path):
    out = tmp_path / "run"
    other = f"{data / 'strip'}: is labelled with occupancy='strip', {data / 'lab'} with 'section'"
    one_error_line(run(data / "lab", data / "strip", "-o", out, *TINY), other)
    one_error_line(run(data / "lab", "--val", data / "strip", "-o", out, *TINY), other)
    assert not out.exists()
    assert run(data / "strip", "-o", out, *TINY).exit_code == 0  # one label, either kind, trains


@pytest.mark.parametrize(
    "args, words",
    [
        (["--preset", "huge"], ["--preset", "huge"]),
        (["--set", "model.no_such_field=3"], ["no_such_field"]),
        (["--set", "no_such_key=3"], ["no_such_key"]),
        (["--lr", "abc"], ["--lr"]),
        (["--set", "model.embed_dim=30"], ["embed_dim"]),
    ],
)
def test_bad_options_are_one_line_errors(data, tmp_path, args, words):
    out = tmp_path / "run"
    one_error_line(run(data / "lab10", "-o", out, "--steps", "1", *args), *words)
    assert not out.exists()


def test_resume_refuses_a_corrupt_or_truncated_checkpoint_and_changes_nothing(data, tmp_path):
    out = tmp_path / "run"
    assert run(data / "lab10", "-o", out, *TINY).exit_code == 0
    good = (out / "last.pt").read_bytes()
    for damaged in (b"not a checkpoint", good[: len(good) // 2]):
        (out / "last.pt").write_bytes(damaged)
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        one_error_line(run(data / "lab10", "-o", out, *TINY, "--resume"), "last.pt")
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_resume_refuses_a_checkpoint_of_other_double_edge_sizes(data, tmp_path):
    out = tmp_path / "run"
    assert run(data / "lab10", "-o", out, *TINY).exit_code == 0
    one_error_line(run(data / "lab", "-o", out, *TINY, "--resume"), "10x10", "30x20")


def test_a_non_empty_run_folder_needs_overwrite(data, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    one_error_line(run(data / "lab10", "-o", out, *TINY), "--overwrite")
    assert (out / "notes.txt").read_text() == "keep me"


def _weights(path):
    import torch

    state = torch.load(path, map_location="cpu", weights_only=True)["model"]
    # batch-norm statistics move with the batch whatever the learning rate: parameters only
    return {k: v for k, v in state.items() if "running_" not in k and "num_batches" not in k}


def test_init_starts_the_run_from_the_checkpoints_weights(data, tmp_path):
    first = tmp_path / "first"
    assert run(data / "lab10", "-o", first, *TINY, "--warmup-steps", "0").exit_code == 0
    # another seed, and a learning rate so small that one step moves no weight measurably:
    # what the fine-tuned run holds after its step is where it started
    tuned, scratch = tmp_path / "tuned", tmp_path / "scratch"
    slow = ["--seed", "5", "--lr", "1e-12", "--warmup-steps", "0"]
    r = run(data / "lab10", "-o", tuned, *TINY, *slow, "--init", first / "last.pt")
    assert r.exit_code == 0, r.output
    assert run(data / "lab10", "-o", scratch, *TINY, *slow).exit_code == 0
    a, b, c = _weights(first / "last.pt"), _weights(tuned / "last.pt"), _weights(scratch / "last.pt")
    assert max(float((a[k].float() - b[k].float()).abs().max()) for k in a) < 1e-6
    assert max(float((a[k].float() - c[k].float()).abs().max()) for k in a) > 1e-3  # seed 5 from scratch differs
    assert json.loads((tuned / "config.json").read_text())["train_config"]["init"] == str(first / "last.pt")


def test_init_refuses_a_bad_or_unfitting_checkpoint_and_writes_nothing(data, tmp_path):
    first = tmp_path / "first"
    assert run(data / "lab10", "-o", first, *TINY).exit_code == 0
    bad = tmp_path / "bad.pt"
    bad.write_bytes((first / "last.pt").read_bytes()[:1000])
    out = tmp_path / "run"
    one_error_line(run(data / "lab10", "-o", out, *TINY, "--init", bad), str(bad), "truncated")
    one_error_line(run(data / "lab", "-o", out, *TINY, "--init", first / "last.pt"), "10x10", "30x20")
    one_error_line(run(data / "lab10", "-o", out, *TINY, "--no-hef", "--init", first / "last.pt"), "hef on")
    one_error_line(run(data / "lab10", "-o", out, *TINY, "--init", tmp_path / "none.pt"), "none.pt", "no such")
    assert not out.exists()


def _files(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_resume_with_another_setting_is_refused_naming_the_key(data, tmp_path):
    out = tmp_path / "run"
    assert run(data / "lab10", "-o", out, *TINY).exit_code == 0
    before = _files(out)
    for args, key in (
        (["--set", "lr=0.01"], "lr"),
        (["--preset", "small"], "preset"),
        (["--seed", "7"], "seed"),
        (["--set", "model.loss.plan=2"], "model.loss.plan"),
        (["--no-tgp"], "model.tgp"),  # the flag is short for --set model.tgp=false
    ):
        r = run(data / "lab10", "-o", out, *TINY, *args, "--resume")
        one_error_line(r, str(out / "config.json"), f"the run has {key} = ", "--steps")
        assert _files(out) == before
    # what may change: the length of the run, logging, saving, threads, the device
    r = run(data / "lab10", "-o", out, *TINY, "--steps", "2", "--log-every", "1", "--checkpoint-every", "5",
            "--workers", "1", "--resume")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["steps"] == 2


def test_resume_on_other_frames_is_refused(data, tmp_path):
    out = tmp_path / "run"
    assert run(data / "lab10", "-o", out, *TINY, "--limit", "4").exit_code == 0
    before = _files(out)
    error_after_bars(run(data / "lab10", "-o", out, *TINY, "--resume"), "datasets", "(4 frames)", "--limit")
    error_after_bars(run(data / "lab10", "-o", out, *TINY, "--limit", "4", "--val", data / "lab10", "--resume"),
                   "val_dataset", "--val")  # fmt: skip
    assert _files(out) == before


def _damage(shard, how):
    if how == "deleted":
        shard.unlink()
    elif how == "garbage":
        shard.write_bytes(b"this is not a parquet file" * 40)
    elif how == "truncated":
        shard.write_bytes(shard.read_bytes()[: shard.stat().st_size // 2])
    else:
        shard.write_bytes(b"")


@pytest.mark.parametrize(
    "how, where",
    [("deleted", "lab"), ("garbage", "lab"), ("truncated", "lab"), ("empty", "lab"), ("garbage", "raw"),
     ("garbage", "val"), ("truncated", "val")],
)  # fmt: skip
def test_a_damaged_shard_is_an_error_after_the_bar_and_no_run_folder(data, tmp_path, how, where):
    """Every frame is read before the run folder exists; the decode bar ends before the error line."""
    shutil.copytree(data / "raw", tmp_path / "raw")
    shutil.copytree(data / "lab10", tmp_path / "lab10")  # finds its raw dataset at ../raw
    shard = tmp_path / ("raw" if where == "raw" else "lab10") / "data" / "shard-00000.parquet"
    _damage(shard, how)
    out = tmp_path / "run"
    if where == "val":
        r = run(data / "lab10", "--val", tmp_path / "lab10", "-o", out, *TINY)
    else:
        r = run(tmp_path / "lab10", "-o", out, *TINY)
    error_after_bars(r, str(shard))
    assert not out.exists()


def test_a_non_finite_number_is_refused_before_anything_is_written(data, tmp_path):
    out = tmp_path / "run"
    config = tmp_path / "train.json"
    config.write_text('{"grad_clip": NaN}')
    for args, where in (
        (["--set", "weight_decay=NaN"], "--set weight_decay"),
        (["--lr", "inf"], "--lr"),
        (["--set", "model.loss.plan=Infinity"], "--set model.loss.plan"),
        (["--config", config], f"{config}: grad_clip"),
    ):
        one_error_line(run(data / "lab10", "-o", out, *TINY, *args), f"{where}: must be a finite number")
        assert not out.exists()


def test_train_config_validate_refuses_non_finite_numbers_by_key():
    from php_cli.dataset.config_io import ConfigError
    from php_cli.model.config import ModelConfig
    from php_cli.train.loop import TrainConfig

    with pytest.raises(ConfigError) as e:
        TrainConfig(weight_decay=float("nan")).validate()
    assert e.value.key == "weight_decay"
    model = ModelConfig()
    model.loss.plan = float("inf")
    with pytest.raises(ConfigError) as e:
        TrainConfig(model=model).validate()
    assert e.value.key == "model.loss.plan"


def test_an_output_under_a_file_is_one_error_line(data, tmp_path):
    (tmp_path / "afile").write_text("")
    one_error_line(run(data / "lab10", "-o", tmp_path / "afile" / "run", *TINY), "afile is a file, not a folder")
    assert (tmp_path / "afile").read_text() == ""


def test_an_output_in_an_unwritable_folder_is_one_error_line(data, tmp_path, monkeypatch):
    ro = unwritable_folder(tmp_path / "ro", monkeypatch)
    try:
        one_error_line(run(data / "lab10", "-o", ro / "run", *TINY), "cannot write in", "permission denied")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_a_cuda_device_that_is_not_there_is_one_line(data, tmp_path, monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # a CPU-only torch
    out = tmp_path / "run"
    one_error_line(run(data / "lab10", "-o", out, *TINY, "--device", "cuda:1"), "--device cuda:1: no CUDA device")
    one_error_line(run(data / "lab10", "-o", out, *TINY, "--device", "tpu"), "--device: must be cpu, cuda, cuda:N")
    assert not out.exists()


def test_checkpoint_every_and_log_every_zero_name_their_own_option(data, tmp_path):
    out = tmp_path / "run"
    one_error_line(
        run(data / "lab10", "-o", out, *TINY, "--checkpoint-every", "0"), "--checkpoint-every: must be at least 1"
    )
    one_error_line(run(data / "lab10", "-o", out, *TINY, "--log-every", "0"), "--log-every: must be at least 1")
    assert not out.exists()


def test_init_with_weights_that_do_not_fit_their_config_writes_nothing(data, tmp_path):
    import torch

    first = tmp_path / "first"
    assert run(data / "lab10", "-o", first, *TINY).exit_code == 0
    state = torch.load(first / "last.pt", map_location="cpu", weights_only=True)
    state["model"].pop(next(iter(state["model"])))  # a weight missing: they no longer fit the network
    bad = tmp_path / "bad.pt"
    torch.save(state, bad)
    out = tmp_path / "run"
    error_after_bars(run(data / "lab10", "-o", out, *TINY, "--init", bad), str(bad), "do not fit")
    assert not out.exists()


def test_run_files_are_written_with_the_users_umask(data, tmp_path):
    out = tmp_path / "run"
    old = os.umask(0o027)
    try:
        r = run(data / "lab10", "--val", data / "lab10", "-o", out, *TINY)
    finally:
        os.umask(old)
    assert r.exit_code == 0, r.output
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
    assert {"best.pt", "last.pt", "config.json"} <= set(modes)
    assert modes == dict.fromkeys(modes, 0o640), modes  # not mkstemp's 0600


def test_hef_and_tgp_are_the_models_own_and_the_flags_set_them(data, tmp_path):
    from php_cli.model.checkpoint import load_checkpoint
    from php_cli.train.loop import TrainConfig

    assert not hasattr(TrainConfig(), "hef") and not hasattr(TrainConfig(), "tgp")  # one place: ModelConfig
    out = tmp_path / "run"
    r = run(data / "lab10", "-o", out, *TINY, "--no-hef", "--set", "model.tgp=false", "--set", "model.hef=true")
    assert r.exit_code == 0, r.output
    model = load_checkpoint(out / "last.pt")["model_config"]
    assert (model["hef"], model["tgp"]) == (False, False)  # a flag given overrides --set, as every flag does
    train_config = json.loads((out / "config.json").read_text())["train_config"]
    assert "hef" not in train_config and train_config["model"]["hef"] is False


def test_a_run_whose_config_has_the_old_top_level_hef_and_tgp_resumes(data, tmp_path):
    # config.json of runs made before hef / tgp were the model's alone held them beside model.hef / model.tgp
    out = tmp_path / "run"
    assert run(data / "lab10", "-o", out, *TINY).exit_code == 0
    doc = json.loads((out / "config.json").read_text())
    doc["train_config"].update(hef=True, tgp=True)
    (out / "config.json").write_text(json.dumps(doc))
    r = run(data / "lab10", "-o", out, *TINY, "--steps", "2", "--resume")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["steps"] == 2


def test_in_a_log_the_step_bar_is_whole_lines_not_a_carriage_return_stream(data, tmp_path, monkeypatch):
    import functools

    from php_cli import progress
    from php_cli.train import loop

    monkeypatch.setattr(loop, "progress_bar", functools.partial(progress.progress_bar, period=0.0))
    out = tmp_path / "run"
    r = run(data / "lab10", "-o", out, "--preset", "tiny", "--steps", "3", "--batch-size", "2", "--device", "cpu")
    assert r.exit_code == 0, r.output
    lines = [line for line in r.stderr.splitlines() if line.startswith("train:")]
    assert "\r" not in r.stderr
    assert lines and "3/3" in lines[-1], r.stderr  # the bar's end is a line of its own
