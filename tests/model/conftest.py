"""A real (simulated and rendered) labelled dataset of 8 frames, made once per test session."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli


@pytest.fixture(scope="session")
def labelled8(tmp_path_factory) -> str:
    root = tmp_path_factory.mktemp("model-data")
    raw, lab = root / "raw", root / "labelled"
    runner = CliRunner()
    r = runner.invoke(
        cli,
        [
            "gen-data",
            "--towns",
            "suburb,highway",
            "--episodes",
            "2",
            "--frames",
            "4",
            "--image-size",
            "64",
            "-o",
            str(raw),
        ],  # fmt: skip
    )
    assert r.exit_code == 0, r.output
    # 10 x 10 double-edges keep the decoder small, so training tests stay fast
    r = runner.invoke(cli, ["label", str(raw), "-o", str(lab), "--nd", "10", "--np", "10"])
    assert r.exit_code == 0, r.output
    return str(lab)
