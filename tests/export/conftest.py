"""Fixtures for the export tests: a two-episode labelled dataset, its labels, a stand-in predictor."""

from __future__ import annotations

from pathlib import Path

import pytest

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.label.reader import LabelledDataset
from tests.export.helpers import LabelPredictor, build_datasets


@pytest.fixture(scope="session")
def datasets(tmp_path_factory) -> tuple[Path, Path]:
    return build_datasets(tmp_path_factory.mktemp("export"))


@pytest.fixture(scope="session")
def raw(datasets) -> Path:
    return datasets[0]


@pytest.fixture(scope="session")
def labelled(datasets) -> Path:
    return datasets[1]


@pytest.fixture(scope="session")
def labels(labelled) -> dict[tuple[int, int], DoubleEdgeLabel]:
    """(episode_index, frame_index) -> label, read straight from the labelled dataset."""
    with LabelledDataset(labelled) as ds:
        return {ds.locate(i): ds.label(i) for i in range(len(ds))}


@pytest.fixture(scope="session")
def label_predictor(labelled) -> LabelPredictor:
    return LabelPredictor(labelled, LabelConfig())
