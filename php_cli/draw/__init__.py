"""Drawing shared by every picture: the plane-to-pixel canvas, panel tiling and the PNG writer.

- :mod:`~php_cli.draw.canvas`: :class:`Canvas`, a rectangle of the plane [m] as pixels
  (a town map with y up, or the ego frame with x forward up) and cv2's fixed-point coordinates
- :mod:`~php_cli.draw.layout`: :func:`tile`, panels in rows with ``GAP`` white pixels between
- :mod:`~php_cli.draw.png`: :func:`write_png`, an image to a PNG file through a temporary name

It imports nothing of php_cli, so every package may draw with it: the labeller's BEV
panels, ``php view``, ``php export --png``, ``php towns -o`` and the evaluation summary.
"""

from php_cli.draw.canvas import Canvas, fixed
from php_cli.draw.layout import GAP, tile
from php_cli.draw.png import write_png

__all__ = ["GAP", "Canvas", "fixed", "tile", "write_png"]
