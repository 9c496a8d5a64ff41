"""Config dataclasses as saved in every artefact: a JSON object to a typed dataclass.

``config_from_dict(cls, data)`` builds a config dataclass from a JSON object (a
``meta/info.json`` entry, a ``--config`` file): each value is checked against the
field's type hint and a wrong one raises :class:`ConfigError` naming the dotted key
(``"traffic.max_cars"``). Missing keys take the field's default; unknown keys are an
error. Supported hints: ``bool``, ``int`` (a float with a whole value is accepted),
``float``, ``str``, ``X | None``, ``tuple[X, ...]`` / ``tuple[X, Y]`` and ``list[X]``
(a JSON list or a comma-separated string, ``"-20,-30,40,30"``), a nested config
dataclass (a JSON object, recursively) and anything else passed through unchanged. A
field whose ``metadata`` has ``"parse"`` (a function of the raw value that raises
``ValueError``) is converted by it instead, e.g. ``"224x160"`` for an image size.

``convert_value(hint, value, key)`` converts one value; the CLI's typed options use it,
so a flag and a file entry are read by the same code.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any


class ConfigError(ValueError):
    """A configuration value is wrong; ``key`` names it (``"frames"``, ``"traffic.density"``)."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


def field_hints(cls: type) -> dict[str, Any]:
    """Field name -> resolved type hint of the dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def known_keys(cls: type) -> str:
    return ", ".join(sorted(f.name for f in dataclasses.fields(cls)))


def config_from_dict(cls: type, data: Any, prefix: str = "") -> Any:
    """The dataclass ``cls`` from the JSON object ``data``; raises ConfigError naming the key.

    :param prefix: dotted path of ``data`` inside an enclosing config, for messages
    """
    if not isinstance(data, dict):
        raise ConfigError(prefix.rstrip("."), f"must be an object, not {_kind(data)}")
    hints = field_hints(cls)
    for key in data:
        if key not in hints:
            raise ConfigError(f"{prefix}{key}", f"unknown key; known keys: {known_keys(cls)}")
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        parse = by_name[key].metadata.get("parse")
        kwargs[key] = (
            _parsed(parse, value, f"{prefix}{key}") if parse else convert_value(hints[key], value, f"{prefix}{key}")
        )
    return cls(**kwargs)


def _parsed(parse: Any, value: Any, key: str) -> Any:
    try:
        return parse(value)
    except ConfigError:
        raise
    except (TypeError, ValueError) as e:
        raise ConfigError(key, str(e)) from e


def convert_value(hint: Any, value: Any, key: str, text: bool = False) -> Any:
    """``value`` (a JSON value) as the type ``hint``; ConfigError naming ``key`` if it is not one.

    :param text: ``value`` was typed on a command line, so a string may spell a number or a
        boolean (``"3"``, ``"true"``); elements of a comma-separated string always may
    """
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            return value
        return convert_value(rest[0], value, key, text)
    if dataclasses.is_dataclass(hint):
        return config_from_dict(hint, value, f"{key}.")
    if origin in (tuple, list):
        items, text = _items(value, key, text)
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(items) != len(args):
                raise ConfigError(key, f"must be {len(args)} values, not {len(items)} ({value!r})")
            return tuple(convert_value(a, v, key, text) for a, v in zip(args, items, strict=True))
        item = args[0] if args else Any
        out = [convert_value(item, v, key, text) for v in items]
        return tuple(out) if origin is tuple else out
    if text and isinstance(value, str):
        value = _from_text(hint, value)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, not {value!r}")
        return value
    if hint is int or hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"must be a number, not {value!r}")
        if hint is int:
            if not math.isfinite(value) or value != int(value):  # int(nan) and int(inf) raise, naming no key
                raise ConfigError(key, f"must be a whole number, not {value!r}")
            return int(value)
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, not {value!r}")
        return value
    return value


def _items(value: Any, key: str, text: bool) -> tuple[list[Any], bool]:
    """The elements of a list value, and whether they are text to parse (from a comma-separated string)."""
    if isinstance(value, str):
        return [v.strip() for v in value.split(",") if v.strip()], True
    if isinstance(value, list | tuple):
        return list(value), text
    raise ConfigError(key, f"must be a list or a comma-separated string, not {value!r}")


def _from_text(hint: Any, text: str) -> Any:
    """A number or boolean spelled as text, if ``hint`` wants one; else the text unchanged."""
    if hint is bool and text.lower() in ("true", "false"):
        return text.lower() == "true"
    if hint is int or hint is float:
        for kind in (int, float):
            try:
                return kind(text)
            except ValueError:
                pass
    return text


def _kind(value: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string"}.get(type(value), type(value).__name__)
