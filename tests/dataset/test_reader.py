"""Reader and validate: access, and every way a shard or the meta can be broken."""

from __future__ import annotations

import json

import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest
from dataset_helpers import PLAN, episode_scenes, write_dataset

from php_cli.dataset.format import DatasetError, shard_path, sidecar_path
from php_cli.dataset.reader import Dataset, validate
from php_cli.dataset.scene_codec import scene_from_row, scenes_from_columns


@pytest.fixture()
def raw(tmp_path):
    root = tmp_path / "raw"
    write_dataset(root, max_shard_bytes=20000)
    return root


def _flip(path, start, count=64):
    data = bytearray(path.read_bytes())
    for i in range(start, start + count):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def test_validate_report(raw):
    report = validate(raw)
    assert report == {
        "path": str(raw),
        "kind": "raw",
        "format_version": "1.0",
        "episodes": len(PLAN),
        "frames": len(Dataset(raw)),
        "shards": len(list((raw / "data").glob("shard-*.parquet"))),
        "towns": ["town01", "town02", "town03"],
        "weathers": ["ClearNoon", "WetSunset"],
        "fps": 2,
        "size_bytes": sum(p.stat().st_size for p in raw.rglob("*") if p.is_file()),
        "valid": True,
        "unreferenced": [],
    }


def test_scenes_survive_the_dataset(raw):
    ds = Dataset(raw)
    town, seed = PLAN[4]
    expected = episode_scenes(town, seed)
    got = scenes_from_columns(ds.episode(4))
    one = scene_from_row(ds.read_frame(4, 1))
    for a, b in zip([*got, one], [*expected, expected[1]], strict=True):
        assert a.lanes.offsets.tolist() == b.lanes.offsets.tolist()
        assert a.lanes.centre.tobytes() == b.lanes.centre.tobytes()
        assert a.agents.xy.tobytes() == b.agents.xy.tobytes()
        assert a.ego_pose.tobytes() == b.ego_pose.tobytes()


def test_table_and_arrow_dataset(raw):
    ds = Dataset(raw)
    table = ds.table(columns=["episode_index", "speed"])
    assert table.column_names == ["episode_index", "speed"] and table.num_rows == len(ds)
    scan = ds.arrow_dataset().to_table(filter=pads.field("episode_index") == 2)
    assert scan.num_rows == ds.episode_meta(2)["frames"]
    assert ds.episode_key(2) == {"episode_index": 2, "town": "town01", "seed": 2, "weather": "WetSunset"}


def test_read_frame_bounds(raw):
    ds = Dataset(raw)
    with pytest.raises(IndexError):
        ds.read_frame(0, 99)
    with pytest.raises(KeyError):
        ds.read_frame(99, 0)


def test_missing_info_is_not_a_dataset(raw):
    (raw / "meta" / "info.json").unlink()
    with pytest.raises(DatasetError, match="not a dataset") as e:
        validate(raw)
    assert str(e.value) == f"{raw}: not a dataset (no meta/info.json)"


def test_truncated_shard_is_named(raw):
    path = shard_path(raw, 1)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(DatasetError, match="not readable as Parquet, truncated or corrupt") as e:
        validate(raw)
    assert e.value.path == path and "\n" not in str(e.value)


def test_corrupt_column_data_is_named(raw):
    path = shard_path(raw, 0)
    md = pq.read_metadata(path)
    chunk = md.row_group(0).column(2)
    assert chunk.path_in_schema == "image.front"
    _flip(path, chunk.data_page_offset + chunk.total_compressed_size // 2)
    with pytest.raises(DatasetError, match="not readable as Parquet") as e:
        validate(raw)
    assert e.value.path == path


def test_any_flipped_byte_is_caught_by_the_checksum(raw):
    path = shard_path(raw, 0)
    _flip(path, path.stat().st_size - 200, count=1)  # in the footer's statistics
    with pytest.raises(DatasetError) as e:
        validate(raw)
    assert e.value.path == path


@pytest.mark.parametrize("back", [9, 12, 20, 40, 80, 150, 300, 600])
def test_flipped_footer_bytes_always_give_a_dataset_error(raw, back):
    """Any corruption of the footer is a DatasetError naming the shard, never another exception
    (a flipped byte in the footer's strings once escaped as UnicodeDecodeError)."""
    path = shard_path(raw, 0)
    _flip(path, path.stat().st_size - back, count=1)
    with pytest.raises(DatasetError) as e:
        validate(raw)
    assert e.value.path == path


def test_missing_shard_is_named(raw):
    shard_path(raw, 1).unlink()
    with pytest.raises(DatasetError, match="shard is missing") as e:
        validate(raw)
    assert e.value.path == shard_path(raw, 1)


def test_shard_with_other_columns_is_named(raw):
    path = shard_path(raw, 0)
    table = pq.read_table(path)
    pq.write_table(table.set_column(3, "speed", table.column("speed").cast(pa.float64())), path)
    with pytest.raises(
        DatasetError, match="columns do not match the features in meta/info.json: column 'speed' is float64"
    ):
        validate(raw)


def test_shard_rewritten_with_other_content_fails_the_sidecar_checksum(raw):
    path = shard_path(raw, 0)
    table = pq.read_table(path)
    pq.write_table(table, path, compression="snappy")
    with pytest.raises(DatasetError, match="sidecar") as e:
        validate(raw)
    assert e.value.path == path
    sidecar_path(raw, 0).unlink()  # a shard without its sidecar is unfinished: invalid, as php label says
    with pytest.raises(DatasetError, match="shard sidecar is missing") as e:
        validate(raw)
    assert e.value.path == sidecar_path(raw, 0)


def test_counts_that_disagree_name_info_json(raw):
    info_path = raw / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["counts"]["frames"] += 1
    info_path.write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="counts.frames") as e:
        validate(raw)
    assert e.value.path == info_path


def test_row_ranges_that_disagree_name_the_shard(raw):
    ep_path = raw / "meta" / "episodes.parquet"
    episodes = pq.read_table(ep_path)
    first = episodes.slice(0, 1).to_pylist()[0]
    frames = episodes.column("frames").to_pylist()
    stops = episodes.column("row_stop").to_pylist()
    frames[0] -= 1
    stops[0] -= 1
    episodes = episodes.set_column(episodes.column_names.index("frames"), "frames", pa.array(frames))
    episodes = episodes.set_column(episodes.column_names.index("row_stop"), "row_stop", pa.array(stops))
    pq.write_table(episodes, ep_path)
    info_path = raw / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["counts"]["frames"] -= 1
    info_path.write_text(json.dumps(info))
    with pytest.raises(DatasetError) as e:
        validate(raw)
    assert e.value.path in (raw / "meta" / "episodes.parquet", shard_path(raw, first["shard"]))


def test_missing_episodes_parquet(raw):
    (raw / "meta" / "episodes.parquet").unlink()
    with pytest.raises(DatasetError, match="episodes.parquet: missing"):
        Dataset(raw)


def test_unreferenced_shards_are_reported(raw):
    extra = shard_path(raw, 99)
    extra.write_bytes(shard_path(raw, 0).read_bytes())
    assert validate(raw)["unreferenced"] == [extra.name]


def test_quick_validation_still_catches_a_flipped_image_byte(raw):
    """``decode=False`` skips decoding the data pages but the sidecar sha256 sees every byte."""
    assert validate(raw, decode=False)["valid"]
    path = shard_path(raw, 0)
    chunk = pq.read_metadata(path).row_group(0).column(2)
    _flip(path, chunk.data_page_offset + chunk.total_compressed_size // 2, count=1)
    with pytest.raises(DatasetError) as e:
        validate(raw, decode=False)
    assert e.value.path == path
