"""Typed configs: checked overrides of frozen dataclasses, and their field docs.

Every config in symmrl (`PPOConfig`, `TrainConfig`, each task's config) is a frozen
dataclass whose defaults are the reference values and whose fields are documented by
an attribute docstring (the string literal after the field). One mechanism applies
overrides to all of them, from YAML presets, ``make(**overrides)`` and the command
line's ``--env KEY=VALUE``:

* `replace_checked` refuses unknown keys and values of the wrong type, naming the bad
  key and the allowed ones. Nested dataclass fields take a dict of overrides; YAML lists
  are accepted for tuple fields; ints for float fields, and so are strings written as
  numbers (PyYAML, a YAML 1.1 reader, reads ``1e-4`` as the string ``'1e-4'``).
* `check_fields` runs the same type checks on a dataclass instance built directly (its
  ``__post_init__`` calls it), so ``PPOConfig(num_envs=True)`` is refused too.
* `merge_overrides` merges nested override dicts (a later ``reward_scales.upright``
  keeps the earlier ``reward_scales.collision``).
* `field_docs` reads the attribute docstrings (tyro shows the same strings in
  ``--help``); `describe` formats a config's fields, defaults and docs for ``--help``.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import re
import textwrap
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

__all__ = ["ConfigError", "check_fields", "describe", "field_docs", "merge_overrides",
           "replace_checked"]

C = TypeVar("C")


class ConfigError(ValueError):
    """An override names an unknown key or has a value of the wrong type."""


def replace_checked(cfg: C, overrides: Mapping[str, Any] | None = None, *, where: str = "") -> C:
    """Returns ``cfg`` with ``overrides`` applied, after checking keys and types.

    Args:
      cfg: a frozen dataclass instance.
      overrides: field name → new value; a nested dataclass field takes a dict.
      where: a prefix for error messages (e.g. ``"task 'probe'"``).

    Raises:
      ConfigError: on an unknown key (the message lists the valid keys) or a value whose
        type does not match the field's annotation.
    """
    if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
        raise TypeError(f"expected a dataclass instance, got {type(cfg).__name__}")
    if not overrides:
        return cfg
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{where or type(cfg).__name__} must be a mapping of overrides, "
                          f"got {overrides!r}")
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    hints = typing.get_type_hints(type(cfg))
    prefix = f"{where}: " if where else ""
    unknown = sorted(k for k in overrides if k not in fields)
    if unknown:
        raise ConfigError(
            f"{prefix}unknown config key(s) {', '.join(map(repr, unknown))} for "
            f"{type(cfg).__name__}; valid keys: {', '.join(fields)}"
        )
    changes = {}
    for key, value in overrides.items():
        tp = hints.get(key, Any)
        current = getattr(cfg, key)
        if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
            changes[key] = replace_checked(current, value, where=f"{where}.{key}" if where else key)
        else:
            changes[key] = _coerce(value, tp, f"{prefix}{type(cfg).__name__}.{key}")
    return dataclasses.replace(cfg, **changes)


def check_fields(cfg: Any, skip: tuple[str, ...] = ()) -> None:
    """Checks every field of the dataclass instance ``cfg`` (but ``skip``) against its
    annotation as `replace_checked` does, and stores the lightly converted value (an int
    for a float field becomes a float, a list for a tuple field a tuple); for a frozen
    dataclass's ``__post_init__``.

    Raises:
      ConfigError: naming the field, the allowed type and the value.
    """
    hints = _hints(type(cfg))
    for f in dataclasses.fields(cfg):
        if f.name in skip:
            continue
        value = getattr(cfg, f.name)
        new = _coerce(value, hints.get(f.name, Any), f"{type(cfg).__name__}.{f.name}")
        if new is not value:
            object.__setattr__(cfg, f.name, new)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def merge_overrides(*layers: Mapping[str, Any] | None) -> dict[str, Any]:
    """Later layers win key by key; nested mappings are merged, not replaced."""
    out: dict[str, Any] = {}
    for layer in layers:
        for k, v in (layer or {}).items():
            if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
                out[k] = merge_overrides(out[k], v)
            else:
                out[k] = dict(v) if isinstance(v, Mapping) else v
    return out


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstring of each field of dataclass ``cls`` ("" when absent).

    A field declared again in a subclass takes the subclass's docstring, if it has one.
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if dataclasses.is_dataclass(klass):
            docs.update({k: v for k, v in _attribute_docstrings(klass).items() if v})
    return {f.name: docs.get(f.name, "") for f in dataclasses.fields(cls)}


def describe(cfg: Any, prefix: str = "") -> list[str]:
    """``--help`` lines for a config instance: ``key (type, default): doc``, one per field
    (nested dataclasses as ``key.sub``)."""
    lines = []
    hints = typing.get_type_hints(type(cfg))
    docs = field_docs(type(cfg))
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            lines.extend(describe(value, f"{prefix}{f.name}."))
            continue
        lines.append(f"{prefix}{f.name} ({_fmt(hints.get(f.name, Any))}, default "
                     f"{_plain(value)}): {docs[f.name]}")
    return lines


@functools.cache
def _attribute_docstrings(cls: type) -> dict[str, str]:
    """``{field: docstring}`` from the class body's source (a string literal right
    after an annotated assignment)."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):  # no source (built at run time)
        return {}
    body = ast.parse(source).body[0].body
    out = {}
    for stmt, nxt in zip(body, body[1:], strict=False):
        if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)):
            out[stmt.target.id] = " ".join(inspect.cleandoc(nxt.value.value).split())
    return out


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def _coerce(value: Any, tp: Any, name: str) -> Any:
    """Checks ``value`` against annotation ``tp``; returns it, lightly converted."""
    if tp is Any:
        return value
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        for a in args:
            try:
                return _coerce(value, a, name)
            except ConfigError:
                pass
        raise ConfigError(f"{name} must be {_fmt(tp)}; got {value!r} ({type(value).__name__})")
    if origin is typing.Literal:
        if value in args and not (isinstance(value, bool) and not any(a is value for a in args)):
            return value
        raise ConfigError(f"{name} must be one of {list(args)}; got {value!r}")
    if tp is type(None):
        if value is None:
            return None
        raise ConfigError(f"{name} must be None; got {value!r}")
    if origin is tuple:
        if not isinstance(value, (tuple, list)):
            raise ConfigError(f"{name} must be {_fmt(tp)}; got {value!r} ({type(value).__name__})")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{name}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise ConfigError(f"{name} must have {len(args)} entries ({_fmt(tp)}); got {value!r}")
        if not args:
            return tuple(value)
        return tuple(_coerce(v, a, f"{name}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
            return float(value.strip().replace("_", ""))
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif isinstance(tp, type):
        if isinstance(value, tp):
            return value
    else:  # an annotation we do not check (e.g. a Callable)
        return value
    raise ConfigError(f"{name} must be {_fmt(tp)}; got {value!r} ({type(value).__name__})")


_NUMBER = re.compile(r"[-+]?(\d[\d_]*\.?[\d_]*|\.\d[\d_]*)([eE][-+]?\d+)?")
"""A decimal number as YAML 1.2 writes it (``1e-4``, ``2.5E3``, ``-.5``): PyYAML follows
YAML 1.1, which reads a float without a dot in the mantissa as a string."""


def _fmt(tp: Any) -> str:
    return getattr(tp, "__name__", None) if isinstance(tp, type) else str(tp).replace("typing.", "")
