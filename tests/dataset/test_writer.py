"""Writer: round trip, shard rollover, crash and resume, overwrite, refusals."""

from __future__ import annotations

import gc
import json
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from dataset_helpers import INFO, PLAN, SCHEMA, episode_table, key_of, same_columns, sorted_frames, write_dataset

from php_cli.dataset.format import DatasetError, shard_path, sidecar_path, staging_path
from php_cli.dataset.reader import Dataset, validate
from php_cli.dataset.writer import DatasetWriter

SMALL = 20000  # bytes: two or three test episodes per shard


def _shards(root):
    return sorted(p.name for p in (root / "data").glob("shard-*.parquet"))


def test_round_trip(tmp_path):
    root = tmp_path / "raw"
    info = write_dataset(root)
    ds = Dataset(root)
    assert ds.info == json.loads((root / "meta" / "info.json").read_text()) == info
    assert info["kind"] == "raw" and info["format_version"] == "1.0" and info["fps"] == 2
    assert info["towns"] == ["town01", "town02", "town03"]
    assert info["weathers"] == ["ClearNoon", "WetSunset"]
    assert info["seeds"] == [0, 1, 2, 5]
    assert info["key_fields"] == ["town", "seed"]
    assert info["cameras"] == INFO["cameras"] and info["config"] == INFO["config"]
    tables = [episode_table(t, s) for t, s in PLAN]
    assert info["counts"] == {"episodes": 7, "frames": sum(t.num_rows for t in tables), "shards": 1}
    assert len(ds) == info["counts"]["frames"]
    assert list(info["features"])[:4] == ["episode_index", "frame_index", "image.front", "speed"]
    assert info["features"]["speed"] == {
        "dtype": "float32",
        "shape": [],
        "arrow_type": "float32",
        "description": "ego speed",
        "unit": "m/s",
    }
    assert info["features"]["scene.lanes.centre"]["shape"] == [None, None, 2]

    episodes = ds.episodes.to_pylist()
    assert [e["episode_index"] for e in episodes] == list(range(7))
    assert [(e["town"], e["seed"]) for e in episodes] == PLAN
    assert ds.episodes.column_names == [
        "episode_index",
        "town",
        "seed",
        "weather",
        "shard",
        "row_start",
        "row_stop",
        "frames",
    ]
    for (key, frames), (town, seed), expected in zip(ds.iter_episodes(), PLAN, tables, strict=True):
        assert key == key_of(key["episode_index"], town, seed)
        assert same_columns(frames.drop_columns(["episode_index", "frame_index"]), expected)
        assert frames.column("episode_index").to_pylist() == [key["episode_index"]] * expected.num_rows
        assert frames.column("frame_index").to_pylist() == list(range(expected.num_rows))
    row = ds.read_frame(3, 2)
    assert row["episode_index"] == 3 and row["frame_index"] == 2
    assert {k: v for k, v in row.items() if k not in ("episode_index", "frame_index")} == tables[3].slice(
        2, 1
    ).to_pylist()[0]
    assert ds.read_frame(3, 1, columns=["speed"]) == {"speed": tables[3].column("speed")[1].as_py()}
    assert validate(root)["valid"]


def test_info_matches_the_json_schema(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    from pathlib import Path

    schema = json.loads((Path(__file__).parents[2] / "schemas" / "dataset_info.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(write_dataset(tmp_path / "raw"), schema)


def test_two_runs_write_identical_shards(tmp_path):
    write_dataset(tmp_path / "a", max_shard_bytes=SMALL)
    write_dataset(tmp_path / "b", max_shard_bytes=SMALL)
    names = _shards(tmp_path / "a")
    assert names == _shards(tmp_path / "b") and len(names) > 1
    for name in names:
        assert (tmp_path / "a" / "data" / name).read_bytes() == (tmp_path / "b" / "data" / name).read_bytes()
    assert pq.read_table(tmp_path / "a" / "meta" / "episodes.parquet").equals(
        pq.read_table(tmp_path / "b" / "meta" / "episodes.parquet")
    )


@pytest.mark.parametrize("max_bytes", [1, SMALL])
def test_shards_roll_over_and_hold_whole_episodes(tmp_path, max_bytes):
    root = tmp_path / "raw"
    info = write_dataset(root, max_shard_bytes=max_bytes)
    ds = Dataset(root)
    episodes = ds.episodes.to_pylist()
    shards = sorted({e["shard"] for e in episodes})
    assert shards == list(range(info["counts"]["shards"])) and len(shards) > 1
    if max_bytes == 1:
        assert len(shards) == len(PLAN)
    else:
        assert len(shards) < len(PLAN)
    for s in shards:
        table = pq.read_table(shard_path(root, s))
        mine = [e for e in episodes if e["shard"] == s]
        assert set(table.column("episode_index").to_pylist()) == {e["episode_index"] for e in mine}
        assert table.num_rows == sum(e["frames"] for e in mine)
        if s != shards[-1]:
            assert shard_path(root, s).stat().st_size >= max_bytes
        side = json.loads(sidecar_path(root, s).read_text())
        assert [e["key"]["episode_index"] for e in side["episodes"]] == [e["episode_index"] for e in mine]
    assert validate(root)["shards"] == len(shards)


def test_crash_then_resume_equals_an_uninterrupted_run(tmp_path):
    whole, root = tmp_path / "whole", tmp_path / "raw"
    write_dataset(whole, max_shard_bytes=SMALL)

    w = DatasetWriter(root, "raw", SCHEMA, INFO, max_shard_bytes=SMALL)
    for i, (town, seed) in enumerate(PLAN[:5]):
        w.write_episode(key_of(i, town, seed), episode_table(town, seed))
    finished = w.done_keys()
    assert 0 < len(finished) < 5  # some episodes are in finished shards, some in the open one
    assert list((root / "data").glob(".shard-*.tmp-*"))  # the open shard, under a temporary name
    del w  # crash: no finalize
    gc.collect()
    (root / "data" / ".shard-00042.parquet.tmp-999").write_bytes(b"half a shard")
    orphan = shard_path(root, len(_shards(root)))  # renamed, but died before its sidecar
    shutil.copy(shard_path(root, 0), orphan)
    assert not (root / "meta" / "info.json").exists()
    with pytest.raises(DatasetError, match="not a dataset"):
        Dataset(root)

    w = DatasetWriter(root, "raw", SCHEMA, INFO, max_shard_bytes=SMALL, resume=True)
    assert w.done_keys() == finished
    assert not orphan.exists() and not list((root / "data").glob(".*"))
    todo = [(i, t, s) for i, (t, s) in enumerate(PLAN) if not w.is_done(key_of(i, t, s))]
    assert [i for i, _, _ in todo] == list(range(len(finished), len(PLAN)))
    for i, town, seed in todo:
        w.write_episode(key_of(i, town, seed), episode_table(town, seed))
    info = w.finalize()

    assert sorted_frames(root).equals(sorted_frames(whole))
    assert Dataset(root).episodes.equals(Dataset(whole).episodes)
    whole_info = json.loads((whole / "meta" / "info.json").read_text())
    assert {k: v for k, v in info.items() if k != "created"} == {k: v for k, v in whole_info.items() if k != "created"}
    assert validate(root)["valid"]


def test_resume_rewrites_a_shard_with_a_bad_sidecar(tmp_path):
    root = tmp_path / "raw"
    w = DatasetWriter(root, "raw", SCHEMA, INFO, max_shard_bytes=1)
    for i, (town, seed) in enumerate(PLAN[:3]):
        w.write_episode(key_of(i, town, seed), episode_table(town, seed))
    del w
    sidecar_path(root, 1).write_text("{not json")
    with pytest.warns(UserWarning, match="unreadable sidecar"):
        w = DatasetWriter(root, "raw", SCHEMA, INFO, max_shard_bytes=1, resume=True)
    assert [k["episode_index"] for k in w.done_keys()] == [0, 2]
    assert not shard_path(root, 1).exists()
    w.write_episode(key_of(1, *PLAN[1]), episode_table(*PLAN[1]))
    info = w.finalize()
    assert info["counts"]["shards"] == 3 and _shards(root) == [f"shard-{i:05d}.parquet" for i in range(3)]
    assert validate(root)["episodes"] == 3
    ds = Dataset(root)
    assert [e["shard"] for e in ds.episodes.to_pylist()] == [0, 2, 1]  # shards 2 and 3 renumbered to close the gap


def test_resume_a_finished_dataset_adds_episodes(tmp_path):
    root = tmp_path / "raw"
    write_dataset(root, PLAN[:3])
    w = DatasetWriter(root, "raw", SCHEMA, INFO, resume=True)
    assert len(w.done_keys()) == 3
    assert Dataset(root).num_episodes == 3  # untouched until finalize
    for i, (town, seed) in enumerate(PLAN[3:], start=3):
        w.write_episode(key_of(i, town, seed), episode_table(town, seed))
    w.finalize()
    assert Dataset(root).num_episodes == len(PLAN)
    assert sorted_frames(root).equals(sorted_frames(_whole(tmp_path)))


def _whole(tmp_path):
    write_dataset(tmp_path / "whole")
    return tmp_path / "whole"


def test_resume_refuses_another_kind_or_schema(tmp_path):
    root = tmp_path / "raw"
    write_dataset(root, PLAN[:2])
    with pytest.raises(DatasetError, match="is a raw dataset, not labelled"):
        DatasetWriter(root, "labelled", SCHEMA, INFO, resume=True)
    (root / "meta" / "info.json").unlink()
    other = pa.schema([pa.field("speed", pa.float64())])
    with pytest.raises(DatasetError, match=r"shard-00000.parquet: cannot resume: the shard has other columns"):
        DatasetWriter(root, "raw", other, INFO, resume=True)


def test_non_empty_output_is_refused(tmp_path):
    root = tmp_path / "raw"
    root.mkdir()
    (root / "notes.txt").write_text("keep me")
    with pytest.raises(DatasetError, match="folder is not empty") as e:
        DatasetWriter(root, "raw", SCHEMA, INFO)
    assert str(e.value).startswith(f"{root}: ")
    assert (root / "notes.txt").read_text() == "keep me"
    with pytest.raises(DatasetError, match="overwrite and resume exclude each other"):
        DatasetWriter(root, "raw", SCHEMA, INFO, overwrite=True, resume=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(DatasetError, match="not a folder"):
        DatasetWriter(tmp_path / "file", "raw", SCHEMA, INFO, overwrite=True)


def test_empty_output_folder_is_fine(tmp_path):
    (tmp_path / "raw").mkdir()
    write_dataset(tmp_path / "raw", PLAN[:1])
    assert validate(tmp_path / "raw")["episodes"] == 1


def test_overwrite_keeps_the_old_dataset_until_finalize(tmp_path):
    root = tmp_path / "raw"
    write_dataset(root, PLAN[:2])
    before = sorted_frames(root)

    w = DatasetWriter(root, "raw", SCHEMA, INFO, overwrite=True, max_shard_bytes=1)
    for i, (town, seed) in enumerate(PLAN[2:5]):
        w.write_episode(key_of(i, town, seed), episode_table(town, seed))
    del w  # crash before finalize
    gc.collect()
    assert validate(root)["episodes"] == 2
    assert sorted_frames(root).equals(before)
    assert [p.name for p in tmp_path.iterdir() if p.name != "raw"] == [".raw.partial"]

    write_dataset(root, PLAN[2:5], overwrite=True)
    assert validate(root)["episodes"] == 3
    assert [(e["town"], e["seed"]) for e in Dataset(root).episodes.to_pylist()] == PLAN[2:5]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".raw.old-")]


def test_atomic_resume_continues_the_staging_folder(tmp_path):
    root = tmp_path / "raw"
    w = DatasetWriter(root, "raw", SCHEMA, INFO, atomic=True, max_shard_bytes=1)
    for i, (town, seed) in enumerate(PLAN[:2]):
        w.write_episode(key_of(i, town, seed), episode_table(town, seed))
    w.abort(keep_staging=True)  # an interrupted run: its two finished shards stay staged
    assert not root.exists() and staging_path(root).is_dir()

    w = DatasetWriter(root, "raw", SCHEMA, INFO, atomic=True, resume=True, max_shard_bytes=1)
    assert [(k["town"], k["seed"]) for k in w.done_keys()] == PLAN[:2]
    w.write_episode(key_of(2, *PLAN[2]), episode_table(*PLAN[2]))
    w.finalize()
    assert validate(root)["episodes"] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["raw"]

    # a new run (no resume) starts over: what an abandoned run staged is removed first
    w = DatasetWriter(root, "raw", SCHEMA, INFO, overwrite=True, max_shard_bytes=1)
    w.write_episode(key_of(0, *PLAN[3]), episode_table(*PLAN[3]))
    w.abort(keep_staging=True)
    w = DatasetWriter(root, "raw", SCHEMA, INFO, overwrite=True)
    assert w.done_keys() == [] and list((staging_path(root) / "data").iterdir()) == []
    w.abort()
    assert validate(root)["episodes"] == 3 and not staging_path(root).exists()


def test_abort_removes_the_open_shard_and_the_temporary_folder(tmp_path):
    root = tmp_path / "raw"
    with DatasetWriter(root, "raw", SCHEMA, INFO) as w:
        w.write_episode(key_of(0, *PLAN[0]), episode_table(*PLAN[0]))
    assert list((root / "data").iterdir()) == []
    write_dataset(root, PLAN[:1], overwrite=True)
    with DatasetWriter(root, "raw", SCHEMA, INFO, overwrite=True) as w:
        w.write_episode(key_of(0, *PLAN[1]), episode_table(*PLAN[1]))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["raw"]
    assert validate(root)["episodes"] == 1


def test_write_episode_checks_keys_and_columns(tmp_path):
    w = DatasetWriter(tmp_path / "raw", "raw", SCHEMA, INFO)
    table = episode_table(*PLAN[0])
    w.write_episode(key_of(0, *PLAN[0]), table)
    with pytest.raises(ValueError, match="written twice"):
        w.write_episode(key_of(1, *PLAN[0]), table)
    with pytest.raises(ValueError, match="episode_index 0 is already used"):
        w.write_episode(key_of(0, *PLAN[1]), table)
    with pytest.raises(ValueError, match="lacks 'episode_index'"):
        w.write_episode({"town": "t", "seed": 9}, table)
    with pytest.raises(ValueError, match=r"lacks \['seed'\]"):
        w.write_episode({"episode_index": 5, "town": "t"}, table)
    with pytest.raises(ValueError, match="reserved"):
        w.write_episode({"episode_index": 5, "town": "t", "seed": 9, "frames": 3}, table)
    with pytest.raises(ValueError, match="column 'speed' is missing"):
        w.write_episode(key_of(5, "t", 9), table.drop_columns(["speed"]))
    with pytest.raises(ValueError, match="not in the schema"):
        w.write_episode(key_of(5, "t", 9), table.append_column("extra", pa.array(np.zeros(table.num_rows))))
    with pytest.raises(ValueError, match="column 'speed' is double"):
        w.write_episode(key_of(5, "t", 9), table.set_column(1, "speed", table.column("speed").cast(pa.float64())))
    with pytest.raises(ValueError, match="frame_index must run"):
        w.write_episode(
            key_of(5, "t", 9), table.append_column("frame_index", pa.array(np.zeros(table.num_rows, np.int64)))
        )
    with pytest.raises(ValueError, match="no frames"):
        w.write_episode(key_of(5, "t", 9), table.slice(0, 0))
    w.write_episode(key_of(5, "t", np.int64(9)), table)  # numpy scalars are fine
    info = w.finalize()
    assert info["counts"]["episodes"] == 2 and info["seeds"] == [0, 9]
    with pytest.raises(RuntimeError):
        w.finalize()
    with pytest.raises(RuntimeError):
        w.write_episode(key_of(6, "t", 10), table)


def test_writer_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="kind"):
        DatasetWriter(tmp_path / "a", "cooked", SCHEMA, INFO)
    with pytest.raises(ValueError, match="int64"):
        DatasetWriter(tmp_path / "a", "raw", pa.schema([("episode_index", pa.int32())]), INFO)


def test_finalize_empty_dataset(tmp_path):
    info = DatasetWriter(tmp_path / "e", "labelled", SCHEMA, INFO).finalize()
    assert info["counts"] == {"episodes": 0, "frames": 0, "shards": 0}
    report = validate(tmp_path / "e")
    assert report["episodes"] == 0 and report["kind"] == "labelled"


def test_caller_info_cannot_override_owned_entries(tmp_path):
    w = DatasetWriter(tmp_path / "a", "raw", SCHEMA, {**INFO, "kind": "labelled", "counts": 5, "note": "hi"})
    info = w.finalize({"generation": {"seconds": 1.5}})
    assert info["kind"] == "raw" and info["counts"]["episodes"] == 0
    assert info["note"] == "hi" and info["generation"] == {"seconds": 1.5}
