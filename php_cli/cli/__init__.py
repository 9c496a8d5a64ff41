"""Command-line layer: one module per subcommand; parsing, messages and exit codes only."""
