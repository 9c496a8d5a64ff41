"""Progress bars for long steps: a tqdm bar on a terminal, whole lines every few seconds in a log.

tqdm redraws its bar with carriage returns, which a log file keeps as one ever-growing
line. :func:`progress_bar` gives the same tqdm object either way; when its stream is not
a terminal, every refresh becomes one line of its own, at most every ``period`` seconds.
"""

from __future__ import annotations

import sys
from typing import Any, TextIO

from tqdm import tqdm

LOG_PERIOD_S = 15.0  # seconds between two progress lines in a log file


class _Lines:
    """A stream for tqdm that writes each refresh of the bar as a whole line."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        text = text.replace("\r", "").strip("\n")
        if text.strip():
            self.stream.write(text + "\n")

    def flush(self) -> None:
        self.stream.flush()


def is_terminal(stream: Any) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(callable(isatty) and isatty())


def progress_bar(
    total: float | None,
    desc: str,
    unit: str,
    *,
    enabled: bool = True,
    stream: TextIO | None = None,
    period: float = LOG_PERIOD_S,
    **kwargs: Any,
) -> tqdm:
    """A tqdm bar over ``total`` ``unit`` s on ``stream`` (stderr): redrawn in place on a terminal;
    elsewhere a line at most every ``period`` seconds [s], from ``period`` on; nothing when not ``enabled``."""
    stream = sys.stderr if stream is None else stream
    if is_terminal(stream):
        return tqdm(total=total, desc=desc, unit=unit, file=stream, disable=not enabled, **kwargs)
    kwargs.pop("leave", None)  # a line written stays written
    # The first line after ``period`` too: a step that ends sooner leaves the log as it was.
    return tqdm(total=total, desc=desc, unit=unit, file=_Lines(stream), disable=not enabled, mininterval=period,
                maxinterval=max(period, 10.0), delay=period, ascii=True, dynamic_ncols=False, ncols=100,
                **kwargs)  # fmt: skip
