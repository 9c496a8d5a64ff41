"""php info: summary, JSON, validation errors as one ``Error:`` line with exit code 2."""

from __future__ import annotations

import json

import pyarrow as pa
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.dataset.format import shard_path
from php_cli.dataset.writer import DatasetWriter

SCHEMA = pa.schema([pa.field("speed", pa.float32(), metadata={"unit": "m/s", "description": "ego speed"})])


def make(root, episodes=(("town01", 0), ("town02", 1)), kind="raw"):
    w = DatasetWriter(root, kind, SCHEMA, {"fps": 2, "config": {}}, max_shard_bytes=1)
    for i, (town, seed) in enumerate(episodes):
        key = {"episode_index": i, "town": town, "seed": seed, "weather": "ClearNoon"}
        w.write_episode(key, pa.table({"speed": pa.array([1.0, 2.0, 3.0], pa.float32())}))
    w.finalize()
    return root


def run(*args):
    return CliRunner().invoke(cli, ["info", *map(str, args)])


def test_summary(tmp_path):
    root = make(tmp_path / "raw")
    result = run(root)
    assert result.exit_code == 0, result.output
    size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    assert result.stdout == (
        f"path:           {root}\n"
        "kind:           raw\n"
        "format version: 1.0\n"
        "episodes:       2\n"
        "frames:         6\n"
        "shards:         2\n"
        "fps:            2\n"
        "towns:          town01, town02\n"
        "weathers:       ClearNoon\n"
        f"size:           {size / 1e6:.1f} MB\n"
        "valid:          yes\n"
    )


def test_json(tmp_path):
    root = make(tmp_path / "raw")
    result = run(root, "--json")
    assert result.exit_code == 0
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    report = json.loads(lines[0])
    assert {
        "episodes",
        "frames",
        "towns",
        "weathers",
        "format_version",
        "kind",
        "size_bytes",
        "shards",
        "valid",
    } <= set(report)
    assert (report["episodes"], report["frames"], report["shards"], report["valid"]) == (2, 6, 2, True)
    assert report["towns"] == ["town01", "town02"] and report["kind"] == "raw"


def test_missing_folder(tmp_path):
    result = run(tmp_path / "nope")
    assert result.exit_code == 2
    assert result.stderr == f"Error: {tmp_path / 'nope'}: no such folder\n"
    assert result.stdout == ""


def test_not_a_dataset(tmp_path):
    result = run(tmp_path)
    assert result.exit_code == 2
    assert result.stderr == f"Error: {tmp_path}: not a dataset (no meta/info.json)\n"


def test_corrupt_shard(tmp_path):
    root = make(tmp_path / "raw")
    path = shard_path(root, 1)
    path.write_bytes(path.read_bytes()[:-40])
    result = run(root, "--json")
    assert result.exit_code == 2
    assert result.stderr.startswith(f"Error: {path}: not readable as Parquet")
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.output


def test_version_mismatch(tmp_path):
    root = make(tmp_path / "raw")
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["format_version"] = "3.1"
    info_path.write_text(json.dumps(info))
    result = run(root)
    assert result.exit_code == 2
    assert result.stderr.startswith(f"Error: {info_path}: format version 3.1 is not readable")
    assert result.stderr.count("\n") == 1


def test_older_minor_warns_on_stderr(tmp_path, monkeypatch):
    from php_cli.dataset import format as fmt

    root = make(tmp_path / "raw")
    monkeypatch.setattr(fmt, "FORMAT_VERSION", "1.4")
    result = run(root, "--json")
    assert result.exit_code == 0
    assert json.loads(result.stdout)["valid"] is True
    assert result.stderr.startswith("Warning: ") and "older format version 1.0" in result.stderr


def test_help_has_an_example():
    result = CliRunner().invoke(cli, ["info", "--help"])
    assert result.exit_code == 0 and "Example:" in result.output and "php info raw" in result.output


def test_a_deleted_sidecar_makes_the_dataset_invalid(tmp_path):
    root = make(tmp_path / "raw")
    (root / "data" / "_shard-00001.episodes.json").unlink()
    result = run(root)
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr == (
        f"Error: {root / 'data' / '_shard-00001.episodes.json'}: shard sidecar is missing "
        "(the shard is unfinished or the sidecar was deleted)\n"
    )


def test_a_sidecar_that_disagrees_with_the_meta_is_named(tmp_path):
    root = make(tmp_path / "raw")
    side = root / "data" / "_shard-00000.episodes.json"
    doc = json.loads(side.read_text())
    doc["episodes"][0]["row_stop"] = 2  # the meta says rows 0:3
    side.write_text(json.dumps(doc))
    result = run(root)
    assert result.exit_code == 2
    assert result.stderr == f"Error: {side}: its episodes and row ranges differ from meta/episodes.parquet\n"


def test_output_writes_the_report_to_a_file(tmp_path):
    root = make(tmp_path / "raw")
    result = run(root, "-o", tmp_path / "report.json")
    assert result.exit_code == 0
    assert result.stdout == f"{tmp_path / 'report.json'}\n"
    report = json.loads((tmp_path / "report.json").read_text())
    assert (report["episodes"], report["frames"], report["valid"]) == (2, 6, True)


def test_dash_reads_the_dataset_from_stdin(tmp_path):
    root = make(tmp_path / "raw")
    for line in (f"{root}\n", json.dumps({"out": str(root), "frames": 6}) + "\n"):  # a path, php gen-data's line
        result = CliRunner().invoke(cli, ["info", "-", "--json"], input=line)
        assert result.exit_code == 0, result.output
        assert json.loads(result.stdout)["path"] == str(root)
    result = CliRunner().invoke(cli, ["info", "-"], input="")
    assert result.exit_code == 2 and result.stderr.startswith("Error: stdin is empty"), result.output
