"""One ``--config FILE`` plus typed flags mechanism, built from a config dataclass.

Every command that takes a config dataclass (``GenConfig``, ``LabelConfig``, the
training and export configs) uses the two pieces here, so flags, files, help texts and
error messages read the same everywhere:

``config_options(Cls, only=None, exclude=(), rename=None)``
    A decorator that adds one typed click option per field of ``Cls`` (``bool`` as
    ``--x/--no-x``; ``int``, ``float``, ``str``; ``tuple``/``list`` as comma-separated
    values, ``-20,-30,40,30``), named ``--field-name`` unless ``rename`` maps the field
    to other declarations (``{"np": "--np"}`` or ``{"image_size": ("-s", "--image-size")}``).
    Help text is the field's trailing comment (or ``metadata["help"]``) with the
    dataclass default shown (``metadata["default_help"]`` replaces a long one;
    ``metadata["metavar"]`` names the value; ``metadata["choices"]`` makes it a
    choice of those values). Nested dataclass fields get no flag; they
    are set by the file or ``--set a.b=value``. It also adds ``--config FILE`` (a JSON
    object, keys as field names, ``-`` or ``_``) and ``--set KEY=VALUE`` (repeatable, any
    field, the value parsed as JSON, else taken as a string). The command receives each
    field under its own name, the file as ``config_file`` and the ``--set`` items as
    ``set_items``, so it takes ``**params``. One config class per command: put other
    settings in it as nested dataclass fields.
``field_option(Cls, name, *decls)``
    One typed option for one field, outside the config (``php gen-data --workers`` is a
    ``RunOptions`` field): same conversion and one-line errors, no ``--config``.
``resolve_config(Cls, params, ctx) -> Cls``
    Defaults, then the file, then ``--set``, then only the flags given on the command
    line (click's ``ParameterSource``); the result is converted by
    :func:`php_cli.dataset.config_io.config_from_dict` (the code that reads a config back
    from an artefact) and the class's ``check()`` runs once. Bad input raises
    :class:`~php_cli.cli.common.BadInput` (exit 2) with one line naming the file or
    option and the key (a NaN or infinite number the user gave is refused here, for
    every command): ``Error: run.json: traffic.max_cars: must be a number, not
    'many'``, ``Error: --nd: must be an integer >= 1, got 0``, ``Error: run.json: unknown
    key 'frame'; known keys: ...``. ``check()`` (or ``validate()``) should raise
    ``ConfigError(key, message)`` so the message names where the bad value came from; a
    plain ``ValueError`` whose message starts with a field's name is put on that field.

A flag's value is converted by ``config_io.convert_value`` too, so ``--bev-range a,b``
and ``"bev_range": "a,b"`` in a file fail with the same message.

Example::

    @dataclass
    class TrainConfig:
        lr: float = 3e-4  # learning rate
        epochs: int = 10  # passes over the dataset
        model: ModelConfig = field(default_factory=ModelConfig)

        def check(self) -> None:
            if not self.lr > 0:
                raise ConfigError("lr", f"must be positive, not {self.lr}")

    @click.command()
    @config_options(TrainConfig, exclude=("model",))
    @output_option()
    def train(output: str, **params: Any) -> None:
        cfg = resolve_config(TrainConfig, params, click.get_current_context())

    # php train --config train.json --set model.width=256 --epochs 3 -o runs/model
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import tokenize
import typing
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import click
from click.core import ParameterSource

from php_cli.cli.common import BadInput, OneOf
from php_cli.dataset.config_io import ConfigError, config_from_dict, convert_value, field_hints, known_keys

CONFIG_PARAM = "config_file"
SET_PARAM = "set_items"
EXPLICIT = (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT)


class FieldType(click.ParamType):
    """A click type for one config field: converts by the field's hint (or its ``parse``)."""

    def __init__(self, hint: Any, key: str, parse: Callable[[Any], Any] | None, metavar: str | None) -> None:
        self.hint, self.key, self.parse, self.metavar = hint, key, parse, metavar
        self.name = _type_name(hint)

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str | None:
        return self.metavar or self.name

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        try:
            if self.parse is not None:
                try:
                    return self.parse(value)
                except (TypeError, ValueError) as e:
                    raise ConfigError(self.key, str(e)) from e
            return convert_value(self.hint, value, self.key, text=True)
        except ConfigError as e:
            raise BadInput(f"{_option_name(param, self.key)}: {e}") from e


def _type_name(hint: Any) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is not None and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return _type_name(rest[0]) if len(rest) == 1 else "VALUE"
    if origin is tuple and args and args[-1] is not Ellipsis:
        return ",".join(_type_name(a) for a in args)
    if origin in (tuple, list):
        return f"{_type_name(args[0]) if args else 'VALUE'},..."
    return {int: "INTEGER", float: "FLOAT", str: "TEXT", bool: "BOOLEAN"}.get(hint, "VALUE")


def _option_name(param: click.Parameter | None, key: str) -> str:
    if isinstance(param, click.Option):
        return max(param.opts, key=len)
    return "--" + key.replace("_", "-")


def field_comments(cls: type) -> dict[str, str]:
    """Field name -> the trailing ``# comment`` of its line in the class body (for help texts)."""
    import inspect

    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    names = {f.name for f in dataclasses.fields(cls)}
    out: dict[str, str] = {}
    depth, line_start, current = 0, True, None
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.INDENT:
            depth += 1
        elif tok.type == tokenize.DEDENT:
            depth -= 1
        elif tok.type == tokenize.NEWLINE:
            line_start, current = True, None
        elif tok.type in (tokenize.NL, tokenize.COMMENT) and current is None:
            pass
        elif tok.type == tokenize.COMMENT and current is not None:
            out.setdefault(current, tok.string.lstrip("#").strip())
        elif line_start:
            line_start = False
            if depth == 1 and tok.type == tokenize.NAME and tok.string in names:
                current = tok.string
    return out


def _default_text(f: dataclasses.Field) -> str | None:
    if "default_help" in f.metadata:
        return f.metadata["default_help"]
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return None
    if isinstance(value, bool):
        return f"--{'' if value else 'no-'}{f.name.replace('_', '-')}"
    if isinstance(value, list | tuple):
        return ",".join(str(v) for v in value) or "none"
    return "none" if value is None else str(value)


def _flag_fields(cls: type, only: Iterable[str] | None, exclude: Iterable[str]) -> list[dataclasses.Field]:
    hints = field_hints(cls)
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    for name in (*(only or ()), *exclude):
        if name not in by_name:
            raise ValueError(f"{cls.__name__} has no field {name!r}")
    chosen = [by_name[n] for n in only] if only is not None else list(by_name.values())
    skip = set(exclude)
    out = []
    for f in chosen:
        if f.name in skip or dataclasses.is_dataclass(hints[f.name]):
            continue
        if _type_name(hints[f.name]) == "VALUE" and "parse" not in f.metadata:
            continue  # no flag for a field of no simple type; --set and the file still reach it
        out.append(f)
    return out


def config_options(
    cls: type,
    *,
    only: Iterable[str] | None = None,
    exclude: Iterable[str] = (),
    rename: Mapping[str, str | tuple[str, ...]] | None = None,
) -> Callable[[Callable], Callable]:
    """Decorator: ``--config``, ``--set`` and one typed option per (chosen) field of ``cls``."""
    hints = field_hints(cls)
    comments = field_comments(cls)
    rename = dict(rename or {})
    decorators = []
    for f in _flag_fields(cls, list(only) if only is not None else None, exclude):
        hint = hints[f.name]
        decls = rename.get(f.name, "--" + f.name.replace("_", "-"))
        decls = (decls,) if isinstance(decls, str) else tuple(decls)
        text = f.metadata.get("help") or comments.get(f.name, "")
        default = _default_text(f)
        if default is not None and "[default:" not in text:  # a help that states its default keeps it
            text = f"{text}  [default: {default}]".strip()
        if hint is bool:
            long = max(decls, key=len)
            option = click.option(
                f"{long}/--no-{long[2:]}", *[d for d in decls if d != long], f.name, default=None,
                help=text,
            )  # fmt: skip
        else:
            kind = FieldType(hint, f.name, f.metadata.get("parse"), f.metadata.get("metavar"))
            if "choices" in f.metadata:  # a closed list: shown in --help, checked as it is parsed
                kind = OneOf(tuple(f.metadata["choices"]))
            option = click.option(*decls, f.name, type=kind, default=None, help=text)
        decorators.append(option)
    decorators.append(
        click.option(
            "--config",
            CONFIG_PARAM,
            type=str,
            default=None,
            metavar="FILE",
            help=f"JSON object of {cls.__name__} keys; --set and flags given override it.",
        )  # fmt: skip
    )
    decorators.append(
        click.option(
            "--set",
            SET_PARAM,
            multiple=True,
            metavar="KEY=VALUE",
            help="Set any config key (a.b for a nested one); VALUE is JSON, else text. Repeatable.",
        )  # fmt: skip
    )

    def decorate(fn: Callable) -> Callable:
        for option in reversed(decorators):
            fn = option(fn)
        return fn

    return decorate


def field_option(cls: type, name: str, *decls: str, **kwargs: Any) -> Callable[[Callable], Callable]:
    """One typed option for the field ``name`` of ``cls``, outside any ``--config`` (e.g. run options).

    The value is converted like a config field's (one-line errors) and passed to the
    command as it is (default: the field's default); ``check()`` is the caller's.
    """
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    hint = field_hints(cls)[name]
    kind = FieldType(hint, name, f.metadata.get("parse"), f.metadata.get("metavar"))
    kwargs.setdefault("help", field_comments(cls).get(name, ""))
    kwargs.setdefault("default", f.default)
    kwargs.setdefault("show_default", True)
    return click.option(*(decls or ("--" + name.replace("_", "-"),)), name, type=kind, **kwargs)


def read_config_file(path: str) -> dict[str, Any]:
    """The JSON object of a ``--config`` file, keys with ``-`` spelled ``_`` (at every level)."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise BadInput(f"{path}: cannot read the config file ({getattr(e, 'strerror', None) or e})") from e
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise BadInput(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from e
    if not isinstance(data, dict):
        raise BadInput(f"{path}: not a JSON object")
    return _normalised(data)


def _normalised(data: Any) -> Any:
    if isinstance(data, dict):
        return {str(k).replace("-", "_"): _normalised(v) for k, v in data.items()}
    return data


def _check_path(cls: type, path: list[str], where: str) -> None:
    """BadInput unless ``path`` names a field of ``cls`` (``["traffic", "max_cars"]``: a nested one)."""
    for depth, key in enumerate(path):
        hints = field_hints(cls)
        dotted = ".".join(path[: depth + 1])
        if key not in hints:
            raise BadInput(f"{where}unknown key {dotted!r}; known keys: {known_keys(cls)}")
        if depth + 1 < len(path):
            nested = _dataclass_of(hints[key])
            if nested is None:
                raise BadInput(f"{where}{dotted!r} is not a nested config; it has no key {path[depth + 1]!r}")
            cls = nested


def _dataclass_of(hint: Any) -> type | None:
    if dataclasses.is_dataclass(hint):
        return hint
    for arg in typing.get_args(hint):
        if dataclasses.is_dataclass(arg):
            return arg
    return None


def _check_file_keys(cls: type, data: dict[str, Any], where: str, prefix: list[str]) -> None:
    """BadInput for the first key of ``data`` (at any depth) that ``cls`` does not have."""
    for key, value in data.items():
        _check_path(cls, [*prefix, key], where)
        if isinstance(value, dict) and _dataclass_of(_hint_at(cls, [*prefix, key])) is not None:
            _check_file_keys(cls, value, where, [*prefix, key])


def _hint_at(cls: type, path: list[str]) -> Any:
    hint: Any = cls
    for key in path:
        hint = field_hints(_dataclass_of(hint))[key]
    return hint


def _parse_set(item: str) -> tuple[list[str], Any]:
    key, sep, text = item.partition("=")
    if not sep or not key.strip():
        raise BadInput(f"--set: {item!r} is not KEY=VALUE (e.g. --set traffic.max_cars=20)")
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        value = text
    return key.strip().replace("-", "_").split("."), value


def _assign(data: dict[str, Any], path: list[str], value: Any) -> None:
    for key in path[:-1]:
        if not isinstance(data.get(key), dict):
            data[key] = {}
        data = data[key]
    data[path[-1]] = value


def _leaves(data: dict[str, Any], prefix: str = "") -> Iterable[str]:
    for key, value in data.items():
        yield f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")


def _under(base: Mapping[str, Any], data: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` laid over ``base``, nested objects merged key by key."""
    out = dict(base)
    for key, value in data.items():
        below = out.get(key)
        out[key] = _under(below, value) if isinstance(below, Mapping) and isinstance(value, Mapping) else value
    return out


def _non_finite(value: Any) -> float | None:
    """The first NaN or infinite number in ``value`` (a number, a sequence, a mapping or a config), else None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = [getattr(value, f.name) for f in dataclasses.fields(value)]
    elif isinstance(value, Mapping):
        value = list(value.values())
    if isinstance(value, list | tuple):
        for item in value:
            found = _non_finite(item)
            if found is not None:
                return found
    return None


def _value_at(cfg: Any, key: str) -> Any:
    for part in key.split("."):
        cfg = cfg.get(part) if isinstance(cfg, Mapping) else getattr(cfg, part, None)
    return cfg


def resolve_config(
    cls: type,
    params: Mapping[str, Any],
    ctx: click.Context,
    base: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
) -> Any:
    """The config of a command: defaults < ``base`` < ``--config`` file < ``--set`` < flags given; checked once.

    :param base: given what the user set (a dict of the keys given, nested), the values that
        replace the dataclass defaults beneath them, e.g. the preset a ``--preset`` names; it
        raises ConfigError naming the key at fault
    """
    data: dict[str, Any] = {}
    source: dict[str, str] = {}  # dotted key -> "file", "--set" or the option's name
    path = params.get(CONFIG_PARAM)
    if path:
        data = read_config_file(path)
        _check_file_keys(cls, data, f"{path}: ", [])
        source.update({key: path for key in _leaves(data)})
    for item in params.get(SET_PARAM) or ():
        keys, value = _parse_set(item)
        _check_path(cls, keys, "--set: ")
        _assign(data, keys, value)
        source[".".join(keys)] = "--set"
    options = {p.name: p for p in ctx.command.params if isinstance(p, click.Option)}
    for f in dataclasses.fields(cls):
        if f.name in options and ctx.get_parameter_source(f.name) in EXPLICIT:
            data[f.name] = params[f.name]
            source[f.name] = _option_name(options[f.name], f.name)

    def where(key: str) -> str:
        parts = key.split(".")
        for n in range(len(parts), 0, -1):
            origin = source.get(".".join(parts[:n]))
            if origin == "--set":
                return f"--set {key}"
            if origin is not None and origin == path:
                return f"{path}: {key}"
            if origin is not None:
                return origin
        return _option_name(options.get(parts[0]), key) if len(parts) == 1 and parts[0] in options else key

    try:
        cfg = config_from_dict(cls, _under(base(data), data) if base is not None else data)
        for key in source:  # NaN and infinity are refused wherever the user gave them (nan compares false)
            bad = _non_finite(_value_at(cfg, key))
            if bad is not None:
                raise ConfigError(key, f"must be a finite number, not {bad}")
        check = getattr(cfg, "check", None) or getattr(cfg, "validate", None)
        if check is not None:
            check()
    except ConfigError as e:
        raise BadInput(f"{where(e.key)}: {e}") from e
    except ValueError as e:  # no key given: the field the message starts with, if any
        first = str(e).split(" ", 1)[0]
        field_names = {f.name for f in dataclasses.fields(cls)}
        raise BadInput(f"{where(first) if first in field_names else cls.__name__}: {e}") from e
    return cfg
