"""The task registry: names → `TaskSpec` (factory, config class, eval protocol), and `make`.

Built-in tasks are listed by name with the module that implements them and are
imported on first use, so ``import symmrl.envs`` works before every task exists. A
task module ``symmrl.envs.<name>`` defines ``TASK = TaskSpec(make_env, ConfigClass,
protocol)``: ``make_env(config, *, randomize) -> Env``, its config (a frozen dataclass,
defaults = reference values) and its `symmrl.envs.protocol.EvalProtocol` (None: the
mean return). `register` adds tasks at run time; `temporary_registry` (a context
manager) restores the registry afterwards, for tests.

MuJoCo Playground envs with a declared symmetry are tasks too, named
``playground:<Playground name>`` (e.g. ``playground:Go1JoystickFlatTerrain``); they
are not listed by `names` (they need the ``playground`` extra and its assets) but
`spec`, `make` and ``python -m symmrl.train --task`` accept them (`PLAYGROUND`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
from collections.abc import Callable, Iterator
from typing import Any

from symmrl.config import replace_checked
from symmrl.envs.base import Env
from symmrl.envs.protocol import RETURNS, EvalProtocol

__all__ = ["PLAYGROUND", "PLAYGROUND_PREFIX", "TaskSpec", "is_task", "make", "make_config",
           "names", "protocol", "register", "spec", "temporary_registry"]


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """A registered task.

    Attributes:
      factory: ``factory(config, *, randomize) -> Env``.
      config_cls: its config, a frozen dataclass (defaults: the reference values).
      protocol: how ``symmrl.eval`` evaluates it; None: `RETURNS`.
    """

    factory: Callable[..., Env]
    config_cls: type
    protocol: EvalProtocol | None = None


_BUILTIN: dict[str, str | None] = {
    "door": "symmrl.envs.door",
    "dribble": "symmrl.envs.dribble",
    "probe": "symmrl.envs.probe",
    "slope": "symmrl.envs.slope",
    "stand_turn": "symmrl.envs.stand_turn",
}
"""Built-in task → its module (defining ``TASK``); None: not implemented yet."""

_REGISTRY: dict[str, TaskSpec | str | None] = dict(_BUILTIN)

PLAYGROUND_PREFIX = "playground:"
PLAYGROUND: dict[str, str] = {
    "Go1JoystickFlatTerrain": "symmrl.envs.playground_go1",
    "Go1JoystickRoughTerrain": "symmrl.envs.playground_go1",
}
"""Playground env → the module declaring its symmetry (``task_spec(name) -> TaskSpec``)."""


def is_task(name: str) -> bool:
    """``name`` is a registered task or a ``playground:`` task of `PLAYGROUND`."""
    if name.startswith(PLAYGROUND_PREFIX):
        return name.removeprefix(PLAYGROUND_PREFIX) in PLAYGROUND
    return name in names()


def _playground_spec(name: str) -> TaskSpec:
    pg = name.removeprefix(PLAYGROUND_PREFIX)
    if pg not in PLAYGROUND:
        raise KeyError(f"no symmetry declared for Playground env {pg!r}; choose one of: "
                       f"{', '.join(PLAYGROUND_PREFIX + k for k in sorted(PLAYGROUND))}")
    return importlib.import_module(PLAYGROUND[pg]).task_spec(pg)


def names(planned: bool = False) -> tuple[str, ...]:
    """Registered task names, sorted; ``planned=True`` adds the built-in tasks that are not
    implemented yet (``make`` raises NotImplementedError for them)."""
    return tuple(sorted(k for k, v in _REGISTRY.items() if planned or v is not None))


def register(name: str, factory: Callable[..., Env], config_cls: type,
             protocol: EvalProtocol | None = None) -> None:
    """Adds a task. ``factory(config, *, randomize: bool) -> Env``.

    Raises:
      ValueError: if ``name`` is already registered (built-in names included), or
        ``config_cls`` is not a dataclass.
    """
    if not (isinstance(config_cls, type) and dataclasses.is_dataclass(config_cls)):
        raise ValueError(f"config_cls for task {name!r} must be a dataclass, got {config_cls!r}")
    if name in _REGISTRY:
        raise ValueError(f"task {name!r} is already registered")
    _REGISTRY[name] = TaskSpec(factory, config_cls, protocol)


def spec(name: str) -> TaskSpec:
    """The `TaskSpec` of a registered task (importing a built-in one's module).

    Raises:
      KeyError: unknown task (the message lists the registered ones).
      NotImplementedError: a listed task whose module is not written yet.
    """
    if name.startswith(PLAYGROUND_PREFIX) and name not in _REGISTRY:
        return _playground_spec(name)
    if name not in _REGISTRY:
        raise KeyError(f"unknown task {name!r}; choose one of: {', '.join(names())}")
    entry = _REGISTRY[name]
    if isinstance(entry, TaskSpec):
        return entry
    if entry is None:
        raise NotImplementedError(f"task {name!r} is not implemented yet")
    task = importlib.import_module(entry).TASK
    if not isinstance(task, TaskSpec):
        raise TypeError(f"{entry}.TASK must be a TaskSpec, got {type(task).__name__}")
    return task


def protocol(name: str) -> EvalProtocol:
    """The task's eval protocol (`RETURNS` if it declares none)."""
    return spec(name).protocol or RETURNS


def make_config(name: str, **overrides: Any) -> Any:
    """The task's default config with checked ``overrides`` (see `replace_checked`)."""
    return replace_checked(spec(name).config_cls(), overrides, where=f"task {name!r}")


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
      symmrl.config.ConfigError: a bad override.
    """
    from symmrl.envs.wrappers import wrap

    task = spec(name)
    env = task.factory(make_config(name, **overrides), randomize=randomize)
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
