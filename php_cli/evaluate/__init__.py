"""Evaluation: route suites, closed-loop driving with leaderboard scoring, open-loop metrics.

- :mod:`~php_cli.evaluate.suites`: the route suite files, their schema and generator;
- :mod:`~php_cli.evaluate.closed_loop`: drive an agent over a suite's routes, one record per route;
- :mod:`~php_cli.evaluate.run_folder`: a run folder: ``run.json``, the records, the summary derived from them;
- :mod:`~php_cli.evaluate.scoring`: CARLA leaderboard 1.0 figures computed from those records;
- :mod:`~php_cli.evaluate.summary`: the summary picture (routes coloured by DS, infractions);
- :mod:`~php_cli.evaluate.record`: per-route videos;
- :mod:`~php_cli.evaluate.open_loop`: perception metrics on a labelled dataset.
"""
