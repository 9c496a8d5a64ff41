"""The double-edge labeller (paper Section III-B): scene state in, double-edge ground truth out.

- :mod:`~php_cli.label.config`: :class:`LabelConfig` (BEV range, N_d, N_p, distances)
- :mod:`~php_cli.label.double_edge`: :class:`DoubleEdgeLabel`, :func:`label_scene`, :func:`label_batch`
- :mod:`~php_cli.label.columns`: the ``label.*`` Arrow columns of a labelled dataset
- :mod:`~php_cli.label.json_io`: one frame as JSON (``schemas/double_edge.schema.json``)
- :mod:`~php_cli.label.segments`: batched segment-vs-box clipping
"""

from php_cli.label.config import LabelConfig
from php_cli.label.double_edge import LABEL_KEYS, DoubleEdgeLabel, label_batch, label_scene, stack_labels, unstack_label

__all__ = [
    "LABEL_KEYS",
    "DoubleEdgeLabel",
    "LabelConfig",
    "label_batch",
    "label_scene",
    "stack_labels",
    "unstack_label",
]
