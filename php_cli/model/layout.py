"""Whether a network fits a dataset: one rule and one message for every command.

A network predicts N_d x N_p double-edge points over a BEV range from some cameras'
images (its :class:`~php_cli.model.config.ModelConfig`); a labelled dataset labels
N_d x N_p points over a BEV range (its :class:`~php_cli.label.config.LabelConfig`) and
holds some cameras' images. The network fits the dataset when N_d, N_p and the BEV range
are the dataset's and the dataset has every camera the network reads. It may have more:
a network trained with ``php train --set cameras=...`` reads a subset, and gen-data's
``focus`` camera is opt-in (docs/deviations.md). ``php train`` (the checkpoint it resumes
or starts from against every training and validation set), ``php eval --open-loop`` and
``php export`` check with :func:`check_fits`; the network's and the php agent's camera rigs
are cut from a dataset's rig by :func:`rig_for`, which checks the same way.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from php_cli.dataset.format import DatasetError
from php_cli.sensors.camera import CameraRig


class LayoutError(DatasetError, ValueError):
    """A network and a dataset that do not fit; ``str`` is ``"<network>: does not fit <dataset>: <what differs>"``."""


def layout_problems(
    network: Any | None, cameras: Sequence[str], labels: Any | None, dataset_cameras: Sequence[str] | None
) -> list[str]:
    """What keeps a network from a dataset, one phrase each (empty when it fits).

    :param network: the network's ``nd``, ``np`` and ``bev_range`` [m] (a ModelConfig or a
        LabelConfig); None: not compared
    :param cameras: the cameras the network reads
    :param labels: the dataset's ``nd``, ``np`` and ``bev_range`` [m]; None (a raw dataset): not compared
    :param dataset_cameras: the cameras the dataset has images of; None: not compared
    """
    problems = []
    if network is not None and labels is not None:
        if (int(labels.nd), int(labels.np)) != (int(network.nd), int(network.np)):
            problems.append(f"N_d x N_p {labels.nd}x{labels.np} vs the network's {network.nd}x{network.np}")
        theirs, mine = [float(v) for v in labels.bev_range], [float(v) for v in network.bev_range]
        if theirs != mine:
            problems.append(f"BEV range {theirs} vs the network's {mine}")
    if dataset_cameras is not None:
        missing = [c for c in cameras if c not in dataset_cameras]
        if missing:
            problems.append(f"no camera(s) {', '.join(missing)}, which the network reads")
    return problems


def check_fits(
    network_name: str | os.PathLike,
    network: Any | None,
    cameras: Sequence[str],
    dataset_name: str | os.PathLike,
    labels: Any | None,
    dataset_cameras: Sequence[str] | None,
) -> None:
    """Raise :class:`LayoutError` unless the network fits the dataset (:func:`layout_problems`).

    :param network_name: the network as the message names it (a checkpoint's path)
    :param dataset_name: the dataset as the message names it (its folder)
    """
    problems = layout_problems(network, cameras, labels, dataset_cameras)
    if problems:
        raise LayoutError(network_name, f"does not fit {dataset_name}: " + "; ".join(problems))


def check_predictor(
    predictor: Any, dataset_name: str | os.PathLike, labels: Any | None, dataset_cameras: Sequence[str] | None
) -> None:
    """:func:`check_fits` for a :class:`~php_cli.model.inference.Predictor` (or any object with its
    ``label_config``, ``camera_names`` and ``path``), named by its checkpoint's path."""
    name = getattr(predictor, "path", None) or "the network"
    check_fits(name, predictor.label_config, predictor.camera_names, dataset_name, labels, dataset_cameras)


def rig_for(network_name: str | os.PathLike, cameras: Sequence[str], rig: CameraRig) -> CameraRig:
    """The cameras a network reads, taken from ``rig`` in the network's order (LayoutError when it lacks one)."""
    check_fits(network_name, None, cameras, "the camera rig", None, rig.names)
    return CameraRig(tuple(rig[name] for name in cameras))
