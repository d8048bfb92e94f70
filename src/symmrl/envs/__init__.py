"""Environments: the pure `Env` contract, thin wrappers, `VecEnv` and the task registry.

Layers, ground up: `robots` (robots as values) → `legged` (`LeggedEnv`: physics, PD,
DR, contacts, pushes, the mirror) → tasks (``stand_turn``, ``probe``) → `wrappers`.
``symmrl.envs.make(name, *, num_envs=None, randomize=True, **overrides)`` builds a task;
tasks are imported lazily, on first use. ``from_playground(env, symmetry)`` turns a
MuJoCo Playground env into a symmrl env (`symmrl.envs.playground`).
"""

from symmrl.config import ConfigError, replace_checked
from symmrl.envs.base import Env, State, with_params
from symmrl.envs.playground import from_playground
from symmrl.envs.registry import (
    make,
    make_config,
    names,
    protocol,
    register,
    spec,
    temporary_registry,
)
from symmrl.envs.wrappers import VecEnv, replicated_mean, wrap

__all__ = [
    "ConfigError",
    "Env",
    "State",
    "VecEnv",
    "make",
    "make_config",
    "from_playground",
    "names",
    "protocol",
    "register",
    "replace_checked",
    "replicated_mean",
    "spec",
    "temporary_registry",
    "with_params",
    "wrap",
]
