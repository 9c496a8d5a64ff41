"""Training frames in memory: images decoded and resized once, labels as tensors.

:class:`FrameCache` reads one or more labelled datasets (``LabelledDataset.batch``) a
chunk at a time, resizes every camera image to the network's input size with the same
function inference uses (``php_cli.model.inputs``) and keeps (N, n_cam, 3, H, W) uint8,
so the training loop does no JPEG work (20,000 frames x 4 x 128x128 is 3.9 GB). For the
end-to-end baseline (``waypoints=(K, dt)``) the labels also hold ``ego_speed`` (N,) [m/s],
``waypoints`` (N, K, 2) [m] and ``waypoint_valid`` (N, K) (``php_cli.train.waypoints``).

:func:`sample_weights` balances what the training mix under-represents (the signal is
"none" on most frames, red on 3.3 % of the default town list's and 8.1 % of the
town-weighted set's, ``docs/model.md``; few frames hold a junction lane): a frame's
weight is the inverse frequency of its signal class, to the power ``balance``,
times ``1 + junction_boost`` when it holds a junction lane.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from php_cli.dataset.format import DatasetError
from php_cli.label.config import LabelConfig
from php_cli.label.reader import LabelledDataset
from php_cli.model.inputs import prepare_views
from php_cli.model.layout import check_fits
from php_cli.progress import progress_bar
from php_cli.train.waypoints import dataset_waypoints

LABEL_TENSORS = ("points", "valid", "int", "dir", "occ", "plan", "speed", "signal", "target_point")
E2E_TENSORS = ("ego_speed", "waypoints", "waypoint_valid")  # the end-to-end baseline's inputs and targets


@dataclass
class FrameCache:
    images: torch.Tensor  # (N, n_cam, 3, H, W) uint8
    target_point: torch.Tensor  # (N, 2) float32 [m]
    labels: dict[str, torch.Tensor]  # LABEL_TENSORS -> (N, ...)
    label_config: LabelConfig
    cameras: tuple[str, ...]
    sources: list[dict]  # per dataset: path, frames, fingerprint

    def __len__(self) -> int:
        return int(self.images.shape[0])

    def batch(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        return self.images[idx], self.target_point[idx], {k: v[idx] for k, v in self.labels.items()}


def _fingerprint(ds: LabelledDataset) -> str:
    from php_cli.label.dataset import raw_fingerprint

    try:
        return raw_fingerprint(ds.labels)
    except (DatasetError, OSError, KeyError, ValueError):
        return ""


def open_datasets(paths: Sequence[str | os.PathLike]) -> list[LabelledDataset]:
    """Open labelled datasets that are not empty (whether a network fits each: ``model.layout``)."""
    if not paths:
        raise DatasetError("-", "no training dataset given")
    out: list[LabelledDataset] = []
    for path in paths:
        from php_cli.dataset.reader import Dataset

        probe = Dataset(path)
        if probe.kind != "labelled":
            probe.close()
            raise DatasetError(path, f"is a {probe.kind} dataset; php train needs a labelled one (run php label on it)")
        probe.close()
        ds = LabelledDataset(path)
        if len(ds) == 0:
            raise DatasetError(ds.root, "has no frames")
        out.append(ds)
    return out


def load_frames(
    datasets: Sequence[LabelledDataset],
    cameras: Sequence[str],
    size: tuple[int, int],
    *,
    chunk: int = 64,
    progress: bool = True,
    limit: int | None = None,
    waypoints: tuple[int, float] | None = None,
) -> FrameCache:
    """Decode and resize every frame of ``datasets`` (the first ``limit`` when given) into memory.

    :param waypoints: (count, dt [s]) of the expert's future positions to add to the labels (the
        end-to-end baseline's targets, with the ego's speed); None: the double-edge labels alone
    """
    total = sum(len(d) for d in datasets)
    total = min(total, limit) if limit else total
    w, h = size
    images = torch.empty((total, len(cameras), 3, h, w), dtype=torch.uint8)
    target = torch.empty((total, 2), dtype=torch.float32)
    keys = (*LABEL_TENSORS, *(E2E_TENSORS if waypoints else ()))
    labels: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    sources, at = [], 0
    bar = progress_bar(total, "decode", "frame", enabled=progress, leave=False)
    for ds in datasets:
        check_fits("the network", None, cameras, ds.root, None, ds.camera_names)
        n = min(len(ds), total - at)
        if waypoints:  # from every frame of the dataset, so that a --limit cut keeps the futures it has
            wp, wp_valid = dataset_waypoints(ds, *waypoints)
            labels["waypoints"].append(wp[:n])
            labels["waypoint_valid"].append(wp_valid[:n])
        for start in range(0, n, chunk):
            idx = np.arange(start, min(start + chunk, n))
            b = ds.batch(idx)
            k = len(idx)
            images[at : at + k] = torch.from_numpy(prepare_views(b["images"], cameras, size))
            target[at : at + k] = torch.from_numpy(np.array(b["target_point"], np.float32))
            for key in LABEL_TENSORS:
                labels[key].append(np.array(b["label"][key]))
            if waypoints:
                labels["ego_speed"].append(np.asarray(b["ego_speed"], np.float32))
            at += k
            bar.update(k)
        sources.append({"path": str(ds.root), "frames": int(n), "fingerprint": _fingerprint(ds)})
        if at >= total:
            break
    bar.close()
    stacked = {k: torch.from_numpy(np.ascontiguousarray(np.concatenate(v))) for k, v in labels.items()}
    stacked["valid"] = stacked["valid"].bool()
    if waypoints:
        stacked["waypoint_valid"] = stacked["waypoint_valid"].bool()
    return FrameCache(images, target, stacked, datasets[0].config, tuple(cameras), sources)


def sample_weights(cache: FrameCache, balance: float = 0.5, junction_boost: float = 1.0) -> torch.Tensor:
    """(N,) sampling weights: rare signal classes and junction frames drawn more often."""
    signal = cache.labels["signal"].long()
    counts = torch.bincount(signal, minlength=4).float().clamp_min(1.0)
    w = (counts.sum() / counts)[signal] ** balance
    junction = (cache.labels["int"].bool() & cache.labels["valid"]).any(1)
    return w * (1.0 + junction_boost * junction.float())
