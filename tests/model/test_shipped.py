"""The shipped model: a slim checkpoint (weights and configs only) that the commands fall back to."""

from __future__ import annotations

from pathlib import Path

import pytest

from php_cli.model import shipped
from php_cli.model.checkpoint import CheckpointError, load_checkpoint
from php_cli.model.inference import Predictor
from php_cli.train.loop import TrainConfig, train


def test_a_slim_copy_keeps_weights_and_configs_and_loads(labelled8, tmp_path):
    from php_cli.model.config import preset

    cfg = TrainConfig(preset="tiny", steps=2, batch_size=4, seed=0, device="cpu")
    summary = train([labelled8], tmp_path / "run", preset("tiny"), cfg, progress=False, limit=4)
    out = shipped.ship(summary["last"], tmp_path / "models" / "m.pt")
    state = load_checkpoint(out)
    assert {"optimizer", "scheduler", "rng"}.isdisjoint(state)
    assert {"model", "model_config", "label_config", "camera_rig"} <= set(state)
    assert out.stat().st_size < Path(summary["last"]).stat().st_size
    full, slim = Predictor.load(summary["last"]), Predictor.load(out)
    for (k, a), (_, b) in zip(full.model.state_dict().items(), slim.model.state_dict().items(), strict=True):
        assert a.equal(b), k


def test_the_default_is_the_given_checkpoint_else_the_shipped_one(tmp_path, monkeypatch):
    assert shipped.default_checkpoint("runs/x/best.pt") == "runs/x/best.pt"
    fake = tmp_path / "models" / shipped.SHIPPED_NAME
    monkeypatch.setattr(shipped, "shipped_path", lambda: fake)
    with pytest.raises(CheckpointError, match="no --checkpoint given"):
        shipped.default_checkpoint(None)
    fake.parent.mkdir()
    fake.write_bytes(b"x")
    assert shipped.default_checkpoint(None) == str(fake)


def test_the_shipped_path_is_models_at_the_repository_root():
    root = Path(__file__).resolve().parents[2]
    assert shipped.shipped_path() == root / "models" / "php-small.pt"


def test_ship_names_a_bad_source(tmp_path):
    with pytest.raises(SystemExit, match="Error: .*nope.pt: no such checkpoint file"):
        shipped.main([str(tmp_path / "nope.pt"), str(tmp_path / "out.pt")])
    assert not (tmp_path / "out.pt").exists()
