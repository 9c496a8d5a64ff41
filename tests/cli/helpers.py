"""What the CLI tests check of a command that refuses its input: one ``Error:`` line, exit 2."""

from __future__ import annotations

from typing import Any


def one_error_line(result: Any, *parts: str, whole: str | None = None) -> str:
    """Assert that ``result`` (a click ``CliRunner`` result) is a refusal: exit 2, nothing on stdout
    and one line on stderr, ``Error: MESSAGE``, that holds each of ``parts`` (and is ``whole``
    when given); the message.
    """
    assert result.exit_code == 2, result.output
    assert result.stdout == "", result.output
    err = result.stderr
    assert err.startswith("Error: ") and err.endswith("\n") and err.count("\n") == 1, err
    message = err[len("Error: ") : -1]
    if whole is not None:
        assert message == whole, (message, whole)
    for part in parts:
        assert part in message, (part, message)
    return message
