"""php label: the summary line, stdin, flags and config, and every bad input as exit 2 with nothing written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from php_cli.cli.main import COMMANDS, cli
from php_cli.dataset.format import shard_path
from php_cli.label.dataset import staging_path
from php_cli.label.reader import LabelledDataset
from tests.label.raw_fixture import EPISODES, write_raw

FRAMES = sum(n for _, _, n in EPISODES)
SUMMARY_KEYS = ["out", "frames", "seconds", "mean_lanes_per_frame", "plan_fraction", "occupied_fraction"]


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    return write_raw(tmp_path_factory.mktemp("raw") / "raw")


def run(*args, input=None):
    return CliRunner().invoke(cli, ["label", *map(str, args)], input=input)


def summary_of(result) -> dict:
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    assert list(doc) == SUMMARY_KEYS
    return doc


def test_label_then_info(raw, tmp_path):
    out = tmp_path / "lab"
    doc = summary_of(run(raw, "-o", out))
    assert doc["out"] == str(out) and doc["frames"] == FRAMES
    assert doc["mean_lanes_per_frame"] > 0 and 0 < doc["plan_fraction"] < 1 and 0 < doc["occupied_fraction"] < 1
    info = CliRunner().invoke(cli, ["info", str(out), "--json"])
    assert info.exit_code == 0, info.output
    report = json.loads(info.stdout)
    assert (
        report["kind"] == "labelled"
        and report["frames"]
        == FRAMES
        == json.loads(CliRunner().invoke(cli, ["info", str(raw), "--json"]).stdout)["frames"]
    )


def test_relabel_with_nd_np_and_flags(raw, tmp_path):
    out = tmp_path / "small"
    doc = summary_of(run(raw, "-o", out, "--nd", 10, "--np", 10, "--bev-range", "-10,-15,30,15", "--plan-distance", 25))
    assert doc["frames"] == FRAMES
    ds = LabelledDataset(out)
    assert (ds.config.nd, ds.config.np, ds.config.bev_range, ds.config.plan_distance) == (
        10,
        10,
        (-10.0, -15.0, 30.0, 15.0),
        25.0,
    )
    assert ds.frame(0)["label"].points.shape == (10, 10, 2)


def test_config_file_with_a_flag_over_it(raw, tmp_path):
    config = tmp_path / "label.json"
    config.write_text(json.dumps({"nd": 12, "np": 8, "plan_distance": 30}))
    summary_of(run(raw, "-o", tmp_path / "lab", "--config", config, "--np", 6))
    cfg = LabelledDataset(tmp_path / "lab").config
    assert (cfg.nd, cfg.np, cfg.plan_distance) == (12, 6, 30.0)


def test_stdin_path(raw, tmp_path):
    doc = summary_of(run("-", "-o", tmp_path / "lab", input=f"{raw}\n"))
    assert doc["frames"] == FRAMES


def test_stdin_json_line_of_gen_data(raw, tmp_path):
    line = json.dumps({"out": str(raw), "episodes": 3, "frames": FRAMES, "seconds": 1.0})
    doc = summary_of(run("-", "-o", tmp_path / "lab", "--workers", 1, input=line + "\n"))
    assert doc["frames"] == FRAMES


def test_resume_and_overwrite(raw, tmp_path):
    out = tmp_path / "lab"
    summary_of(run(raw, "-o", out, "--nd", 8))
    assert summary_of(run(raw, "-o", out, "--nd", 8, "--resume"))["frames"] == FRAMES  # nothing left to do
    summary_of(run(raw, "-o", out, "--overwrite"))
    assert LabelledDataset(out).config.nd == 30


def corrupt_copy(raw: Path, tmp_path: Path) -> Path:
    root = Path(shutil.copytree(raw, tmp_path / "corrupt"))
    path = shard_path(root, 1)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    return root


def truncated_copy(raw: Path, tmp_path: Path) -> Path:
    root = Path(shutil.copytree(raw, tmp_path / "truncated"))
    path = shard_path(root, 2)
    path.write_bytes(path.read_bytes()[:-100])
    return root


def version_copy(raw: Path, tmp_path: Path) -> Path:
    root = Path(shutil.copytree(raw, tmp_path / "v2"))
    info = json.loads((root / "meta/info.json").read_text())
    info["format_version"] = "2.0"
    (root / "meta/info.json").write_text(json.dumps(info))
    return root


def labelled_copy(raw: Path, tmp_path: Path) -> Path:
    summary_of(run(raw, "-o", tmp_path / "already"))
    return tmp_path / "already"


BAD = {
    "labelled input": (labelled_copy, [], None, "not a raw one"),
    "random folder": (lambda raw, tmp: tmp / "random", [], None, "not a dataset"),
    "missing folder": (lambda raw, tmp: tmp / "nope", [], None, "no such folder"),
    "version mismatch": (version_copy, [], None, "format version 2.0 is not readable"),
    "corrupt shard": (corrupt_copy, [], None, "shard-00001.parquet"),
    "truncated shard": (truncated_copy, [], None, "shard-00002.parquet"),
    "empty bev range": (None, ["--bev-range", "10,-30,0,30"], None, "Error: --bev-range: is empty: x in [10.0, 0.0]"),
    "malformed bev range": (None, ["--bev-range", "-20,-30,40"], None, "Error: --bev-range: must be 4 values, not 3"),
    "bev range not numbers": (None, ["--bev-range", "a,b,c,d"], None, "Error: --bev-range: must be a number, not 'a'"),
    "odd np": (None, ["--np", "7"], None, "Error: --np: must be an even integer >= 4"),
    "np below 4": (None, ["--np", "2"], None, "Error: --np: must be an even integer >= 4"),
    "nd below 1": (None, ["--nd", "0"], None, "Error: --nd: must be an integer >= 1"),
    "nd not a number": (None, ["--nd", "many"], None, "Error: --nd: must be a number, not 'many'"),
    "empty stdin": ("-", [], "", "stdin is empty"),
    "stdin json without out": ("-", [], '{"frames": 3}\n', 'no "out"'),
    "resume with overwrite": (
        None,
        ["--resume", "--overwrite"],
        None,
        "Error: --resume: cannot be combined with overwrite",
    ),
    "config not json": (None, ["--config", "{tmp}/bad.json"], None, "not valid JSON"),
    "config unknown key": (
        None,
        ["--config", "{tmp}/unknown.json"],
        None,
        "unknown.json: unknown key 'lanes'; known keys: ",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_exits_2_and_writes_nothing(case, raw, tmp_path):
    source, flags, stdin, message = BAD[case]
    (tmp_path / "random").mkdir()
    (tmp_path / "random" / "notes.txt").write_text("hello")
    (tmp_path / "bad.json").write_text("{nd: 3")
    (tmp_path / "unknown.json").write_text('{"lanes": 3}')
    if source is None:
        source = raw
    elif callable(source):
        source = source(raw, tmp_path)
    out = tmp_path / "out"
    result = run(source, "-o", out, *[f.format(tmp=tmp_path) for f in flags], input=stdin)
    assert result.exit_code == 2, result.output
    assert result.stdout == ""
    assert result.stderr.startswith("Error: ") and result.stderr.count("\n") == 1, result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.output
    assert not out.exists() and not staging_path(out).exists()


def test_info_and_label_agree_on_a_deleted_sidecar(raw, tmp_path):
    root = Path(shutil.copytree(raw, tmp_path / "no-sidecar"))
    (root / "data" / "_shard-00000.episodes.json").unlink()
    expected = f"Error: {root / 'data' / '_shard-00000.episodes.json'}: shard sidecar is missing"
    info = CliRunner().invoke(cli, ["info", str(root)])
    labelled = run(root, "-o", tmp_path / "out")
    for result in (info, labelled):
        assert result.exit_code == 2, result.output
        assert result.stderr.startswith(expected) and result.stderr.count("\n") == 1, result.stderr
        assert result.stdout == ""
    assert not (tmp_path / "out").exists() and not staging_path(tmp_path / "out").exists()


def test_non_empty_output_is_left_untouched(raw, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    result = run(raw, "-o", out)
    assert result.exit_code == 2
    assert (
        result.stderr
        == f"Error: {out}: folder is not empty (use --overwrite to replace it or --resume to continue it)\n"
    )
    assert [p.name for p in out.iterdir()] == ["keep.txt"] and (out / "keep.txt").read_text() == "mine"
    result = run(raw, "-o", out, "--resume")  # not a labelled dataset: refused, untouched
    assert result.exit_code == 2 and result.stderr.startswith("Error: ")
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_output_inside_the_raw_dataset_is_refused(raw):
    result = run(raw, "-o", raw / "labels")
    assert result.exit_code == 2 and "inside the raw dataset" in result.stderr
    assert not (raw / "labels").exists()


def test_help_has_an_example():
    result = CliRunner().invoke(cli, ["label", "--help"])
    assert result.exit_code == 0 and "Example:" in result.output and "php label raw -o labelled" in result.output


@pytest.mark.skipif("gen-data" not in COMMANDS, reason="php gen-data is not built yet")
def test_gen_data_piped_into_label(tmp_path):
    raw = tmp_path / "raw"
    gen = CliRunner().invoke(
        cli, ["gen-data", "--towns", "suburb,roundabout_town", "--episodes", "2", "--frames", "2", "--image-size", "32",
              "-o", str(raw)],
    )  # fmt: skip
    assert gen.exit_code == 0, gen.output
    doc = summary_of(run("-", "-o", tmp_path / "lab", input=gen.stdout))
    frames = json.loads(gen.stdout.splitlines()[-1])["frames"]
    assert doc["frames"] == frames > 0
    ds = LabelledDataset(tmp_path / "lab")
    frame = ds.frame(0)
    assert frame["images"]["front"].shape == (32, 32, 3) and frame["label"].num_valid > 0
    assert ds.cameras is not None and ds.cameras.names == ["front", "left", "right", "back"]


def test_php_view_draws_a_labelled_frame(raw, tmp_path):
    import cv2

    summary_of(run(raw, "-o", tmp_path / "lab"))
    png = tmp_path / "frame.png"
    result = CliRunner().invoke(cli, ["view", str(tmp_path / "lab"), "--episode", "0", "--frame", "1", "-o", str(png)])
    assert result.exit_code == 0, result.output
    image = cv2.imread(str(png))
    assert image is not None and image.shape[1] > 4 * 200  # four cameras over four BEV panels

    # --topdown-size sizes the BEV panels (it used to be ignored here); --metres is refused
    from php_cli.label.view import render_labelled_frame

    small = CliRunner().invoke(cli, ["view", str(tmp_path / "lab"), "--frame", "1", "--topdown-size", "150",
                                     "-o", str(png)])  # fmt: skip
    assert small.exit_code == 0, small.output
    assert cv2.imread(str(png)).shape[:2] == render_labelled_frame(tmp_path / "lab", 0, 1, panel=150).shape[:2]
    assert cv2.imread(str(png)).shape[:2] != image.shape[:2]
    png.unlink()
    refused = CliRunner().invoke(cli, ["view", str(tmp_path / "lab"), "--metres", "40", "-o", str(png)])
    assert refused.exit_code == 2 and refused.stdout == "" and not png.exists()
    assert refused.stderr.startswith(f"Error: --metres: {tmp_path / 'lab'} is a labelled dataset; its BEV panels span")
    assert refused.stderr.count("\n") == 1
