"""The paper's comparison in one command: data, every trained variant, every agent on every suite, the tables.

``examples/reproduce.sh [--quick] [-o DIR]`` runs :func:`php_cli.reproduce.__main__.main`;
:mod:`.plan` says what is compared, :mod:`.steps` runs it as ``php`` commands (each skipped
once finished), :mod:`.report` writes ``DIR/RESULTS.md`` and ``DIR/figures``.
"""
