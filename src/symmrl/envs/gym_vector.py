"""A Gymnasium ``VectorEnv`` over a symmrl task, for RL libraries built on Gymnasium.

The whole batch steps in one jitted call on the accelerator; observations, rewards and
flags come back as NumPy arrays. Episodes reset in the same step they end
(``AutoresetMode.SAME_STEP``): the returned observation is the new episode's, and
``info["final_obs"]`` (object array, set where ``info["_final_obs"]``) holds the last
observation of the finished one, as Gymnasium's own vector envs do. ``env.symmetry``
(the task's `MDPSymmetry`) is exposed for libraries that want to augment with it.

  from symmrl.envs.gym_vector import GymVectorEnv
  env = GymVectorEnv("stand_turn", num_envs=1024)
  obs, info = env.reset(seed=0)
  obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Actions are unbounded here (the tasks clip them themselves, as the reference does).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from symmrl._extras import require

gym = require("gymnasium", "gym")  # pip install 'symmrl[gym]'
AutoresetMode, VectorEnv = gym.vector.AutoresetMode, gym.vector.VectorEnv


class GymVectorEnv(VectorEnv):
    """``symmrl.envs.make(task, num_envs=N, ...)`` behind the Gymnasium vector API."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, task: str, num_envs: int, *, randomize: bool = True, **overrides: Any):
        from symmrl.envs import make

        self.env = make(task, num_envs=num_envs, randomize=randomize, **overrides)
        self.num_envs = self.env.num_envs
        self.symmetry = self.env.symmetry
        inf = np.float32(np.inf)
        self.single_observation_space = gym.spaces.Box(-inf, inf, (self.env.obs_size,),
                                                       np.float32)
        self.single_action_space = gym.spaces.Box(-inf, inf, (self.env.action_size,),
                                                  np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space,
                                                              self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space,
                                                         self.num_envs)
        self._reset = jax.jit(self.env.reset)
        self._step = jax.jit(self.env.step)
        self._state = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self._state = self._reset(jax.random.PRNGKey(seed))
        return np.asarray(self._state.obs), {}

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, np.float32)
        want = (self.num_envs, self.env.action_size)
        if actions.shape != want:
            raise ValueError(f"actions must have shape {want}, got {actions.shape}")
        self._state = s = self._step(self._state, jnp.asarray(actions))
        obs, reward, term, trunc, final_obs = jax.device_get(
            (s.obs, s.reward, s.terminated, s.truncated, s.info["final_obs"]))
        terminated, truncated = term > 0, trunc > 0
        done = terminated | truncated
        info: dict[str, Any] = {}
        if done.any():
            finals = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                finals[i] = final_obs[i]
            info = {"final_obs": finals, "_final_obs": done}
        return np.asarray(obs), np.asarray(reward), terminated, truncated, info
