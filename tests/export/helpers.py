"""Test helpers for ``php export``: a tiny labelled dataset and a stand-in predictor.

:class:`LabelPredictor` is a real tiny :class:`Predictor` (its checks, its attributes)
whose ``predict_batch`` returns each frame's own label as a prediction, with
probabilities chosen here (:func:`prediction_of`), so a test knows every exported value
in advance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from php_cli.label.config import LabelConfig
from php_cli.label.dataset import label_dataset
from php_cli.label.double_edge import DoubleEdgeLabel
from php_cli.label.reader import LabelledDataset
from php_cli.model.prediction import Prediction
from tests.label.raw_fixture import CAMERA_COLOURS, MARK_STEP, write_raw

# Two episodes of the label tests' fixture (7 frames, 24x16 px images), marked: each frame's
# images are brighter by its index, which is how the stand-in predictor recognises a frame.
EPISODES = [("crossroads", 0, 3), ("straight", 1, 4)]


def build_datasets(folder: Path) -> tuple[Path, Path]:
    """The raw fixture (:data:`EPISODES`) at ``folder/raw`` and its labels (default config) at ``folder/lab``."""
    raw = write_raw(folder / "raw", EPISODES, marked=True)
    label_dataset(raw, folder / "lab", LabelConfig())
    return raw, folder / "lab"


SIGNAL_PROB = np.array([0.7, 0.1, 0.1, 0.1], np.float32)


def prediction_of(label: DoubleEdgeLabel) -> Prediction:
    """A prediction that is ``label`` itself: valid lane ``k`` scores 0.99 - 0.015 k (all >= 0.5), padding 0.05;
    probabilities 0.8 where the label says 1 and 0.3 where it says 0 (so 0.5 thresholds give the label)."""
    rank = np.cumsum(label.valid) - 1
    score = np.where(label.valid, 0.99 - 0.015 * rank, 0.05).astype(np.float32)

    def prob(bits: np.ndarray) -> np.ndarray:
        return np.where(bits == 1, 0.8, 0.3).astype(np.float32)

    return Prediction.from_arrays(
        points=label.points,
        score=score,
        int_prob=prob(label.int),
        dir_prob=prob(label.dir),
        occ_prob=prob(label.occ),
        plan_prob=prob(label.plan),
        speed=label.speed,
        signal_prob=np.roll(SIGNAL_PROB, int(label.signal)),
        target_point=label.target_point,
        min_score=0.5,
    )


def frame_mark(image: np.ndarray, camera: str) -> int:
    """The mark of a fixture frame from one camera's (H, W, 3) uint8 RGB image (:func:`write_raw` ``marked``)."""
    shift = image.reshape(-1, 3).mean(axis=0) - np.array(CAMERA_COLOURS[camera])
    return int(round(float(shift.mean()) / MARK_STEP))


class LabelPredictor:
    """Wraps a tiny Predictor; its predictions are the frames' labels, found by the frames' marks."""

    def __init__(self, labelled: Path, label_config: LabelConfig, **preset) -> None:
        from php_cli.model.config import preset as make_preset
        from php_cli.model.inference import Predictor
        from php_cli.model.network import PHPNet

        bev = tuple(label_config.bev_range)
        cfg = make_preset("tiny", nd=label_config.nd, np=label_config.np, bev_range=bev, **preset)
        self.inner = Predictor(PHPNet(cfg), label_config, path=Path("fake/best.pt"))
        with LabelledDataset(labelled) as ds:
            frames = [ds.frame(i) for i in range(len(ds))]
        self.by_mark = {frame_mark(f["images"]["front"], "front"): f["label"] for f in frames}
        assert sorted(self.by_mark) == list(range(len(frames)))
        self.batches: list[int] = []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def predict_batch(self, images, target_point) -> list[Prediction]:
        assert set(images) == set(self.inner.camera_names)
        assert all(im.dtype == np.uint8 and im.ndim == 4 for im in images.values())
        self.batches.append(len(target_point))
        camera = self.inner.camera_names[0]
        return [prediction_of(self.by_mark[frame_mark(im, camera)]) for im in images[camera]]
