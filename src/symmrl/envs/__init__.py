"""Environments: the pure `Env` contract, thin wrappers, `VecEnv` and the task registry.

``symmrl.envs.make(name, *, num_envs=None, randomize=True, **overrides)`` builds a task;
tasks are imported lazily, on first use.
"""

from symmrl.envs.base import Env, State
from symmrl.envs.config import ConfigError, replace_checked
from symmrl.envs.registry import make, make_config, names, register, temporary_registry
from symmrl.envs.wrappers import VecEnv, replicated_mean, with_params, wrap

__all__ = [
    "ConfigError",
    "Env",
    "State",
    "VecEnv",
    "make",
    "make_config",
    "names",
    "register",
    "replace_checked",
    "replicated_mean",
    "temporary_registry",
    "with_params",
    "wrap",
]
