"""Configs: the one way a frozen config dataclass becomes CLI options, takes overrides and is validated.

A config is a frozen dataclass beside the code that uses it, each field documented in its docstring's
``Attributes:`` section (Google style; inherited fields take their parent's text). From it:

* :func:`add_options` adds ``--field-name VALUE`` for every top-level field (help text and accepted values
  from the docstring and the type hint), ``--name VALUE`` for the nested fields a command names (``train
  gail``'s ``--seed``, ``--iterations``, ``--batch-size`` are ``trpo.seed``, ``trpo.iterations``,
  ``trpo.batch_size``) and ``--set a.b=VALUE`` for any field, nested ones included;
* :func:`overrides_from_args` collects what was given, :func:`apply_overrides` parses each value by the
  field's type hint (``bool``, ``int``, ``float``, ``str``, ``Literal``, ``tuple[int, ...]``, ``X | None``)
  and returns a new config (``dataclasses.replace``: nothing is merged by hand);
* validation has one style: ``__post_init__`` calls :func:`check` (``Literal`` choices from the hints, plus
  the numeric rules the config names), so a config that exists is valid; a bad value is a
  :class:`~smoothpolicy.runio.UsageError`, one sentence naming the field, the value and what is accepted.

Presets are named config instances (:class:`Presets`, or a table of frozen instances such as VERONICA's
``QUICK``/``PAPER`` per task): a function of the context (task or environment) that returns a config, never a
dict merged into another. :func:`field_defaults` gives every field's default as JSON (what a ``config.json``
written before a field existed stands for).

Ground floor: standard library only (plus :mod:`smoothpolicy.runio` for the error type).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import types
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Literal

from smoothpolicy.runio import UsageError

_DEST = "cfg__"


# ------------------------------------------------------------------------------------------ fields
def field_docs(cls: type) -> dict[str, str]:
    """``{field: one-line help}`` from the ``Attributes:`` sections of ``cls`` and its bases."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        doc = klass.__dict__.get("__doc__") or ""
        if "Attributes:" not in doc:
            continue
        body = doc.split("Attributes:", 1)[1]
        for name, text in re.findall(r"^\s{8}(\w+): (.+?)(?=^\s{8}\w+: |^\s{0,7}\S|\Z)", body, re.S | re.M):
            out[name] = " ".join(text.split())
    return out


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _optional(hint: Any) -> tuple[Any, bool]:
    """``(X, True)`` for ``X | None``, else ``(hint, False)``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0], True
    return hint, False


def leaf_fields(cls: type, prefix: str = "") -> list[tuple[str, Any]]:
    """Every settable field of ``cls`` as ``(dotted name, type hint)``, nested configs expanded."""
    out = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            out += leaf_fields(hint, f"{prefix}{f.name}.")
        else:
            out.append((prefix + f.name, hint))
    return out


def accepted(hint: Any) -> str:
    """What a value of type ``hint`` may be, in words."""
    inner, optional = _optional(hint)
    if typing.get_origin(inner) is Literal:
        text = "one of " + ", ".join(map(str, typing.get_args(inner)))
    elif typing.get_origin(inner) is tuple:
        text = "comma-separated integers (e.g. 64,64; spaces also work on the command line: 64 64)"
    else:
        text = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
            inner, str(inner)
        )
    return text + (" or none" if optional else "")


def parse_value(key: str, text: str, hint: Any) -> Any:
    """The value of field ``key`` (type ``hint``) written as ``text``; :class:`UsageError` if it is not one."""
    inner, optional = _optional(hint)
    if optional and text.strip().lower() in ("none", "null", ""):
        return None
    origin = typing.get_origin(inner)
    try:
        if inner is bool:
            low = text.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
        elif inner is int:
            return int(text)
        elif inner is float:
            return float(text)
        elif inner is str:
            return text
        elif origin is Literal:
            if text in typing.get_args(inner):
                return text
        elif origin is tuple:
            item = typing.get_args(inner)[0]
            return tuple(item(v) for v in text.split(",") if v.strip())
        else:  # pragma: no cover - every config field has one of the types above (a test checks)
            raise UsageError(f"config field {key!r} has a type this parser does not handle ({hint}).")
    except ValueError:
        pass
    raise UsageError(f"{key} must be {accepted(hint)}, got {text!r}.")


def apply_overrides(config: Any, overrides: Mapping[str, Any]) -> Any:
    """A copy of the frozen dataclass ``config`` with fields set (``a.b`` for nested fields); string values
    are parsed by the field's type, other values used as they are. The new config validates itself.

    Raises:
        UsageError: an unknown field or a bad value (one sentence).
    """
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        names = [f.name for f in dataclasses.fields(config)]
        if head not in names:
            raise UsageError(f"unknown config field {key!r}; accepted: {', '.join(sorted(names))}.")
        current = getattr(config, head)
        if rest:
            if not dataclasses.is_dataclass(current):
                raise UsageError(f"config field {head!r} has no sub-fields; cannot set {key!r}.")
            new = apply_overrides(current, {rest: value})
        else:
            new = parse_value(key, value, _hints(type(config))[head]) if isinstance(value, str) else value
        config = dataclasses.replace(config, **{head: new})
    return config


def field_defaults(cls: type) -> dict[str, Any]:
    """The default of every field of the config class ``cls`` as JSON (nested configs as dicts; tuples as
    lists); fields without a default are left out. What a ``config.json`` written before a field existed
    stands for: a field is added with the default that keeps the earlier behaviour."""
    import json

    out: dict[str, Any] = {}
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out[f.name] = field_defaults(hints[f.name])
        elif f.default is not dataclasses.MISSING:
            out[f.name] = json.loads(json.dumps(f.default, default=list))
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
            out[f.name] = json.loads(
                json.dumps(
                    dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value, default=list
                )
            )
    return out


# ------------------------------------------------------------------------------------ validation
def check(
    config: Any,
    *,
    positive_int: Iterable[str] = (),
    nonneg_int: Iterable[str] = (),
    positive: Iterable[str] = (),
    nonneg: Iterable[str] = (),
    unit: Iterable[str] = (),
    fraction: Iterable[str] = (),
    widths: Iterable[str] = (),
) -> None:
    """Validate ``config`` (call from ``__post_init__``): every ``Literal`` field holds one of its values, and
    the named fields follow their rule — ``positive_int`` ≥ 1, ``nonneg_int`` ≥ 0, ``positive`` > 0,
    ``nonneg`` finite ≥ 0, ``unit`` in (0, 1], ``fraction`` in [0, 1], ``widths`` one or more positive ints.

    Raises:
        UsageError: the first bad field, in one sentence.
    """
    for name, hint in _hints(type(config)).items():
        inner, optional = _optional(hint)
        value = getattr(config, name)
        if typing.get_origin(inner) is Literal and not (optional and value is None):
            if value not in typing.get_args(inner):
                raise UsageError(f"{name} must be one of {accepted(inner)[7:]}, got {value!r}.")

    def bad(name: str, what: str) -> UsageError:
        return UsageError(f"{name} must be {what}, got {getattr(config, name)!r}.")

    def number(name: str) -> float:
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad(name, "a number")
        return float(value)

    for name in positive_int:
        if not isinstance(getattr(config, name), int) or getattr(config, name) < 1:
            raise bad(name, "an integer >= 1")
    for name in nonneg_int:
        if not isinstance(getattr(config, name), int) or getattr(config, name) < 0:
            raise bad(name, "an integer >= 0")
    for name in positive:
        if not number(name) > 0:
            raise bad(name, "> 0")
    for name in nonneg:
        v = number(name)
        if not (v >= 0 and math.isfinite(v)):
            raise bad(name, "a finite number >= 0")
    for name in unit:
        if not 0 < number(name) <= 1:
            raise bad(name, "in (0, 1]")
    for name in fraction:
        if not 0 <= number(name) <= 1:
            raise bad(name, "in [0, 1]")
    for name in widths:
        value = getattr(config, name)
        if not value or any(int(h) < 1 for h in value):
            raise bad(name, "one or more positive widths")


# ----------------------------------------------------------------------------------------- presets
class Presets:
    """Named config instances: ``presets(name, **context) -> config``.

    Args:
        what: what the presets configure (named in errors), e.g. ``"TRPO"``.
        **named: ``name -> factory(**context) -> config`` (``quick`` for a 2-core laptop, ``paper`` for the
            papers' settings).
    """

    def __init__(self, what: str, **named: Callable[..., Any]):
        self.what = what
        self.named = named

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.named)

    def __call__(self, name: str, **context: Any) -> Any:
        if name not in self.named:
            raise UsageError(f"--preset must be one of {', '.join(self.named)}, got {name!r}.")
        return self.named[name](**context)


# -------------------------------------------------------------------------------------------- CLI
def option_name(field: str) -> str:
    return "--" + field.replace("_", "-")


def _field_of(cls: type, dotted: str) -> tuple[Any, str]:
    """``(type hint, help text)`` of the field ``dotted`` (``a.b`` for a nested one) of ``cls``."""
    *head, last = dotted.split(".")
    for part in head:
        cls = _hints(cls)[part]
        if not dataclasses.is_dataclass(cls):
            raise ValueError(f"{part!r} of {dotted!r} is not a nested config")
    hints = _hints(cls)
    if last not in hints:
        raise ValueError(f"{cls.__name__} has no field {last!r} ({dotted!r})")
    return hints[last], field_docs(cls).get(last, "")


def _add_field_option(group: Any, option: str, dotted: str, hint: Any, text: str) -> None:
    inner, _ = _optional(hint)
    if typing.get_origin(inner) in (Literal, tuple) or inner is bool:
        text = f"{text} Accepted: {accepted(hint)}."
    many = typing.get_origin(inner) is tuple  # --hidden 64,64 or --hidden 64 64
    group.add_argument(
        option_name(option), dest=_DEST + dotted, default=argparse.SUPPRESS,
        metavar="W" if many else option.upper(), nargs="+" if many else None,
        help=text.replace("%", "%%") or None,
    )  # fmt: skip


def add_options(
    parser: argparse.ArgumentParser,
    cls: type,
    *,
    skip: Sequence[str] = (),
    nested: Sequence[str] = (),
    title: str = "configuration (override the preset)",
    sets: bool = True,
) -> None:
    """``--field-name VALUE`` for every top-level, non-nested field of ``cls`` not in ``skip`` (values are
    parsed by :func:`apply_overrides`, so a bad one is one sentence and exit 2), ``--name VALUE`` for each
    nested field in ``nested`` (``trpo.iterations`` -> ``--iterations``, its help from the nested config's
    docstring; the name must not be a top-level field's), and (``sets=True``) ``--set a.b=VALUE``
    (repeatable) for any field, nested ones included. ``title=None``: no group heading."""
    group = parser.add_argument_group(title) if title else parser
    docs = field_docs(cls)
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or dataclasses.is_dataclass(hints[f.name]):
            continue
        _add_field_option(group, f.name, f.name, hints[f.name], docs.get(f.name, ""))
    for dotted in nested:
        short = dotted.rsplit(".", 1)[-1]
        if short in hints:
            raise ValueError(f"--{short} of {dotted!r} would shadow the field {short!r} of {cls.__name__}")
        hint, text = _field_of(cls, dotted)
        _add_field_option(group, short, dotted, hint, f"{text} ({dotted})".strip())
    if not sets:
        return
    group.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE",
        help="set any config field, nested ones as a.b=VALUE (e.g. trpo.batch_size=2000); repeatable",
    )  # fmt: skip


def parse_sets(pairs: Sequence[str] | None) -> dict[str, str]:
    """``["a.b=1", ...] -> {"a.b": "1"}``; :class:`UsageError` for a pair without ``=``."""
    out: dict[str, str] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set {pair!r} must look like FIELD=VALUE (e.g. --set batch_size=2000).")
        out[key.strip()] = value.strip()
    return out


def overrides_from_args(args: argparse.Namespace) -> dict[str, str]:
    """The fields given on the command line: the options of :func:`add_options` (``--field-name``, and the
    nested fields' own options) first, then ``--set`` pairs (a later one wins)."""
    out = {
        k[len(_DEST) :]: ",".join(v) if isinstance(v, list) else v
        for k, v in vars(args).items()
        if k.startswith(_DEST)
    }
    out.update(parse_sets(getattr(args, "set", None)))
    return out


__all__ = [
    "Presets",
    "accepted",
    "add_options",
    "apply_overrides",
    "check",
    "field_defaults",
    "field_docs",
    "leaf_fields",
    "option_name",
    "overrides_from_args",
    "parse_sets",
    "parse_value",
]
