"""Exports and pictures of frames: double-edge JSON (``php export``), top-down drawings and ``php view``.

- :mod:`~php_cli.export.run`: :func:`export_dataset`, ``php export`` as a library
- :mod:`~php_cli.export.json_export`: the format 1.1 documents (``schemas/double_edge.schema.json``)
- :mod:`~php_cli.export.reader`: :func:`read_double_edges`, exported files back to label/prediction objects
- :mod:`~php_cli.export.source`: the frames an export reads from a raw or labelled dataset
- :mod:`~php_cli.export.figure`: the per-frame picture (Figure 5, prediction beside ground truth)
- :mod:`~php_cli.export.frame_view`, :mod:`~php_cli.export.topdown`: ``php view``'s frame pictures
"""

from php_cli.export.reader import ExportedFrame, read_double_edges

__all__ = ["ExportedFrame", "read_double_edges"]
