"""The PHP network (paper Section III): one module per concept.

``config`` (ModelConfig, presets), ``backbone`` (ResNet), ``encoder`` (Eq. 1),
``decoder`` (hierarchical double-edge queries), ``hef`` (Eq. 4-6), ``tgp`` (Eq. 7-8),
``network`` (PHPNet: all of it and the heads), ``matching`` (Eq. 11-13), ``loss``
(Eq. 14-15 and the other terms), ``checkpoint``, ``inputs``, ``inference`` (Predictor,
WaypointPredictor), ``prediction`` (Prediction); ``e2e`` (the end-to-end baseline of Fig. 1(a)).
"""
