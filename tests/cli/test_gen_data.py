"""php gen-data: one JSON line; reproducible content for any worker count, part split or resume;
one ``Error:`` line, exit code 2 and nothing written for bad input."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.dataset.reader import Dataset
from php_cli.gen import run as gen_run
from php_cli.gen.config import GenConfig
from php_cli.gen.schema import RAW_FRAME_SCHEMA
from tests.cli.helpers import one_error_line

SMALL = ["--towns", "figure8,roundabout_town", "--episodes", "2", "--frames", "3", "--image-size", "32"]


def gen(*args):
    return CliRunner().invoke(cli, ["gen-data", *map(str, args)])


def content(root: Path, by_key: bool = False) -> pa.Table:
    """All frames sorted by (episode_index, frame_index), or by (town, seed, frame_index) without the index."""
    table = Dataset(root).table()
    if by_key:
        return table.drop_columns(["episode_index"]).sort_by([("town", "ascending"), ("seed", "ascending"),
                                                              ("frame_index", "ascending")])  # fmt: skip
    return table.sort_by([("episode_index", "ascending"), ("frame_index", "ascending")])


@pytest.fixture(scope="module")
def d1(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen") / "d1"
    result = gen(*SMALL, "-o", out)
    assert result.exit_code == 0, result.output
    return out, result


def test_writes_a_valid_raw_dataset(d1):
    out, result = d1
    assert result.stdout.count("\n") == 1
    summary = json.loads(result.stdout)
    assert summary["out"] == str(out)
    assert (summary["episodes"], summary["frames"], summary["generated"], summary["skipped"]) == (2, 6, 2, 0)
    assert summary["seconds"] > 0 and summary["short_episodes"] == [] and summary["empty_episodes"] == []
    info = CliRunner().invoke(cli, ["info", str(out), "--json"])
    assert info.exit_code == 0, info.output
    report = json.loads(info.stdout)
    assert (report["episodes"], report["frames"], report["kind"]) == (2, 6, "raw")
    # Every shard reads with plain pyarrow: sidecars and temp files are "_"/"."-prefixed, which it skips.
    table = pads.dataset(str(out / "data")).to_table()
    assert table.num_rows == 6 and table.schema.names == RAW_FRAME_SCHEMA.names

    ds = Dataset(out)
    assert ds.info["fps"] == 2 and ds.info["towns"] == ["figure8", "roundabout_town"]
    assert [c["name"] for c in ds.info["cameras"]["cameras"]] == ["front", "left", "right", "back"]
    assert ds.info["cameras"]["cameras"][0]["intrinsics"][0][2] == pytest.approx(15.5)
    assert ds.info["image_format"] == "jpg" and ds.info["key_fields"] == ["town", "seed"]
    cfg = GenConfig.from_dict(ds.info["config"])
    assert (cfg.towns, cfg.episodes, cfg.frames, cfg.image_size) == (["figure8", "roundabout_town"], 2, 3, (32, 32))
    assert len(cfg.weathers) == 13 and sorted(ds.info["weathers"]) == sorted({k["weather"] for _, k in _keys(ds)})
    episodes = ds.episodes.to_pylist()
    assert [(e["episode_index"], e["town"], e["seed"], e["frames"]) for e in episodes] == [
        (0, "figure8", 0, 3),
        (1, "roundabout_town", 1, 3),
    ]
    assert all(e["route_length"] > 100 and e["weather"] in cfg.weathers for e in episodes)
    frame = ds.read_frame(1, 2)
    image = cv2.imdecode(np.frombuffer(frame["image.back"], np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (32, 32, 3)
    assert pq.read_schema(ds.shard_paths()[0]).field("ego.speed").metadata[b"unit"] == b"m/s"


def _keys(ds: Dataset):
    return [(i, ds.episode_key(i)) for i in ds.episode_indexes()]


def test_same_seed_same_content_with_any_worker_count(d1, tmp_path):
    out, _ = d1
    result = gen(*SMALL, "-o", tmp_path / "d2", "--workers", "2")
    assert result.exit_code == 0, result.output
    assert content(tmp_path / "d2").equals(content(out))
    assert Dataset(tmp_path / "d2").episodes.equals(Dataset(out).episodes)
    assert gen(*SMALL, "-o", tmp_path / "d3", "--seed", "1").exit_code == 0
    assert not content(tmp_path / "d3").equals(content(out))


def test_parts_merge_into_the_whole(d1, tmp_path):
    out, _ = d1
    parts = []
    for i in range(2):
        part = tmp_path / f"part{i}"
        result = gen(*SMALL, "-o", part, "--num-shards", 2, "--shard-index", i)
        assert result.exit_code == 0, result.output
        assert json.loads(result.stdout)["episodes"] == 1
        assert Dataset(part).episode_indexes() == [i]
        parts.append(part)
    merged = CliRunner().invoke(cli, ["merge", *map(str, parts), "-o", str(tmp_path / "merged")])
    assert merged.exit_code == 0, merged.output
    assert content(tmp_path / "merged", by_key=True).equals(content(out, by_key=True))
    assert Dataset(tmp_path / "merged").info["config"] == Dataset(out).info["config"]


# ``php gen-data`` in a child process that SIGKILLs itself at one fixed point of the writing: after
# shard 0 is finished (renamed and its sidecar written) and shard 1 renamed, just before shard 1's
# sidecar would be written. A kill from outside would land wherever the child happens to be.
KILLED_GEN_DATA = """
import os, signal, sys
from php_cli.cli.main import cli
from php_cli.dataset import writer
write_json = writer.atomic_write_json
def write_or_die(path, obj):
    if path.name == "_shard-00001.episodes.json":
        os.kill(os.getpid(), signal.SIGKILL)
    write_json(path, obj)
writer.atomic_write_json = write_or_die
cli.main(sys.argv[1:], prog_name="php")
"""


def test_killed_run_resumes_to_the_same_content(tmp_path):
    args = ["--towns", "figure8,roundabout_town", "--episodes", "6", "--frames", "3", "--image-size", "32"]
    whole = tmp_path / "whole"
    assert gen(*args, "-o", whole).exit_code == 0
    out = tmp_path / "killed"
    cmd = [sys.executable, "-c", KILLED_GEN_DATA, "gen-data", *args, "-o", str(out), "--max-shard-mb", "0.000001"]
    proc = subprocess.run(cmd, capture_output=True, timeout=600)  # a guard against a hang only
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    # One episode per shard (a 1-byte bound): shard 0 finished, shard 1 renamed without its sidecar.
    assert not (out / "meta" / "info.json").exists()
    names = sorted(p.name for p in (out / "data").iterdir())
    assert names == ["_shard-00000.episodes.json", "shard-00000.parquet", "shard-00001.parquet"]
    side = json.loads((out / "data" / "_shard-00000.episodes.json").read_text())
    assert pq.read_metadata(out / "data" / "shard-00000.parquet").num_rows == side["rows"] == 3
    assert gen(*args, "-o", out).exit_code == 2  # not empty: needs --resume
    result = gen(*args, "-o", out, "--resume")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert (summary["skipped"], summary["generated"], summary["episodes"]) == (1, 5, 6)
    assert content(out).equals(content(whole))
    again = gen(*args, "-o", out, "--resume")
    assert json.loads(again.stdout)["skipped"] == 6 and content(out).equals(content(whole))
    changed = gen(*args[:-1], "64", "-o", out, "--resume")
    assert changed.exit_code == 2
    assert changed.stderr == f"Error: {out}: cannot resume: it was generated with image_size [32, 32], not [64, 64]\n"


def test_resume_with_more_episodes_extends_the_run(d1, tmp_path):
    out, _ = d1
    small = [a if a != "2" else "1" for a in SMALL]  # --episodes 1
    assert gen(*small, "-o", tmp_path / "d").exit_code == 0
    result = gen(*SMALL, "-o", tmp_path / "d", "--resume")
    assert json.loads(result.stdout)["skipped"] == 1
    assert content(tmp_path / "d").equals(content(out))


def test_config_file_and_explicit_flags(tmp_path):
    config = tmp_path / "gen.json"
    config.write_text(json.dumps({"towns": ["roundabout_town"], "episodes": 1, "frames": 5, "image-size": "32x24",
                                  "weathers": "ClearNoon,WetNoon", "traffic": {"max_cars": 5}}))  # fmt: skip
    result = gen(
        "--config", config, "--frames", 2, "--set", "traffic.max_cars=7", "--set", "frames=4", "-o", tmp_path / "d"
    )
    assert result.exit_code == 0, result.output
    ds = Dataset(tmp_path / "d")
    assert len(ds) == 2  # the flag wins over --set and the file
    cfg = GenConfig.from_dict(ds.info["config"])
    assert (cfg.towns, cfg.frames, cfg.image_size, cfg.traffic.max_cars) == (["roundabout_town"], 2, (32, 24), 7)
    assert cfg.weathers == ["ClearNoon", "WetNoon"]


def test_overwrite_replaces_a_dataset(d1, tmp_path):
    out = tmp_path / "d"
    small = ["--towns", "figure8", "--episodes", "1", "--frames", "1", "--image-size", "32"]
    assert gen(*small, "-o", out).exit_code == 0
    result = gen(*small, "--frames", "2", "-o", out, "--overwrite")
    assert result.exit_code == 0, result.output
    assert len(Dataset(out)) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


@pytest.fixture
def no_simulation(monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("an episode was simulated")

    monkeypatch.setattr(gen_run, "generate_episode", boom)


def test_bad_input_is_one_error_line_and_writes_nothing(tmp_path, no_simulation):
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text('{"frames": 3,')
    listed = tmp_path / "list.json"
    listed.write_text("[1, 2]")
    unknown_key = tmp_path / "unknown.json"
    unknown_key.write_text('{"frame": 3}')
    bad_value = tmp_path / "bad.json"
    bad_value.write_text('{"traffic": {"max_cars": "many"}}')
    out = tmp_path / "out"
    cases = [
        (["--towns", "figure8,atlantis"], "--towns: unknown town 'atlantis'; valid towns: highway, motorway, "),
        (["--weathers", "Sunny"], "--weathers: unknown weather 'Sunny'; valid weathers: ClearNoon, CloudyNoon, "),
        (["--frames", "0"], "--frames: must be positive, not 0"),
        (["--episodes", "-2"], "--episodes: must be positive, not -2"),
        (["--fps", "0"], "--fps: must be positive, not 0.0"),
        (["--fps", "3"], "--fps: 3.0: 1/fps must be a whole number of 0.1 s physics steps"),
        (["--image-size", "0x32"], "--image-size: must be positive, not 0x32"),
        (["--image-size", "big"], "--image-size: 'big' is not W or WxH"),
        (["--num-shards", "2", "--shard-index", "2"], "--shard-index: 2 is not in 0..1"),
        (["--resume", "--overwrite"], "--resume: cannot be combined with overwrite"),
        (["--config", corrupt], f"{corrupt}: not valid JSON (Expecting property name enclosed in double quotes"),
        (["--config", listed], f"{listed}: not a JSON object"),
        (["--config", unknown_key], f"{unknown_key}: unknown key 'frame'; known keys: "),
        (["--config", bad_value], f"{bad_value}: traffic.max_cars: must be a number, not 'many'"),
        (["--config", tmp_path / "missing.json"], f"{tmp_path / 'missing.json'}: cannot read the config file"),
        (["--set", "traffic.max_carz=3"], "--set: unknown key 'traffic.max_carz'; known keys: clear_after, "),
        (["--set", "pedestrians=maybe"], "--set pedestrians: must be true or false, not 'maybe'"),
        (["--set", "traffic.max_cars=NaN"], "--set traffic.max_cars: must be a whole number, not nan"),
        (["--set", "traffic.max_cars=Infinity"], "--set traffic.max_cars: must be a whole number, not inf"),
        (["--config", bad_value, "--set", "traffic.radius=-"], f"{bad_value}: traffic.max_cars: must be a number"),
        (["--workers", "0"], "--workers: must be at least 1, not 0"),
        (["--workers", "two"], "--workers: must be a number, not 'two'"),
    ]
    for args, message in cases:
        assert one_error_line(gen(*args, "-o", out)).startswith(message), args
        assert not out.exists()
    missing = gen("--frames", "2")
    assert missing.exit_code == 2 and missing.stderr == "Error: -o/--output: missing; name the output dataset folder\n"


def test_non_empty_output_needs_overwrite_or_resume(tmp_path, no_simulation):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    for flags, message in [
        ([], f"Error: {out}: folder is not empty (use --overwrite to replace it or --resume to continue it)\n"),
        (["--overwrite"], f"Error: {out}: is not empty and holds no dataset; refusing to replace or continue it\n"),
    ]:
        result = gen(*SMALL, "-o", out, *flags)
        assert result.exit_code == 2
        assert result.stderr == message
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]


def test_help_has_an_example():
    result = CliRunner().invoke(cli, ["gen-data", "--help"])
    assert result.exit_code == 0
    assert "Example:" in result.output and "--max-shard-mb" not in result.output
