"""Typed task configs: checked overrides of frozen dataclasses.

A task config is a frozen dataclass whose field defaults are the reference values.
`replace_checked` applies overrides (from ``make(**overrides)`` or a YAML ``env:``
section) and refuses unknown keys and values of the wrong type, naming the bad key and
the allowed ones. Nested dataclass fields accept a dict of overrides; YAML lists are
accepted for tuple fields; ints are accepted for float fields.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

__all__ = ["ConfigError", "field_docs", "replace_checked"]

C = TypeVar("C")


class ConfigError(ValueError):
    """An override names an unknown key or has a value of the wrong type."""


def replace_checked(cfg: C, overrides: Mapping[str, Any] | None = None, *, where: str = "") -> C:
    """Returns ``cfg`` with ``overrides`` applied, after checking keys and types.

    Args:
      cfg: a frozen dataclass instance.
      overrides: field name → new value; a nested dataclass field takes a dict.
      where: a prefix for error messages (e.g. ``"task 'toy'"``).

    Raises:
      ConfigError: on an unknown key (the message lists the valid keys) or a value whose
        type does not match the field's annotation.
    """
    if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
        raise TypeError(f"expected a dataclass instance, got {type(cfg).__name__}")
    if not overrides:
        return cfg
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


def field_docs(cls: type) -> dict[str, str]:
    """The ``metadata["doc"]`` of each field (empty string when absent), for ``--help``."""
    return {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}


def _coerce(value: Any, tp: Any, name: str) -> Any:
    """Checks ``value`` against annotation ``tp``; returns it, lightly converted."""
    if tp is Any:
        return value
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        errors = []
        for a in args:
            try:
                return _coerce(value, a, name)
            except ConfigError as e:
                errors.append(str(e))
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
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif isinstance(tp, type):
        if isinstance(value, tp):
            return value
    else:  # an annotation we do not check (e.g. a Callable)
        return value
    raise ConfigError(f"{name} must be {_fmt(tp)}; got {value!r} ({type(value).__name__})")


def _fmt(tp: Any) -> str:
    return getattr(tp, "__name__", None) if isinstance(tp, type) else str(tp).replace("typing.", "")
