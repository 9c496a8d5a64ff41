import numpy as np
import pytest

from php_cli.sensors.periodic import periodic_blocks, periodic_window


@pytest.mark.parametrize(
    ("offset", "size", "period"),
    [((0, 0), (5, 7), (5, 7)), ((3, 4), (5, 7), (5, 7)), ((-9, 22), (12, 30), (5, 7)), ((2, 1), (3, 2), (8, 9))],
)
def test_window_matches_a_tiled_image(offset, size, period):
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (*period, 3), dtype=np.uint8)
    big = np.tile(image, (20, 20, 1))
    oy, ox = offset[0] % period[0], offset[1] % period[1]
    want = big[oy : oy + size[0], ox : ox + size[1]]
    assert np.array_equal(periodic_window(image, offset, size), want)


def test_blocks_cover_the_window_once():
    hits = np.zeros((13, 17), int)
    for dst, src in periodic_blocks((4, 11), (13, 17), (6, 5)):
        hits[dst] += 1
        assert src[0].stop - src[0].start == dst[0].stop - dst[0].start
        assert 0 <= src[0].start and src[0].stop <= 6 and 0 <= src[1].start and src[1].stop <= 5
    assert (hits == 1).all()
