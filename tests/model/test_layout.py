"""One layout check: N_d / N_p, the BEV range and the cameras a network reads, one message for every command."""

from __future__ import annotations

import pytest

from php_cli.dataset.format import DatasetError
from php_cli.label.config import LabelConfig
from php_cli.model.config import ModelConfig
from php_cli.model.layout import LayoutError, check_fits, layout_problems, rig_for
from php_cli.sensors.camera import CameraRig

FOUR = ("front", "left", "right", "back")


def test_a_network_fits_a_dataset_with_its_sizes_and_every_camera_it_reads():
    net = ModelConfig(cameras=("front", "back"))
    assert layout_problems(net, net.cameras, LabelConfig(), FOUR) == []  # a subset of the dataset's cameras
    assert layout_problems(ModelConfig(), FOUR, LabelConfig(), (*FOUR, "focus")) == []  # a fifth, focus camera
    assert layout_problems(ModelConfig(), FOUR, None, None) == []  # a raw dataset: no labels to compare


def test_each_difference_is_named_in_one_message_naming_the_network_then_the_dataset():
    net = ModelConfig(nd=30, np=20, bev_range=(-20.0, -30.0, 40.0, 30.0))
    labels = LabelConfig(nd=10, np=10, bev_range=(-10.0, -30.0, 40.0, 30.0))
    with pytest.raises(LayoutError) as e:
        check_fits("run/best.pt", net, FOUR, "city_labelled", labels, ("front", "left"))
    assert str(e.value) == (
        "run/best.pt: does not fit city_labelled: N_d x N_p 10x10 vs the network's 30x20; "
        "BEV range [-10.0, -30.0, 40.0, 30.0] vs the network's [-20.0, -30.0, 40.0, 30.0]; "
        "no camera(s) right, back, which the network reads"
    )
    assert isinstance(e.value, DatasetError) and isinstance(e.value, ValueError)  # every command's one Error: line


def test_a_label_config_serves_as_the_network_layout_and_bev_ints_equal_floats():
    assert layout_problems(LabelConfig(bev_range=(-20, -30, 40, 30)), FOUR, LabelConfig(), FOUR) == []
    assert layout_problems(LabelConfig(np=8), FOUR, LabelConfig(), FOUR) == ["N_d x N_p 30x20 vs the network's 30x8"]


def test_rig_for_takes_the_networks_cameras_in_its_order_or_names_the_missing_one():
    rig = CameraRig.default(focus=True)
    assert rig_for("n.pt", ("focus", "front"), rig).names == ["focus", "front"]
    with pytest.raises(LayoutError, match=r"^n.pt: does not fit the camera rig: no camera\(s\) focus, which"):
        rig_for("n.pt", ("front", "focus"), CameraRig.default())
