"""php merge: one JSON line on success; one ``Error:`` line, exit code 2 and no output on failure."""

from __future__ import annotations

import json

import pyarrow as pa
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.dataset.reader import Dataset
from php_cli.dataset.writer import DatasetWriter

SCHEMA = pa.schema([pa.field("speed", pa.float32(), metadata={"unit": "m/s", "description": "ego speed"})])


def make(root, episodes, kind="raw"):
    w = DatasetWriter(root, kind, SCHEMA, {"fps": 2, "config": {}})
    for i, (town, seed) in enumerate(episodes):
        key = {"episode_index": i, "town": town, "seed": seed}
        w.write_episode(key, pa.table({"speed": pa.array([float(seed)] * 2, pa.float32())}))
    w.finalize()
    return root


def run(*args):
    return CliRunner().invoke(cli, ["merge", *map(str, args)])


def test_merge(tmp_path):
    a = make(tmp_path / "a", [("town02", 0)])
    b = make(tmp_path / "b", [("town01", 0), ("town01", 3)])
    out = tmp_path / "out"
    result = run(a, b, "-o", out)
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == {
        "path": str(out),
        "kind": "raw",
        "episodes": 3,
        "frames": 6,
        "shards": 1,
        "sources": 2,
    }
    assert result.stdout.count("\n") == 1
    eps = Dataset(out).episodes.to_pylist()
    assert [(e["episode_index"], e["town"], e["seed"]) for e in eps] == [
        (0, "town01", 0),
        (1, "town01", 3),
        (2, "town02", 0),
    ]


def test_non_empty_output_needs_overwrite(tmp_path):
    a = make(tmp_path / "a", [("town02", 0)])
    b = make(tmp_path / "b", [("town01", 0)])
    result = run(a, "-o", b)
    assert result.exit_code == 2
    assert result.stderr.startswith(f"Error: {b}: folder is not empty")
    result = run(a, "-o", b, "--overwrite")
    assert result.exit_code == 0
    assert Dataset(b).episodes.column("town").to_pylist() == ["town02"]


def test_errors_are_one_line_and_leave_no_output(tmp_path):
    a = make(tmp_path / "a", [("town02", 0)])
    dup = make(tmp_path / "dup", [("town02", 0)])
    lab = make(tmp_path / "lab", [("town03", 0)], kind="labelled")
    cases = [
        ((a, dup), f"Error: {dup}: episode {{'town': 'town02', 'seed': 0}} is also in {a}\n"),
        ((a, lab), f"Error: {lab}: is a labelled dataset, {a} is raw\n"),
        ((a, tmp_path / "missing"), f"Error: {tmp_path / 'missing'}: no such folder\n"),
    ]
    for sources, message in cases:
        result = run(*sources, "-o", tmp_path / "out")
        assert result.exit_code == 2
        assert result.stderr == message
        assert result.stdout == ""
        assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "dup", "lab"]


def test_version_mismatch(tmp_path):
    a = make(tmp_path / "a", [("town02", 0)])
    b = make(tmp_path / "b", [("town01", 0)])
    info_path = b / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["format_version"] = "0.9"
    info_path.write_text(json.dumps(info))
    result = run(a, b, "-o", tmp_path / "out")
    assert result.exit_code == 2
    assert result.stderr.startswith(f"Error: {info_path}: format version 0.9 is not readable")
    assert result.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_needs_sources_and_output(tmp_path):
    assert run("-o", tmp_path / "out").exit_code == 2
    assert run(tmp_path).exit_code == 2


def test_help_has_an_example():
    result = CliRunner().invoke(cli, ["merge", "--help"])
    assert result.exit_code == 0 and "Example:" in result.output and "php merge raw-part0" in result.output


def test_labelled_datasets_are_refused_because_each_names_its_own_raw_dataset(tmp_path):
    a = make(tmp_path / "a", [("town02", 0)], kind="labelled")
    b = make(tmp_path / "b", [("town03", 0)], kind="labelled")
    result = run(a, b, "-o", tmp_path / "out")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.startswith(f"Error: {a}: is a labelled dataset") and "php label RAW" in result.stderr
    assert result.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()
