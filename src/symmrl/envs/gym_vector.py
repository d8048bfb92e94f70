"""A Gymnasium ``VectorEnv`` over a symmrl task, for RL libraries built on Gymnasium.

The whole batch steps in one jitted call on the accelerator (symmrl's own wrappers:
NaN guard, history, time limit, auto-reset with the task's ``carry_over``); observations,
rewards and flags come back as NumPy arrays. ``env.symmetry`` (the task's `MDPSymmetry`)
is exposed for libraries that want to augment with it.

  from symmrl.envs.gym_vector import GymVectorEnv
  env = GymVectorEnv("stand_turn", num_envs=1024, autoreset_mode="NextStep")
  obs, info = env.reset(seed=0)
  obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Two of Gymnasium's autoreset modes (``gymnasium.vector.AutoresetMode``, or its value):

* ``SAME_STEP`` (the default): an env resets in the step its episode ends; the returned
  observation is the new episode's, and ``info["final_obs"]`` (an object array, set where
  ``info["_final_obs"]``) holds the finished episode's last one, ``info["final_info"]``
  its ``critic_obs``.
* ``NEXT_STEP`` (what Gymnasium's own vector wrappers, e.g.
  ``gymnasium.wrappers.vector.NormalizeObservation``, require): the step an episode ends
  returns its last observation; the next ``step`` returns the new episode's first
  observation for that env, with reward 0 and both flags False, and ignores its action.
  That env's physics does not advance in that call (the batch still runs as one
  program; the env's result is discarded), so its next episode is the one SAME_STEP
  would give.

``info["critic_obs"]`` (``[B, critic_obs_size]``) is the critic's observation (actor obs +
privileged extras) matching the returned ``obs``. The action space is bounded by the
task's clip (`symmrl.envs.base.Env.action_limit`: ±100 for the CyberDog2 tasks and ±10
for dribble, as the reference's ``clip_actions``, ±1 for probe), unbounded where a task
does not clip.
`symmrl.envs.gym_register` registers a Gymnasium id for every task
(``gymnasium.make_vec("symmrl/StandTurn-v0", num_envs=N)``).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from symmrl._extras import require
from symmrl.envs.base import Env

gym = require("gymnasium", "gym")  # pip install 'symmrl[gym]'
AutoresetMode, VectorEnv = gym.vector.AutoresetMode, gym.vector.VectorEnv
MODES = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
"""The autoreset modes `GymVectorEnv` supports."""


def parse_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """``mode`` as an `AutoresetMode` (the enum, its value ``"NextStep"`` or its name).

    Raises:
      ValueError: a mode that is not one of `MODES` (the message names them).
    """
    if isinstance(mode, str):
        by_name = {m.name.lower(): m for m in AutoresetMode} | {m.value.lower(): m
                                                               for m in AutoresetMode}
        mode = by_name.get(mode.lower(), mode)
    if mode not in MODES:
        raise ValueError(f"unsupported autoreset_mode {mode!r}; choose one of: "
                         f"{', '.join(m.value for m in MODES)}")
    return mode


class GymVectorEnv(VectorEnv):
    """A symmrl task behind the Gymnasium vector API (see the module docstring).

    Args:
      task: a registered task name (built with `symmrl.envs.make`) or a pure `Env`.
      num_envs: the batch size.
      autoreset_mode: ``SAME_STEP`` (default) or ``NEXT_STEP``, an `AutoresetMode` or its
        value (``"SameStep"``, ``"NextStep"``).
      randomize: domain randomisation on (passed to `symmrl.envs.make`).
      max_episode_steps: the time limit in steps (default: the task's).
      **overrides: task config fields, as for `symmrl.envs.make`.
    """

    def __init__(self, task: str | Env, num_envs: int, *,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
                 randomize: bool = True, max_episode_steps: int | None = None,
                 **overrides: Any):
        from symmrl.envs import make, wrap

        mode = parse_autoreset_mode(autoreset_mode)
        if isinstance(task, str):
            task = make(task, randomize=randomize, **overrides)
        elif overrides:
            raise ValueError("overrides need a task name, not an env object")
        self.env = wrap(task, num_envs, episode_length=max_episode_steps)
        self.num_envs = self.env.num_envs
        self.symmetry = self.env.symmetry
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        inf = np.float32(np.inf)
        lim = inf if self.env.action_limit is None else np.float32(self.env.action_limit)
        self.single_observation_space = gym.spaces.Box(-inf, inf, (self.env.obs_size,),
                                                       np.float32)
        self.single_action_space = gym.spaces.Box(-lim, lim, (self.env.action_size,),
                                                  np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space,
                                                              self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space,
                                                         self.num_envs)
        self._reset = jax.jit(self.env.reset)
        self._step = jax.jit(self._step_held)
        self._state = None
        self._held = np.zeros(self.num_envs, bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Resets every env; ``seed`` seeds the batch (None: drawn from ``np_random``)."""
        if options:
            raise ValueError(f"GymVectorEnv.reset takes no options; got {sorted(options)}")
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self._state = self._reset(jax.random.PRNGKey(seed))
        self._held[:] = False
        obs, critic = jax.device_get((self._state.obs, self._state.critic_obs))
        return np.asarray(obs), {"critic_obs": np.asarray(critic),
                                 "_critic_obs": np.ones(self.num_envs, bool)}

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, np.float32)
        want = (self.num_envs, self.env.action_size)
        if actions.shape != want:
            raise ValueError(f"actions must have shape {want}, got {actions.shape}")
        self._state, out = self._step(self._state, jnp.asarray(actions),
                                      jnp.asarray(self._held))
        obs, critic, reward, term, trunc, final_obs, final_critic = jax.device_get(out)
        terminated, truncated = term > 0, trunc > 0
        done = terminated | truncated
        everyone = np.ones(self.num_envs, bool)
        info: dict[str, Any] = {"critic_obs": critic, "_critic_obs": everyone}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._held = done
            obs = np.where(done[:, None], final_obs, obs)
            info["critic_obs"] = np.where(done[:, None], final_critic, critic)
        elif done.any():
            finals = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                finals[i] = final_obs[i]
            info |= {"final_obs": finals, "_final_obs": done,
                     "final_info": {"critic_obs": final_critic, "_critic_obs": done},
                     "_final_info": done}
        return np.asarray(obs), np.asarray(reward), terminated, truncated, info

    def _step_held(self, state, actions: jax.Array, held: jax.Array):
        """One batched step; the envs where ``held`` keep their (already reset) state and
        report reward 0, not done (NEXT_STEP's reset step). ``info["shared"]`` (replicated
        curricula) comes from the stepped batch for every env."""
        s = self.env.step(state, actions)
        pick = lambda old, new: jnp.where(held.reshape(held.shape + (1,) * (new.ndim - 1)),
                                          old, new)
        new = jax.tree.map(pick, state, s)
        if "shared" in s.info:
            new = new.replace(info={**new.info, "shared": s.info["shared"]})
        zero = jnp.zeros_like(s.reward)
        out = (new.obs, new.critic_obs, jnp.where(held, zero, s.reward),
               jnp.where(held, zero, s.terminated), jnp.where(held, zero, s.truncated),
               s.info["final_obs"], s.info["final_critic_obs"])
        return new, out
