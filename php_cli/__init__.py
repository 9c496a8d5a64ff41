"""php: Perception Helps Planning on highway-env, as a command-line tool suite and a library."""

__version__ = "0.1.0"
