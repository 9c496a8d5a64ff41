"""Canvas: the plane-to-pixel transform, worked out by hand for a map, the ego frame and a centred window."""

from __future__ import annotations

import numpy as np
import pytest

from php_cli.draw import Canvas, fixed


def test_a_map_puts_its_top_left_corner_on_pixel_zero_and_y_up():
    canvas = Canvas.fit((0.0, 0.0, 100.0, 50.0), 200)  # 100 m x 50 m, 200 px on the longer side: 2 px/m
    assert canvas.scale == 2.0
    assert canvas.shape == (100, 200)  # (height, width)
    assert canvas.corner == (0.0, 50.0)
    np.testing.assert_array_equal(canvas.to_px(np.array([0.0, 50.0])), [0.0, 0.0])  # top left
    np.testing.assert_array_equal(canvas.to_px(np.array([100.0, 0.0])), [200.0, 100.0])  # bottom right
    np.testing.assert_array_equal(canvas.to_px(np.array([25.0, 10.0])), [50.0, 80.0])  # 25 m right, 40 m down


def test_the_ego_frame_points_x_up_and_y_left():
    canvas = Canvas.fit((-20.0, -30.0, 40.0, 30.0), 300, up="x")  # the default BEV range: 5 px/m
    assert canvas.scale == 5.0 and canvas.shape == (300, 300)
    assert canvas.corner == (40.0, 30.0)  # 40 m ahead, 30 m to the left
    points = np.array([[40.0, 30.0], [-20.0, -30.0], [0.0, 0.0], [10.0, -5.0]])
    # u = (30 - y) * 5, v = (40 - x) * 5: the ego sits 150 px from the left, 200 px down
    np.testing.assert_array_equal(canvas.to_px(points), [[0.0, 0.0], [300.0, 300.0], [150.0, 200.0], [175.0, 150.0]])


def test_the_longer_side_decides_the_scale_and_the_ego_frame_is_taller_than_wide():
    canvas = Canvas.fit((-10.0, -15.0, 30.0, 15.0), 320, up="x")  # 40 m ahead-behind, 30 m across
    assert canvas.scale == 8.0 and canvas.shape == (320, 240)
    assert Canvas.fit((-10.0, -15.0, 30.0, 15.0), 320).shape == (240, 320)  # the same bounds as a map


def test_around_puts_the_centre_on_the_middle_pixel():
    canvas = Canvas.around((20.0, 0.0), 448, 80.0)  # php view's top-down window: 20 m ahead of the ego
    assert canvas.scale == pytest.approx(5.6) and canvas.shape == (448, 448)
    assert canvas.bounds == (-20.0, -40.0, 60.0, 40.0)
    points = np.array([[20.0, 0.0], [20.0, 1.0], [30.0, 0.0], [20.0 - 80 / 448, 0.0]])
    # middle pixel (447 / 2); 1 m left is 5.6 px left, 10 m ahead 56 px up, one pixel's metres back one px down
    np.testing.assert_allclose(canvas.to_px(points), [[223.5, 223.5], [217.9, 223.5], [223.5, 167.5], [223.5, 224.5]])


def test_points_keep_their_leading_shape():
    canvas = Canvas.fit((0.0, 0.0, 10.0, 10.0), 10)
    points = np.arange(12.0).reshape(2, 3, 2)
    px = canvas.to_px(points)
    assert px.shape == (2, 3, 2)
    np.testing.assert_array_equal(px[1, 2], [10.0, -1.0])  # (10, 11): 10 px right, 1 px above the top


def test_the_extent_is_rounded_up_but_float_error_adds_no_pixel():
    assert Canvas.fit((0.0, 0.0, 10.0, 3.05), 100).shape == (31, 100)  # 30.5 px of height need 31 rows
    # 1000 / 1.9 * 1.9 is 1000.0000000000001 in floats: still 1000 px, not 1001
    assert Canvas.fit((0.0, 0.0, 1.9, 1.0), 1000).shape[1] == 1000
    assert Canvas.around((0.0, 0.0), 200, 33.3).shape == (200, 200)


def test_fixed_point_coordinates():
    np.testing.assert_array_equal(fixed(np.array([[1.5, 2.25], [0.1, 0.9]]), 2), [[6, 9], [0, 4]])
    canvas = Canvas.fit((0.0, 0.0, 100.0, 50.0), 200)
    got = canvas.fixed(np.array([25.0, 10.0]), 4)
    assert got.dtype == np.int32
    np.testing.assert_array_equal(got, [50 * 16, 80 * 16])


def test_a_blank_image_has_the_canvas_shape():
    image = Canvas.fit((0.0, 0.0, 4.0, 2.0), 8).image((1, 2, 3))
    assert image.shape == (4, 8, 3) and image.dtype == np.uint8
    assert (image == [1, 2, 3]).all()


@pytest.mark.parametrize(
    "bounds, scale, up",
    [((0.0, 0.0, 0.0, 1.0), 1.0, "y"), ((0.0, 0.0, 1.0, 1.0), 0.0, "y"), ((0.0, 0.0, 1.0, 1.0), 1.0, "z")],
)
def test_an_empty_canvas_or_an_unknown_axis_is_refused(bounds, scale, up):
    with pytest.raises(ValueError):
        Canvas(bounds, scale, up)
