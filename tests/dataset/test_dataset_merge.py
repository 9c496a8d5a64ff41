"""merge(): equals one dataset with all episodes; refuses incompatible sources."""

from __future__ import annotations

import json

import pyarrow as pa
import pytest
from dataset_helpers import INFO, PLAN, SCHEMA, episode_table, key_of, sorted_frames, write_dataset

from php_cli.dataset.format import DatasetError, shard_path
from php_cli.dataset.merge import merge
from php_cli.dataset.reader import Dataset, validate
from php_cli.dataset.writer import DatasetWriter

SPLIT = 3


@pytest.fixture()
def parts(tmp_path):
    """PLAN split over two machines (episode indexes from the shared plan), and the unsplit run."""
    write_dataset(tmp_path / "b", PLAN[SPLIT:], start_index=SPLIT)
    write_dataset(tmp_path / "a", PLAN[:SPLIT])
    write_dataset(tmp_path / "whole")
    return tmp_path / "a", tmp_path / "b", tmp_path / "whole"


def test_merge_equals_one_dataset_with_all_episodes(parts, tmp_path):
    a, b, whole = parts
    summary = merge([b, a], tmp_path / "out")
    out = tmp_path / "out"
    assert summary == {
        "path": str(out),
        "kind": "raw",
        "episodes": 7,
        "frames": len(Dataset(whole)),
        "shards": 1,
        "sources": 2,
    }
    assert sorted_frames(out).equals(sorted_frames(whole))
    assert Dataset(out).episodes.equals(Dataset(whole).episodes)
    info, whole_info = Dataset(out).info, Dataset(whole).info
    for k in ("towns", "weathers", "seeds", "counts", "features", "fps", "cameras", "kind", "key_fields", "config"):
        assert info[k] == whole_info[k], k
    assert info["configs"] == [INFO["config"], INFO["config"]]
    assert [s["path"] for s in info["sources"]] == [str(b), str(a)]
    assert validate(out)["valid"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "out", "whole"]


def test_merge_renumbers_by_key(tmp_path):
    write_dataset(tmp_path / "a", [("town09", 1), ("town01", 7)], start_index=40)
    write_dataset(tmp_path / "b", [("town05", 3)], start_index=40)  # same indexes, other episodes
    merge([tmp_path / "a", tmp_path / "b"], tmp_path / "out", max_shard_bytes=1)
    episodes = Dataset(tmp_path / "out").episodes.to_pylist()
    assert [(e["episode_index"], e["town"], e["seed"]) for e in episodes] == [
        (0, "town01", 7),
        (1, "town05", 3),
        (2, "town09", 1),
    ]
    assert [e["shard"] for e in episodes] == [0, 1, 2]
    assert validate(tmp_path / "out")["shards"] == 3


def test_merge_configs_that_differ(tmp_path):
    w = DatasetWriter(tmp_path / "a", "raw", SCHEMA, {**INFO, "config": {"frames": 9}})
    w.write_episode(key_of(0, "town07", 0), episode_table("town07", 0))
    w.finalize()
    write_dataset(tmp_path / "b", PLAN[:1])
    merge([tmp_path / "a", tmp_path / "b"], tmp_path / "out")
    info = Dataset(tmp_path / "out").info
    assert info["config"] is None and info["configs"] == [{"frames": 9}, INFO["config"]]


def test_duplicate_episodes_are_refused(parts, tmp_path):
    a, _, whole = parts
    with pytest.raises(DatasetError, match=r"episode \{'town': 'town01', 'seed': 0\} is also in") as e:
        merge([a, whole], tmp_path / "out")
    assert e.value.path == whole
    assert not (tmp_path / "out").exists()


def test_other_kind_is_refused(parts, tmp_path):
    a, _, _ = parts
    write_dataset(tmp_path / "lab", PLAN[5:], kind="labelled")
    with pytest.raises(DatasetError, match="is a labelled dataset") as e:
        merge([a, tmp_path / "lab"], tmp_path / "out")
    assert e.value.path == tmp_path / "lab"


def test_other_major_version_is_refused(parts, tmp_path):
    a, b, _ = parts
    info_path = b / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["format_version"] = "2.0"
    info_path.write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="format version 2.0") as e:
        merge([a, b], tmp_path / "out")
    assert str(b) in str(e.value)
    assert not (tmp_path / "out").exists()


def test_other_columns_are_refused(parts, tmp_path):
    a, _, _ = parts
    schema = SCHEMA.append(pa.field("extra", pa.int8()))
    w = DatasetWriter(tmp_path / "c", "raw", schema, INFO)
    t = episode_table("town08", 0)
    w.write_episode(key_of(0, "town08", 0), t.append_column("extra", pa.array([1] * t.num_rows, pa.int8())))
    w.finalize()
    with pytest.raises(DatasetError, match=r"columns differ from .*: unexpected column 'extra'") as e:
        merge([a, tmp_path / "c"], tmp_path / "out")
    assert e.value.path == tmp_path / "c"


def test_non_empty_output_and_overwrite(parts, tmp_path):
    a, b, _ = parts
    with pytest.raises(DatasetError, match="not empty"):
        merge([a], b)
    merge([a], b, overwrite=True)
    assert Dataset(b).num_episodes == SPLIT
    with pytest.raises(DatasetError, match="is also one of the sources"):
        merge([a, b], b, overwrite=True)


def test_a_failure_midway_leaves_no_output(parts, tmp_path):
    a, b, _ = parts
    path = shard_path(b, 0)
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(DatasetError) as e:
        merge([a, b], tmp_path / "out")
    assert e.value.path == path
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "whole"]


def test_nothing_to_merge(tmp_path):
    with pytest.raises(DatasetError, match="nothing to merge"):
        merge([], tmp_path / "out")
