"""``php train --image-cache jpeg``: the images kept encoded and decoded per batch are the
pixels of decoding once; ``auto`` picks by the memory the decoded frames would take."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.label.reader import LabelledDataset
from php_cli.train.data import EncodedViews, choose_image_cache, load_frames, open_datasets

CAMERAS = ("front", "left", "right", "back")


def test_jpeg_cache_gives_the_decoded_cache_pixels_labels_and_targets(labelled8):
    size = (40, 48)  # a resize that is not the identity (the fixture renders 64 x 64)
    decoded = load_frames(open_datasets([labelled8]), CAMERAS, size, progress=False, image_cache="decoded")
    jpeg = load_frames(open_datasets([labelled8]), CAMERAS, size, progress=False, image_cache="jpeg")
    assert isinstance(jpeg.images, EncodedViews) and isinstance(decoded.images, torch.Tensor)
    assert len(jpeg) == len(decoded) == len(LabelledDataset(labelled8)) == 8
    idx = torch.tensor([7, 0, 3, 3])
    a, b = decoded.batch(idx), jpeg.batch(idx)
    assert b[0].dtype == torch.uint8 and tuple(b[0].shape) == (4, 4, 3, 48, 40)
    assert torch.equal(a[0], b[0])
    assert torch.equal(a[1], b[1])
    assert a[2].keys() == b[2].keys()
    for key in a[2]:
        assert torch.equal(a[2][key], b[2][key]), key
    assert torch.equal(jpeg.images[5], decoded.images[5])  # one frame: (n_cam, 3, h, w)
    # the encoded bytes are smaller than the 64 x 64 x 3 pixels of each image
    assert jpeg.images.nbytes < 8 * 4 * 64 * 64 * 3


def test_jpeg_cache_honours_limit_and_refuses_out_of_range(labelled8):
    jpeg = load_frames(open_datasets([labelled8]), CAMERAS, (32, 32), progress=False, image_cache="jpeg", limit=3)
    assert len(jpeg) == 3
    with pytest.raises(IndexError):
        jpeg.images[torch.tensor([3])]


def test_encoded_views_decode_what_was_appended():
    import cv2

    rng = np.random.default_rng(0)
    frames = [[rng.integers(0, 256, (6, 8, 3), dtype=np.uint8) for _ in range(2)] for _ in range(3)]
    png = [[cv2.imencode(".png", im[:, :, ::-1])[1].tobytes() for im in views] for views in frames]  # RGB stored
    views = EncodedViews(2, (8, 6))
    views.append(png)
    views.seal()
    assert len(views) == 3
    got = views[torch.tensor([2, 0])]
    for i, f in enumerate((2, 0)):
        for c in range(2):  # PNG is lossless, and size (8, 6) is the images' own: the pixels come back exactly
            assert np.array_equal(got[i, c].numpy().transpose(1, 2, 0), frames[f][c])
    with pytest.raises(ValueError, match="3 images, not 2"):
        EncodedViews(2, (8, 6)).append([[b"a", b"b", b"c"]])


def test_auto_keeps_frames_decoded_when_they_take_at_most_half_the_free_memory():
    # 1,000 frames x 5 cameras x 3 x 128 x 128 = 245,760,000 bytes decoded
    assert choose_image_cache("auto", 1000, 5, (128, 128), free=491_520_000) == "decoded"  # exactly half
    assert choose_image_cache("auto", 1000, 5, (128, 128), free=491_519_998) == "jpeg"
    assert choose_image_cache("auto", 1000, 5, (128, 128), free=0) == "decoded"  # unknown: as before
    assert choose_image_cache("jpeg", 1, 1, (8, 8), free=10**12) == "jpeg"
    assert choose_image_cache("decoded", 10**9, 5, (128, 128), free=1) == "decoded"
    with pytest.raises(ValueError, match="image_cache"):
        choose_image_cache("lz4", 1, 1, (8, 8))


def test_cli_refuses_a_bad_image_cache_and_a_resume_may_change_it(labelled8, tmp_path):
    runner = CliRunner()
    out = tmp_path / "run"
    base = [
        "train",
        labelled8,
        "--preset",
        "tiny",
        "--steps",
        "2",
        "--batch-size",
        "2",
        "--workers",
        "1",
        "-o",
        str(out),
    ]
    r = runner.invoke(cli, [*base, "--set", "image_cache=lz4"])
    assert r.exit_code == 2 and "Error:" in r.output and "image_cache" in r.output, r.output
    assert not out.exists()
    r = runner.invoke(cli, [*base, "--image-cache", "jpeg", "--stop-after", "1"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(cli, [*base, "--image-cache", "decoded", "--resume"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout.strip().splitlines()[-1])["steps"] == 2
