"""write_png (colour order, no partial file, one error) and tile (gaps, top-left alignment)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from php_cli.draw import GAP, tile, write_png


def test_write_png_keeps_the_pixels_and_the_colour_order(tmp_path):
    image = np.zeros((3, 5, 3), np.uint8)
    image[..., 0] = 200  # red in RGB
    path = write_png(tmp_path / "red.png", image)
    assert path == tmp_path / "red.png"
    np.testing.assert_array_equal(cv2.imread(str(path))[..., ::-1], image)  # cv2 reads BGR
    write_png(tmp_path / "blue.png", image, bgr=True, compression=1)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "blue.png")), image)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blue.png", "red.png"]  # no temporary left


def test_write_png_into_a_missing_folder_is_an_oserror_and_leaves_nothing(tmp_path):
    with pytest.raises(OSError, match="cannot write PNG"):
        write_png(tmp_path / "no" / "x.png", np.zeros((2, 2, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []


def test_tile_puts_gaps_between_panels_and_rows():
    a = np.zeros((10, 20, 3), np.uint8)
    b = np.full((6, 8, 3), 7, np.uint8)
    c = np.full((5, 40, 3), 9, np.uint8)
    image = tile([[a, b], [c]])
    # first row 10 px high and 20 + GAP + 8 wide; second row 40 wide: the picture is 40 wide
    assert image.shape == (10 + GAP + 5, 40, 3)
    assert (image[:10, :20] == 0).all() and (image[:6, 20 + GAP : 28 + GAP] == 7).all()
    assert (image[6:10, 20 + GAP :] == 255).all()  # b padded below, the row padded right
    assert (image[10 : 10 + GAP] == 255).all() and (image[10 + GAP :] == 9).all()
