"""Progress bars: redrawn on a terminal, whole lines in a log, nothing for a step that ends before the period."""

from __future__ import annotations

import io
import time

from php_cli.progress import progress_bar


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_log_gets_whole_lines_with_no_carriage_return():
    log = io.StringIO()
    with progress_bar(6, "work", "it", stream=log, period=0.05) as bar:
        for _ in range(6):
            time.sleep(0.03)
            bar.update(1)
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert 1 <= len(lines) <= 6 and all(line.startswith("work:") for line in lines)
    assert "6/6" in lines[-1]  # the bar's end is written


def test_a_short_step_leaves_the_log_as_it_was():
    log = io.StringIO()
    with progress_bar(100, "work", "it", stream=log, period=30.0) as bar:
        bar.update(100)
    assert log.getvalue() == ""


def test_a_terminal_gets_the_redrawn_bar_and_disabled_means_silent():
    tty = FakeTerminal()
    with progress_bar(3, "work", "it", stream=tty) as bar:
        bar.update(3)
    assert "\r" in tty.getvalue() and "3/3" in tty.getvalue()
    quiet = FakeTerminal()
    with progress_bar(3, "work", "it", stream=quiet, enabled=False) as bar:
        bar.update(3)
    assert quiet.getvalue() == ""
