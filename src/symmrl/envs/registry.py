"""The task registry: names → (factory, config class), and `make`.

Built-in tasks are listed by name with the module that implements them and are
imported on first use, so ``import symmrl.envs`` works before every task exists. A
task module ``symmrl.envs.<name>`` provides ``make_env(config, *, randomize) -> Env``
and its config class (a frozen dataclass, defaults = reference values), named in
`_BUILTIN`. `register` adds tasks at run time; `temporary_registry` (a context
manager) restores the registry afterwards, for tests.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
from collections.abc import Callable, Iterator
from typing import Any

from symmrl.envs.base import Env
from symmrl.envs.config import replace_checked

__all__ = ["TaskSpec", "make", "make_config", "names", "protocol", "register",
           "temporary_registry"]


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """A registered task: ``factory(config, *, randomize) -> Env`` and its config class."""

    factory: Callable[..., Env]
    config_cls: type


@dataclasses.dataclass(frozen=True)
class _Lazy:
    """A built-in task resolved on first use; ``module is None``: not implemented yet."""

    module: str | None
    factory: str = "make_env"
    config_cls: str = ""


_BUILTIN: dict[str, _Lazy] = {
    "door": _Lazy(None),
    "dribble": _Lazy(None),
    "probe": _Lazy("symmrl.envs.probe", "make_env", "ProbeConfig"),
    "slope": _Lazy(None),
    "stand_turn": _Lazy("symmrl.envs.stand_turn", "make_env", "StandTurnConfig"),
    "toy": _Lazy("symmrl.envs.toy", "make_env", "ToyConfig"),
}

_REGISTRY: dict[str, TaskSpec | _Lazy] = dict(_BUILTIN)

_PROTOCOLS: dict[str, str] = {"stand_turn": "symmrl.envs.stand_turn_eval:eval_protocol"}
"""Evaluation protocols (``module:factory`` of a `symmrl.evaluation.EvalProtocol`)."""


def protocol(name: str) -> Callable[..., Any] | None:
    """The task's evaluation-protocol factory, or None (the mean return is evaluated)."""
    _spec(name)  # an unknown task is an error naming the registered ones
    path = _PROTOCOLS.get(name)
    if path is None:
        return None
    module, fn = path.split(":")
    return getattr(importlib.import_module(module), fn)
_resolving: str | None = None  # the built-in task whose module is being imported


def names(planned: bool = False) -> tuple[str, ...]:
    """Registered task names, sorted; ``planned=True`` adds the built-in tasks that are not
    implemented yet (``make`` raises NotImplementedError for them)."""
    return tuple(sorted(k for k, v in _REGISTRY.items()
                        if planned or not (isinstance(v, _Lazy) and v.module is None)))


def register(name: str, factory: Callable[..., Env], config_cls: type) -> None:
    """Adds a task. ``factory(config, *, randomize: bool) -> Env``.

    Raises:
      ValueError: if ``name`` is already registered (built-in names included; a built-in
        task's module may register its own name while it is first imported), or
        ``config_cls`` is not a dataclass.
    """
    if not (isinstance(config_cls, type) and dataclasses.is_dataclass(config_cls)):
        raise ValueError(f"config_cls for task {name!r} must be a dataclass, got {config_cls!r}")
    if name in _REGISTRY and name != _resolving:
        raise ValueError(f"task {name!r} is already registered")
    _REGISTRY[name] = TaskSpec(factory, config_cls)


def _spec(name: str) -> TaskSpec:
    if name not in _REGISTRY:
        raise KeyError(f"unknown task {name!r}; choose one of: {', '.join(names())}")
    entry = _REGISTRY[name]
    if isinstance(entry, TaskSpec):
        return entry
    if entry.module is None:
        raise NotImplementedError(f"task {name!r} is not implemented yet")
    global _resolving
    _resolving = name
    try:
        mod = importlib.import_module(entry.module)
    finally:
        _resolving = None
    again = _REGISTRY.get(name)
    if isinstance(again, TaskSpec):  # the module registered itself on import
        return again
    return TaskSpec(getattr(mod, entry.factory), getattr(mod, entry.config_cls))


def make_config(name: str, **overrides: Any) -> Any:
    """The task's default config with checked ``overrides`` (see `replace_checked`)."""
    spec = _spec(name)
    return replace_checked(spec.config_cls(), overrides, where=f"task {name!r}")


def make(name: str, *, num_envs: int | None = None, randomize: bool = True, **overrides: Any):
    """Builds a task.

    Args:
      name: a registered task (see `names`).
      num_envs: None for the pure, unbatched env; else a `VecEnv` of that many envs with
        all wrappers applied (NaN guard, history, time limit, auto-reset).
      randomize: passed to the task factory; False turns domain randomization off
        (nominal parameters).
      **overrides: task config fields (unknown keys and wrong types are errors).

    Raises:
      KeyError: unknown task (the message lists the registered ones).
      NotImplementedError: a listed task whose module is not written yet.
      symmrl.envs.config.ConfigError: a bad override.
    """
    from symmrl.envs.wrappers import wrap

    spec = _spec(name)
    config = replace_checked(spec.config_cls(), overrides, where=f"task {name!r}")
    env = spec.factory(config, randomize=randomize)
    if num_envs is None:
        return env
    return wrap(env, num_envs)


@contextlib.contextmanager
def temporary_registry() -> Iterator[None]:
    """Restores the registry on exit: ``with temporary_registry(): register(...)``."""
    saved = dict(_REGISTRY)
    try:
        yield
    finally:
        _REGISTRY.clear()
        _REGISTRY.update(saved)
