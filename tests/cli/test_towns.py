"""php towns: the table, the JSON list, bad names, help."""

from __future__ import annotations

import json

from click.testing import CliRunner

from php_cli.cli.main import cli

KEYS = {
    "name",
    "split",
    "lanes",
    "lane_km",
    "junctions",
    "signalised_junctions",
    "roundabouts",
    "two_way_roads",
    "max_route_km",
}


def test_json():
    result = CliRunner().invoke(cli, ["towns", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert len(rows) >= 9
    for row in rows:
        assert set(row) == KEYS
        assert row["split"] in ("train", "eval")
    city = next(r for r in rows if r["name"] == "city")
    assert city["split"] == "eval" and city["signalised_junctions"] >= 9 and city["max_route_km"] >= 1.5


def test_table():
    result = CliRunner().invoke(cli, ["towns"])
    assert result.exit_code == 0
    lines = result.output.splitlines()
    assert lines[0].split() == [
        "name",
        "split",
        "lanes",
        "lane_km",
        "junctions",
        "signalised",
        "roundabouts",
        "two_way_roads",
        "max_route_km",
    ]
    assert len(lines) >= 10
    assert len({len(line) for line in lines[1:]}) == 1, "columns are aligned"


def test_selected_towns_and_png(tmp_path):
    result = CliRunner().invoke(cli, ["towns", "suburb", "--json", "--png", str(tmp_path)])
    assert result.exit_code == 0
    assert [(r["name"], r["png"]) for r in json.loads(result.stdout)] == [("suburb", str(tmp_path / "town_suburb.png"))]
    assert (tmp_path / "town_suburb.png").stat().st_size > 1000
    out = tmp_path / "o"
    result = CliRunner().invoke(cli, ["towns", "figure8", "suburb", "-o", str(out)])  # -o/--output, as everywhere
    assert result.exit_code == 0
    assert result.stdout == f"{out / 'town_figure8.png'}\n{out / 'town_suburb.png'}\n"  # the paths it wrote
    assert "max_route_km" in result.stderr  # the table, for the reader
    assert (out / "town_figure8.png").stat().st_size > 1000


def test_unknown_town():
    result = CliRunner().invoke(cli, ["towns", "atlantis"])
    assert result.exit_code == 2
    assert "Error: unknown town 'atlantis'" in result.output


def test_help():
    result = CliRunner().invoke(cli, ["towns", "--help"])
    assert result.exit_code == 0
    assert "Example" in result.output
