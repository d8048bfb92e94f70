"""Gymnasium ids for symmrl's tasks: importing this module registers them.

``symmrl/<Task>-v0`` for every task of `symmrl.envs.names` at import time, the task
name in CamelCase (``stand_turn`` → ``symmrl/StandTurn-v0``, ``probe`` →
``symmrl/Probe-v0``). Each is a *vector* id: its ``vector_entry_point`` is
`symmrl.envs.gym_vector.GymVectorEnv`, so build it with ``gymnasium.make_vec`` (keyword
arguments go to `GymVectorEnv`: ``autoreset_mode``, ``randomize``,
``max_episode_steps`` and task config fields)::

    import gymnasium as gym
    import symmrl.envs.gym_register  # noqa: F401  (registers the ids)
    env = gym.make_vec("symmrl/StandTurn-v0", num_envs=1024, autoreset_mode="NextStep")

or, without the import, with Gymnasium's ``module:id`` form:
``gym.make_vec("symmrl.envs.gym_register:symmrl/StandTurn-v0", num_envs=1024)``. There
are no single-env ids (``gymnasium.make``): a symmrl env is batched on the accelerator.
Tasks registered later (`symmrl.envs.register`) get their id from `register_all`.
"""

from __future__ import annotations

from symmrl._extras import require
from symmrl.envs.registry import names

gym = require("gymnasium", "gym")  # pip install 'symmrl[gym]'

NAMESPACE = "symmrl"
VERSION = 0
ENTRY_POINT = "symmrl.envs.gym_vector:GymVectorEnv"


def gym_id(task: str) -> str:
    """The Gymnasium id of a symmrl task: ``symmrl/<CamelCase>-v0``."""
    camel = "".join(part[:1].upper() + part[1:] for part in task.split("_"))
    return f"{NAMESPACE}/{camel}-v{VERSION}"


def register_all() -> tuple[str, ...]:
    """Registers the id of every task in `symmrl.envs.names` that has none yet.

    Returns:
      The ids of all those tasks, sorted like the task names.
    """
    ids = []
    for task in names():
        env_id = gym_id(task)
        if env_id not in gym.registry:
            gym.register(env_id, vector_entry_point=ENTRY_POINT, kwargs={"task": task})
        ids.append(env_id)
    return tuple(ids)


IDS = register_all()
"""The ids registered on import."""
