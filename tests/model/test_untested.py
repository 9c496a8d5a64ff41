"""Tests for what had none (issue 21, item 7): backbone weight-file key renaming, the resize shared by
training and inference, the lr schedule, the epoch draws, the sampling weights, and
``php eval --open-loop`` on a real (tiny) checkpoint and dataset.

Expected values are worked out by hand in the comments.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.label.config import LabelConfig
from php_cli.label.reader import LabelledDataset
from php_cli.model.backbone import ResNet, load_weights
from php_cli.model.checkpoint import save_checkpoint
from php_cli.model.config import preset
from php_cli.model.inference import Predictor
from php_cli.model.inputs import prepare_views, resize_image
from php_cli.model.network import PHPNet
from php_cli.sensors.camera import CameraRig
from php_cli.train.data import FrameCache, load_frames, open_datasets, sample_weights
from php_cli.train.loop import epoch_indices, lr_factor, rank_share

# -- backbone.load_weights -----------------------------------------------------------------


def torchvision_name(key: str) -> str:
    """Our ResNet's key under torchvision's names: the stem's conv and BN are ``conv1`` and ``bn1``,
    stage i is ``layer{i + 1}``, a block's shortcut is ``downsample``."""
    parts = key.split(".")
    if parts[0] == "stem":
        return {"0": "conv1", "1": "bn1"}[parts[1]] + "." + ".".join(parts[2:])
    assert parts[0] == "stages"
    return ".".join([f"layer{int(parts[1]) + 1}", *["downsample" if p == "down" else p for p in parts[2:]]])


def _random_state(net: ResNet) -> dict[str, torch.Tensor]:
    """``net``'s state with every float tensor random, so that a tensor loaded into the wrong key shows."""
    g = torch.Generator().manual_seed(1)
    return {k: (torch.rand(v.shape, generator=g) if v.is_floating_point() else v) for k, v in net.state_dict().items()}


@pytest.mark.parametrize("depth", ["resnet18", "resnet50"])
@pytest.mark.parametrize("wrap", ["plain", "state_dict+module", "model+backbone"])
def test_load_weights_reads_torchvision_names(tmp_path, depth, wrap):
    source = _random_state(ResNet(depth, width=8))
    tv = {torchvision_name(k): v for k, v in source.items()}
    # Hand-checked pairs of the renaming (BasicBlock and Bottleneck alike):
    assert tv["conv1.weight"] is source["stem.0.weight"]
    assert tv["bn1.running_mean"] is source["stem.1.running_mean"]
    assert tv["layer2.0.downsample.0.weight"] is source["stages.1.0.down.0.weight"]
    assert tv["layer4.1.bn2.weight"] is source["stages.3.1.bn2.weight"]
    assert tv["layer1.0.conv1.weight"] is source["stages.0.0.conv1.weight"]  # a block's conv1 is not the stem's
    tv["fc.weight"], tv["fc.bias"] = torch.zeros(10, 4), torch.zeros(10)  # the classifier is skipped
    if wrap == "state_dict+module":
        tv = {"state_dict": {f"module.{k}": v for k, v in tv.items()}}
    elif wrap == "model+backbone":
        tv = {"model": {f"backbone.{k}": v for k, v in tv.items()}}
    torch.save(tv, tmp_path / "w.pt")
    target = ResNet(depth, width=8)
    assert load_weights(target, tmp_path / "w.pt") == []
    loaded = target.state_dict()
    assert loaded.keys() == source.keys()
    for k, v in source.items():
        assert torch.equal(loaded[k], v), k


def test_load_weights_returns_the_keys_the_file_did_not_give(tmp_path):
    source = _random_state(ResNet("resnet18", width=8))
    only_stem = {torchvision_name(k): v for k, v in source.items() if k.startswith("stem.")}
    torch.save(only_stem, tmp_path / "stem.pt")
    target = ResNet("resnet18", width=8)
    missing = load_weights(target, tmp_path / "stem.pt")
    # Every stage key, except BatchNorm's num_batches_tracked, which torch does not report as missing.
    assert set(missing) == {k for k in source if k.startswith("stages.") and not k.endswith("num_batches_tracked")}
    assert torch.equal(target.state_dict()["stem.0.weight"], source["stem.0.weight"])


# -- the resize shared by training and inference (model/inputs.py) --------------------------


def test_shrinking_averages_areas():
    # A 6 x 6 image whose value is 5 x^2 along x, shrunk to 2 x 2: each output pixel is the mean of a
    # 3 x 3 block: x = 0, 1, 2 -> (0 + 5 + 20) / 3 = 8.33 -> 8; x = 3, 4, 5 -> (45 + 80 + 125) / 3 = 83.33
    # -> 83. (Bilinear sampling would read the blocks' centres: 5 and 80.)
    x = np.arange(6)
    image = np.broadcast_to((5 * x * x).astype(np.uint8)[None, :, None], (6, 6, 3))
    out = resize_image(image, (2, 2))
    assert out.shape == (2, 2, 3) and out.dtype == np.uint8
    assert out[..., 0].tolist() == [[8, 83], [8, 83]]


def test_prepare_views_stacks_cameras_in_the_asked_order_channels_first():
    # Two cameras of one 8 x 6 (W x H) frame, each a constant; asked (back, front) at (4, 3): (1, 2, 3, 3, 4).
    images = {"front": np.full((1, 6, 8, 3), 10, np.uint8), "back": np.full((6, 8, 3), 200, np.uint8)}
    views = prepare_views(images, ("back", "front"), (4, 3))
    assert views.shape == (1, 2, 3, 3, 4) and views.dtype == np.uint8
    assert np.all(views[0, 0] == 200) and np.all(views[0, 1] == 10)


class _Recorder(torch.nn.Module):
    """A network that notes the views it is given."""

    def __init__(self, net: PHPNet) -> None:
        super().__init__()
        self.net, self.cfg, self.views = net, net.cfg, []

    def forward(self, views: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
        self.views.append(views.cpu().clone())
        return self.net(views, target)


def test_training_frames_and_live_frames_are_resized_alike(labelled8):
    # The same dataset frames, decoded once, as training caches them and as a live predictor sees them
    # (the camera images in their stored 64 x 64, resized to a non-square 40 x 48): the same uint8 views.
    ds = LabelledDataset(labelled8)
    size = (40, 48)
    cfg = preset("tiny", nd=ds.config.nd, np=ds.config.np, bev_range=tuple(ds.config.bev_range), image_size=size)
    cache = load_frames(open_datasets([labelled8]), cfg.cameras, size, progress=False)
    assert tuple(cache.images.shape) == (len(ds), len(cfg.cameras), 3, 48, 40)
    torch.manual_seed(0)
    recorder = _Recorder(PHPNet(cfg))
    predictor = Predictor(PHPNet(cfg), ds.config)
    predictor.model = recorder
    idx = np.array([0, 5])
    batch = ds.batch(idx)
    predictor.predict_batch(batch["images"], batch["target_point"])
    for i in idx:  # and one frame at a time, as the closed-loop agent calls it
        one = ds.batch([i])
        predictor.predict({k: v[0] for k, v in one["images"].items()}, one["target_point"][0])
    assert torch.equal(recorder.views[0], cache.images[torch.from_numpy(idx)])
    for i, views in zip(idx, recorder.views[1:], strict=True):
        assert torch.equal(views[0], cache.images[int(i)])


# -- lr_factor, epoch_indices, sample_weights (train/) ----------------------------------------


def test_lr_factor_warms_up_linearly_then_follows_a_cosine_to_the_floor():
    # 100 steps, 10 of warm-up, floor 0.1: warm-up (step + 1) / 10; then 0.1 + 0.9 (1 + cos(pi p)) / 2
    # with p = (step - 10) / 90.
    f = [lr_factor(s, 100, 10, 0.1) for s in (0, 4, 9, 10, 55, 100, 150)]
    assert f == pytest.approx([0.1, 0.5, 1.0, 1.0, 0.1 + 0.9 * 0.5, 0.1, 0.1])
    # step 40: p = 30 / 90 = 1/3, cos(pi / 3) = 1/2: 0.1 + 0.45 * 1.5 = 0.775
    assert lr_factor(40, 100, 10, 0.1) == pytest.approx(0.1 + 0.45 * (1 + math.cos(math.pi / 3)))
    # Without warm-up the cosine starts at 1 on step 0; floor 0 ends at 0.
    assert lr_factor(0, 50, 0, 0.0) == pytest.approx(1.0)
    assert lr_factor(25, 50, 0, 0.0) == pytest.approx(0.5)
    assert lr_factor(50, 50, 0, 0.0) == pytest.approx(0.0, abs=1e-12)


def test_epoch_indices_without_weights_are_whole_permutations_one_after_another():
    # 10 draws of 4 frames: two whole permutations of 0..3, then 2 distinct frames of a third.
    idx = epoch_indices(None, 10, seed=3, epoch=2, frames=4).tolist()
    assert len(idx) == 10
    assert sorted(idx[:4]) == [0, 1, 2, 3] and sorted(idx[4:8]) == [0, 1, 2, 3]
    assert len(set(idx[8:])) == 2
    # Fewer draws than frames: distinct frames.
    assert len(set(epoch_indices(None, 3, seed=3, epoch=2, frames=50).tolist())) == 3
    # The same seed and epoch give the same draws; another epoch or seed other ones.
    assert epoch_indices(None, 10, seed=3, epoch=2, frames=4).tolist() == idx
    many = epoch_indices(None, 40, seed=3, epoch=2, frames=40).tolist()
    assert epoch_indices(None, 40, seed=3, epoch=3, frames=40).tolist() != many
    assert epoch_indices(None, 40, seed=4, epoch=2, frames=40).tolist() != many


def test_epoch_indices_with_weights_draw_by_weight_with_replacement():
    # Weights (0, 1, 0, 3): frames 1 and 3 only, 1 : 3. 4000 draws: frame 3 drawn 3000 +- 27 (one sd)
    # times; 200 is over 7 standard deviations.
    w = torch.tensor([0.0, 1.0, 0.0, 3.0])
    idx = epoch_indices(w, 4000, seed=0, epoch=0, frames=4)
    assert len(idx) == 4000 and set(idx.tolist()) == {1, 3}
    assert abs(int((idx == 3).sum()) - 3000) < 200
    assert torch.equal(epoch_indices(w, 4000, seed=0, epoch=0, frames=4), idx)
    assert epoch_indices(torch.tensor([0.0, 0.0, 5.0]), 7, seed=1, epoch=1, frames=3).tolist() == [2] * 7


def _cache(signal: list[int], junction: list[tuple[int, bool]]) -> FrameCache:
    """A cache of len(signal) frames with 2 lane slots; ``junction``: per frame (int of slot 0, slot 0 valid)."""
    n = len(signal)
    labels = {
        "signal": torch.tensor(signal, dtype=torch.int8),
        "int": torch.tensor([[j, 0] for j, _ in junction], dtype=torch.uint8),
        "valid": torch.tensor([[v, False] for _, v in junction]),
    }
    return FrameCache(torch.zeros(n, 1, 3, 2, 2, dtype=torch.uint8), torch.zeros(n, 2), labels, LabelConfig(),
                      ("front",), [])  # fmt: skip


def test_sample_weights_balance_signal_classes_and_boost_junctions():
    # Signals none, none, none, red: inverse frequencies 1/3 and 1, so red frames weigh
    # (3 / 1) ** balance times a none frame's. Frame 1 holds a valid junction lane (x (1 + boost));
    # frame 2's junction slot is padding (not valid): no boost.
    cache = _cache([0, 0, 0, 3], [(0, True), (1, True), (1, False), (0, True)])
    w = sample_weights(cache, balance=0.5, junction_boost=1.0)
    assert (w / w[0]).tolist() == pytest.approx([1.0, 2.0, 1.0, math.sqrt(3.0)])
    w = sample_weights(cache, balance=1.0, junction_boost=3.0)
    assert (w / w[0]).tolist() == pytest.approx([1.0, 4.0, 1.0, 3.0])
    w = sample_weights(cache, balance=0.0, junction_boost=0.0)
    assert (w / w[0]).tolist() == pytest.approx([1.0, 1.0, 1.0, 1.0])


# -- php eval --open-loop -------------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_checkpoint(labelled8, tmp_path_factory):
    """An untrained tiny network for labelled8's label layout, saved as php train saves one."""
    ds = LabelledDataset(labelled8)
    net = Predictor.untrained("tiny", ds.config)
    state = {"model": net.model.state_dict(), "model_config": net.config.to_dict(),
             "label_config": ds.config.to_dict(), "camera_rig": CameraRig.default().to_dict()}  # fmt: skip
    return save_checkpoint(state, tmp_path_factory.mktemp("ckpt") / "best.pt")


def test_open_loop_through_the_cli(labelled8, tiny_checkpoint):
    # --frames 3 of 8: indices round(linspace(0, 7, 3)) = 0, 4 (3.5 rounds to even), 7.
    ds = LabelledDataset(labelled8)
    num_gt = int(np.asarray(ds.batch([0, 4, 7])["label"]["valid"]).sum())
    args = [
        "eval",
        "--open-loop",
        labelled8,
        "--checkpoint",
        str(tiny_checkpoint),
        "--frames",
        "3",
        "--min-score",
        "0.2",
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    assert doc["frames"] == 3 and doc["num_gt"] == num_gt
    assert doc["num_pred"] == 3 * ds.config.nd  # every query of every frame is ranked
    assert doc["config"]["min_score"] == 0.2  # --min-score replaces the checkpoint's 0.5
    assert doc["checkpoint"] == str(tiny_checkpoint) and doc["dataset"] == str(ds.root)
    assert sum(doc["signal"]["support"]) == 3
    assert set(doc["ap"]) == {"0.5", "1.0", "1.5"}
    assert f"Open loop: 3 frames, {num_gt} ground-truth lanes" in result.stderr


def test_open_loop_through_the_cli_reads_the_checkpoint_from_stdin(labelled8, tiny_checkpoint):
    # php train's line on stdin names the best checkpoint; every frame, the checkpoint's min_score 0.5.
    line = json.dumps({"run": str(tiny_checkpoint.parent), "best": str(tiny_checkpoint), "last": "x"})
    result = CliRunner().invoke(cli, ["eval", "--open-loop", labelled8, "--checkpoint", "-"], input=line + "\n")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["frames"] == 8 and doc["config"]["min_score"] == 0.5
    assert doc["checkpoint"] == str(tiny_checkpoint)


def test_rank_share_gives_each_process_its_batch_and_splits_a_short_step_evenly():
    full = torch.arange(32)  # batch 16 on 2 processes: rank 0 frames 0-15, rank 1 frames 16-31, as before
    assert rank_share(full, 0, 2).tolist() == list(range(16)) and rank_share(full, 1, 2).tolist() == list(range(16, 32))
    # An epoch of 5 frames under 2 processes used to leave rank 1 an empty batch (torch.cat of nothing):
    # now 2 and 3 frames, none twice, none left out.
    short = torch.arange(5)
    assert rank_share(short, 0, 2).tolist() == [0, 1] and rank_share(short, 1, 2).tolist() == [2, 3, 4]
    assert rank_share(short, 0, 1).tolist() == [0, 1, 2, 3, 4]  # one process: the whole step
