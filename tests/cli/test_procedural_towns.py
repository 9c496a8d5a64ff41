"""Generated towns on the command line: php towns proc-SEED / --procedural SEED, php gen-data --towns
procedural and procedural:N (names, keys, a town built again from its key), bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.dataset.reader import Dataset
from php_cli.dataset.scene_codec import scene_from_row
from php_cli.world.towns import get_town, procedural_town
from php_cli.world.towns.procedural import ProceduralSpec
from tests.cli.helpers import one_error_line

from .test_towns import KEYS


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)))


def test_towns_draws_a_generated_town(tmp_path):
    result = run("towns", "--procedural", 7, "-o", tmp_path)
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{tmp_path / 'town_proc-7.png'}\n"
    assert (tmp_path / "town_proc-7.png").stat().st_size > 10_000
    table = result.stderr.splitlines()
    assert table[1].split()[:2] == ["proc-7", "train"]
    listed = run("towns", "proc-7", "--json")
    assert listed.exit_code == 0, listed.output
    (row,) = json.loads(listed.stdout)
    assert set(row) == KEYS and row["name"] == "proc-7" and row["lanes"] == len(get_town("proc-7").lanes)
    both = json.loads(run("towns", "suburb", "--procedural", 7, "--procedural", 3, "--json").stdout)
    assert [r["name"] for r in both] == ["suburb", "proc-7", "proc-3"]
    everything = json.loads(run("towns", "--json").stdout)
    assert len(everything) == 11 and not any(r["name"].startswith("proc-") for r in everything)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["towns", "--procedural", "x"], "--procedural: a town seed is a whole number >= 0, not 'x'"),
        (["towns", "--procedural", "-3"], "--procedural: a town seed is a whole number >= 0, not '-3'"),
        (["towns", "proc-x"], "unknown town 'proc-x'; known towns: highway, "),
        (["towns", "proc-07"], "unknown town 'proc-07'; known towns: highway, "),
    ],
)
def test_towns_bad_input(args, message):
    assert one_error_line(run(*args)).startswith(message)


SMALL = ["--episodes", 3, "--frames", 1, "--image-size", 32, "--seed", 1]


def test_gen_data_draws_fresh_and_pool_towns(tmp_path):
    """Entries procedural:2 and procedural: episode 0 drives pool town 0, episode 1 its own town
    (seed 1 * 100003 + 1), episode 2 pool town 1."""
    out = tmp_path / "raw"
    result = run("gen-data", "--towns", "procedural:2,procedural", *SMALL, "-o", out)
    assert result.exit_code == 0, result.output
    ds = Dataset(out)
    keys = [(e["town"], e["seed"], e["town_seed"]) for e in ds.episodes.to_pylist()]
    assert keys == [("proc-0", 100003, 0), ("proc-100004", 100004, 100004), ("proc-1", 100005, 1)]
    assert "town_spec" not in ds.episodes.column_names  # the default spec: the name says it all
    assert sorted(ds.info["towns"]) == ["proc-0", "proc-1", "proc-100004"]
    info = json.loads(run("info", out, "--json").stdout)
    assert sorted(info["towns"]) == ["proc-0", "proc-1", "proc-100004"]
    _on_its_town(ds, 0, get_town("proc-0"))


def test_gen_data_keeps_a_spec_that_builds_the_town_again(tmp_path):
    out = tmp_path / "raw"
    result = run("gen-data", "--towns", "proc-5,figure8", *SMALL, "--set", "procedural.two_by_two=1.0", "-o", out)
    assert result.exit_code == 0, result.output
    ds = Dataset(out)
    episodes = ds.episodes.to_pylist()
    assert [e["town"] for e in episodes] == ["proc-5", "figure8", "proc-5"]
    assert episodes[1]["town_seed"] is None and episodes[1]["town_spec"] is None
    spec = ProceduralSpec(**{k: tuple(v) if isinstance(v, list) else v
                             for k, v in json.loads(episodes[0]["town_spec"]).items()})  # fmt: skip
    assert spec.two_by_two == 1.0 and spec != ProceduralSpec()
    _on_its_town(ds, 0, procedural_town(episodes[0]["town_seed"], spec))
    assert ds.info["config"]["procedural"]["two_by_two"] == 1.0


def _on_its_town(ds: Dataset, episode: int, town) -> None:
    """Every lane point of the episode's first frame lies on the lane of that id in ``town``."""
    scene = scene_from_row(ds.read_frame(episode, 0))
    lanes = scene.lanes
    assert len(lanes.ids) > 0
    for k, lane_id in enumerate(lanes.ids):
        points = lanes.centre[lanes.offsets[k] : lanes.offsets[k + 1]]
        line = shapely.LineString(town.lane(int(lane_id)).centre)
        assert max(line.distance(shapely.Point(p)) for p in points) < 0.05


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--towns", "procedural:0"], "--towns: 'procedural:0': N of procedural:N must be a whole number >= 1"),
        (["--towns", "procedural:x"], "--towns: 'procedural:x': N of procedural:N must be a whole number >= 1"),
        (
            ["--towns", "proc-x"],
            "--towns: unknown town 'proc-x'; valid towns: highway, motorway, twoway_village, "
            "figure8, countryside, suburb, roundabout_town, tjunctions, mixed, city, downtown, proc-<seed>, procedural, "
            "procedural:N",
        ),
        (["--set", "procedural.columns=1,3"], "--set procedural.columns: must be two whole numbers 2 <= min <= max"),
        (["--set", "procedural.signalised=2"], "--set procedural.signalised: must be in 0..1, not 2.0"),
    ],
)
def test_gen_data_bad_input(tmp_path, args, message):
    out = tmp_path / "raw"
    err = one_error_line(run("gen-data", *args, "-o", out))
    assert err.startswith(message), err
    assert not out.exists()


def test_every_town_drawn_is_a_training_town():
    assert all(get_town(f"proc-{s}").split == "train" for s in (0, 1))
    assert np.isfinite([r.length for r in get_town("proc-0").lanes]).all()
