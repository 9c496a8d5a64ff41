"""Shared CLI pieces: the bad-input error (exit 2), JSON output, warnings, recurring options.

Config dataclasses become options through ``php_cli.cli.config``.
"""

from __future__ import annotations

import json
import os
import re
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click


class BadInput(click.ClickException):
    """Bad usage or bad input: one line ``Error: ...`` on stderr, exit code 2."""

    exit_code = 2


def names_from_stdin(key: str, what: str, producer: str, *, every_line: bool = False) -> list[str]:
    """What a command was given as ``-``: path lines on stdin, or the JSON lines another command prints.

    Each line is a path, or a JSON object whose ``key`` entry is one (``php gen-data`` and
    ``php label`` print ``out``, ``php train`` prints ``best``). Only the last non-empty line
    counts unless ``every_line`` (several datasets for ``php train``).

    :param what: what the names are, for the errors ("a raw dataset folder")
    :param producer: the command whose JSON line fits ("php gen-data")
    :raises BadInput: stdin empty, a line that is not JSON, or a JSON line without ``key``
    """
    lines = [line.strip() for line in sys.stdin.read().splitlines() if line.strip()]
    if not lines:
        raise BadInput(f"stdin is empty: expected {what} or the JSON line {producer} prints")
    names = []
    for line in lines if every_line else lines[-1:]:
        if not line.startswith("{"):
            names.append(line)
            continue
        try:
            doc = json.loads(line)
        except json.JSONDecodeError as e:
            raise BadInput(f"stdin: not a JSON line ({e.msg})") from e
        if not isinstance(doc, dict) or not isinstance(doc.get(key), str) or not doc[key]:
            raise BadInput(f'stdin: the JSON line has no "{key}" entry naming {what}')
        names.append(doc[key])
    return names


def dataset_from(value: str) -> str:
    """A DATASET argument: the folder named, or for ``-`` the one on stdin (a path, or ``php gen-data`` /
    ``php label``'s JSON line)."""
    if value != "-":
        return value
    return names_from_stdin("out", "a dataset folder", "php gen-data or php label")[0]


def end_bars() -> None:
    """Close every tqdm bar still open (a command that failed mid-bar), so an error line starts a line of its own."""
    tqdm_module = sys.modules.get("tqdm")
    if tqdm_module is None:
        return
    for bar in list(getattr(tqdm_module.tqdm, "_instances", ())):
        bar.close()


def emit(obj: Any) -> None:
    """One JSON line on stdout (results go to stdout, everything else to stderr)."""
    sys.stdout.write(json.dumps(obj, sort_keys=False) + "\n")
    sys.stdout.flush()


@contextmanager
def echo_warnings() -> Iterator[None]:
    """Every warning raised inside as one ``Warning: ...`` line on stderr (also when it fails)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                click.echo(f"Warning: {w.message}", err=True)


def check_output_place(path: str | os.PathLike, option: str = "-o/--output") -> None:
    """BadInput unless ``path`` can be made or written: the nearest folder of it (itself when it is
    one, else the nearest existing folder above it) must be a folder the user can write in.

    Also the folder above an existing ``path``, where outputs are staged and swapped in.
    """
    path = Path(path)
    places = [path, path.parent] if path.exists() else [path]
    for place in places:
        near = place
        while not near.exists() and near != near.parent:
            near = near.parent
        if place is path and path.exists() and not path.is_dir():
            continue  # an existing file: its folder is checked next
        if not near.is_dir():
            raise BadInput(f"{option} {path}: {near} is a file, not a folder")
        if not os.access(near, os.W_OK | os.X_OK):
            raise BadInput(f"{option} {path}: cannot write in {near} (permission denied)")


def output_option(*aliases: str, required: bool = True, what: str = "output dataset folder", **kwargs: Any):
    """``-o/--output`` (plus ``aliases`` such as ``--out``); a missing one, or one that cannot be written
    (under a file, in a folder the user cannot write), is a one-line error (exit 2). ``-`` (stdout) passes."""

    def check(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
        if ctx.resilient_parsing:
            return value
        if value is None and required:
            raise BadInput(f"-o/--output: missing; name the {what}")
        if value is not None and value != "-":
            check_output_place(value)
        return value

    kwargs.setdefault("help", f"The {what}{'' if required else ' (optional)'}.")
    return click.option("-o", "--output", *aliases, "output", type=click.Path(path_type=str), default=None,
                        callback=check, **kwargs)  # fmt: skip


overwrite_option = click.option("--overwrite", is_flag=True, help="Replace a non-empty output folder.")
resume_option = click.option("--resume", is_flag=True, help="Continue a run that stopped; keep what it finished.")


def _option_label(param: click.Parameter | None) -> str:
    """The option's long name, for a one-line error ("value" outside a command)."""
    return max(param.opts, key=len) if param is not None else "value"


class AtLeast(click.ParamType):
    """A whole number >= ``low``; a bad one is a one-line error naming the option (exit 2)."""

    name = "integer"

    def __init__(self, low: int) -> None:
        self.low = low

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> int:
        option = _option_label(param)
        try:
            number = value if isinstance(value, int) and not isinstance(value, bool) else int(str(value), 10)
        except ValueError:
            raise BadInput(f"{option}: must be a whole number, not {value!r}") from None
        if number < self.low:
            raise BadInput(f"{option}: must be at least {self.low}, not {number}")
        return number


class OneOf(click.Choice):
    """``click.Choice`` whose bad value is a one-line error naming the option (no usage lines)."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        if value in self.choices:
            return value
        raise BadInput(f"{_option_label(param)}: must be one of {', '.join(map(str, self.choices))}, not {value!r}")


class OpenUnit(click.ParamType):
    """A number strictly between 0 and 1 (a score cut-off); a bad one is a one-line error naming the option."""

    name = "float"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> float:
        option = _option_label(param)
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise BadInput(f"{option}: must be a number, not {value!r}") from None
        if not 0.0 < number < 1.0:
            raise BadInput(f"{option}: must lie strictly between 0 and 1, not {number:g}")
        return number


workers_option = click.option("--workers", type=AtLeast(1), default=1, show_default=True, help="Worker processes.")


DEVICE_HELP = "cpu, cuda, cuda:N or auto (cuda when there is one)"


def check_device(name: str, option: str = "--device") -> str:
    """``name`` when it is cpu, cuda, cuda:N or auto and, for cuda, this torch sees that device; else BadInput."""
    if not re.fullmatch(r"cpu|auto|cuda(:[0-9]+)?", str(name)):
        raise BadInput(f"{option}: must be cpu, cuda, cuda:N or auto, not {name!r}")
    if name.startswith("cuda"):
        import torch

        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(name.partition(":")[2] or 0)
        if count == 0:
            raise BadInput(f"{option} {name}: no CUDA device is available here; use --device cpu or auto")
        if index >= count:
            raise BadInput(f"{option} {name}: no such CUDA device (this machine has {count}: cuda:0..cuda:{count - 1})")
    return name


class Device(click.ParamType):
    """A torch device by :func:`check_device`; a bad or absent one is a one-line error naming the option."""

    name = "device"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> str:
        return check_device(str(value), _option_label(param))


def device_option(what: str):
    """``--device`` (default ``auto``, the same in every command), for ``what`` (``"the php agent's network"``)."""
    return click.option("--device", type=Device(), default="auto", show_default=True,
                        help=f"Where {what} runs: {DEVICE_HELP}.")  # fmt: skip
