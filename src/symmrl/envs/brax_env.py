"""Any symmrl task as a brax environment (``brax.envs.base.Env``), for brax's trainers.

``BraxEnv("probe")`` (or ``BraxEnv(env)`` for an env object) is a *batched* brax env:
``reset(keys [B, 2])`` and ``step(state, action [B, A])`` run B copies of the task under
symmrl's own per-env wrappers (`symmrl.envs.wrappers.wrap`: NaN guard, observation
history, time limit, auto-reset with the task's ``carry_over``) and call the task's
``update_shared`` hook after each step, exactly as `symmrl.envs.VecEnv` does. A single
key ``[2]`` gives one unbatched env (without ``update_shared``, which needs a batch).
The mapping of a step:

* ``obs["state"]``: ``State.obs``, the actor observation (history included);
* ``obs["privileged_state"]``: ``State.critic_obs``, actor obs + privileged extras;
* ``reward``: ``State.reward``; ``done``: ``terminated or truncated`` (1.0 / 0.0);
* ``info["truncation"]``: ``State.truncated``, the time limit ended the episode (also
  ``info["time_out"]``, for brax's ``bootstrap_on_timeout=True``);
* ``info["steps"]``: steps of the episode so far (at ``done``: its length);
* ``info["episode_metrics"]``: ``sum_reward``, ``length`` and the episode sum of every
  per-step metric (or of those named by ``episode_sums``), as brax's ``EpisodeWrapper``
  keeps them, with ``info["episode_done"]`` (brax's training-metrics logger reads both;
  with ``log_training_metrics=True`` it brings every one of them to the host each update,
  so ``episode_sums=()`` keeps that transfer small);
* ``metrics``: ``State.metrics`` (every reward term, counters);
* ``pipeline_state``: the whole symmrl `State` (physics in ``.data``).

Observations after a ``done`` belong to the next episode (symmrl's same-step auto-reset;
the last observation of the finished one is in ``pipeline_state.info["final_obs"]``).
The task's domain randomisation (``info["dr"]``, drawn per env at reset) works as in
symmrl; brax's ``randomization_fn`` does not apply (it randomises a brax ``System``).

Since the env is already batched and auto-resetting, call brax's PPO with
``wrap_env=False`` (brax's ``wrap`` would vmap it again and add a second auto-reset),
``episode_length=env.episode_length`` (brax's evaluator unrolls that many steps) and a
``network_factory`` that reads the two observation keys::

    import functools
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo
    from symmrl.envs.brax_env import BraxEnv

    env = BraxEnv("probe")
    make_networks = functools.partial(
        ppo_networks.make_ppo_networks, policy_obs_key="state",
        value_obs_key="privileged_state")
    make_policy, params, metrics = ppo.train(
        env, num_timesteps=200_000, wrap_env=False, num_envs=64,
        episode_length=env.episode_length, network_factory=make_networks,
        normalize_observations=True)

brax's default ``tanh_normal`` distribution squashes actions into [−1, 1]; pass
``distribution_type="normal"`` to ``make_ppo_networks`` for symmrl's unsquashed
Gaussian (tasks clip or scale actions themselves). tests/test_brax_env.py trains brax
PPO on the probe task this way.

brax 0.14.2's trainers call ``jax.device_put_replicated``, which JAX has removed
(jax 0.10.2 has neither it nor ``device_put_sharded``; google/brax#671). Importing this
module installs `device_put_replicated` under that name *only where JAX lacks it*
(`install_device_put_replicated`). It can go once symmrl requires a brax release that no
longer calls it (google/brax#671 closed; brax 0.14.2 is the newest release as of writing).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
from brax.envs import base as brax_base

from symmrl.envs.base import Env, State

__all__ = ["OBS_KEYS", "BraxEnv", "device_put_replicated", "install_device_put_replicated"]

OBS_KEYS = ("state", "privileged_state")
"""The observation keys: the actor's and the critic's (brax's ``policy_obs_key`` and
``value_obs_key`` of ``make_ppo_networks``)."""


BRAX_PMAP_AXIS = "i"
"""The axis name of every ``jax.pmap`` in brax's trainers (``_PMAP_AXIS_NAME`` of
``brax.training.agents.{ppo,sac,apg}.train``)."""


def device_put_replicated(x: Any, devices: Sequence[jax.Device]) -> Any:
    """``jax.device_put_replicated(x, devices)``: every leaf stacked ``len(devices)`` times
    along a new leading axis, one slice per device.

    The copy is placed by a ``jax.pmap`` over ``devices`` with brax's axis name
    (`BRAX_PMAP_AXIS`), so it has the sharding that the outputs of brax's pmapped
    functions have: a ``NamedSharding`` over a mesh axis of that name. With any other
    (another axis name, as JAX's own replacement or a pmap without ``axis_name`` give)
    brax's ``training_epoch`` compiles a second time on its second call, when its inputs
    are its own outputs (measured on stand_turn: 45 s more compilation on 2 CPU cores).
    """
    devices = list(devices)
    stacked = jax.tree.map(lambda y: jnp.stack([jnp.asarray(y)] * len(devices)), x)
    return jax.pmap(lambda t: t, axis_name=BRAX_PMAP_AXIS, devices=devices)(stacked)


def install_device_put_replicated() -> bool:
    """Sets ``jax.device_put_replicated`` to `device_put_replicated` where JAX lacks it.

    Returns:
      True if it was installed now, False if JAX has its own (or it is already installed).
    """
    if hasattr(jax, "device_put_replicated"):
        return False
    jax.device_put_replicated = device_put_replicated
    return True


install_device_put_replicated()


class BraxEnv(brax_base.Env):
    """A symmrl task as a batched, auto-resetting brax env; see the module docstring.

    Args:
      task: a registered task name (built with `symmrl.envs.make`) or a pure symmrl `Env`.
      episode_length: the time limit in steps (default: the task's).
      randomize: domain randomisation on (passed to `symmrl.envs.make`).
      episode_sums: the per-step metrics whose episode sums ``info["episode_metrics"]``
        keeps beside ``sum_reward`` and ``length`` (default None: all of them).
      **overrides: task config fields, as for `symmrl.envs.make`.

    Raises:
      ValueError: overrides with an env object; an ``episode_sums`` name that is not
        one of the task's metrics (raised by ``reset``, naming the allowed ones).
    """

    def __init__(self, task: str | Env, *, episode_length: int | None = None,
                 randomize: bool = True, episode_sums: Sequence[str] | None = None,
                 **overrides: Any):
        from symmrl.envs import make
        from symmrl.envs.wrappers import wrap

        if isinstance(task, str):
            task = make(task, randomize=randomize, **overrides)
        elif overrides:
            raise ValueError("overrides need a task name, not an env object")
        self.task_env = task
        self._env = wrap(task, 1, episode_length=episode_length).env  # the per-env stack
        self._sums = None if episode_sums is None else tuple(episode_sums)

    # ------------------------------------------------------------------ sizes
    @property
    def observation_size(self) -> dict[str, tuple[int]]:
        return {"state": (self._env.obs_size,), "privileged_state": (self._env.critic_obs_size,)}

    @property
    def action_size(self) -> int:
        return self._env.action_size

    @property
    def backend(self) -> str:
        return "symmrl"

    @property
    def episode_length(self) -> int:
        return self._env.episode_length

    @property
    def symmetry(self):
        """The task's `MDPSymmetry` (of ``obs["state"]``, ``obs["privileged_state"]``, action)."""
        return self._env.symmetry

    # ------------------------------------------------------------------ dynamics
    def reset(self, rng: jax.Array) -> brax_base.State:
        """``rng``: keys ``[B, 2]`` (B envs) or one key ``[2]`` (one env, no batch axis)."""
        batched = self._batched(rng)
        s = jax.vmap(self._env.reset)(rng) if batched else self._env.reset(rng)
        zero = jnp.zeros_like(s.reward)
        metrics = {"sum_reward": zero, "length": zero,
                   **{k: jnp.zeros_like(s.metrics[k]) for k in self._summed(s.metrics)}}
        return self._to_brax(s, {"episode_metrics": metrics})

    def step(self, state: brax_base.State, action: jax.Array) -> brax_base.State:
        s: State = state.pipeline_state
        if jnp.ndim(s.reward) == 1:
            s = self._env.update_shared(jax.vmap(self._env.step)(s, action))
        else:
            s = self._env.step(s, action)
        prev_done = state.info["episode_done"]
        keep = 1.0 - prev_done
        em = state.info["episode_metrics"]
        metrics = {"sum_reward": s.info["episode_return"].astype(s.reward.dtype),
                   "length": s.info["episode_length"].astype(s.reward.dtype),
                   **{k: em[k] * keep + s.metrics[k] for k in self._summed(s.metrics)}}
        return self._to_brax(s, {"episode_metrics": metrics})

    def _summed(self, metrics: dict[str, Any]) -> tuple[str, ...]:
        """The metrics whose episode sums are kept (``episode_sums``, checked)."""
        if self._sums is None:
            return tuple(metrics)
        unknown = [k for k in self._sums if k not in metrics]
        if unknown:
            raise ValueError(f"episode_sums: unknown metric(s) {', '.join(unknown)}; choose "
                             f"from: {', '.join(sorted(metrics))}")
        return self._sums

    def _batched(self, rng: jax.Array) -> bool:
        typed = jnp.issubdtype(rng.dtype, jax.dtypes.prng_key)
        nbatch = rng.ndim - (0 if typed else 1)
        if nbatch not in (0, 1):
            raise ValueError(f"BraxEnv.reset takes keys [B, 2] or one key [2]; got shape "
                             f"{tuple(rng.shape)}")
        return nbatch == 1

    @staticmethod
    def _to_brax(s: State, info: dict[str, Any]) -> brax_base.State:
        done = jnp.maximum(s.terminated, s.truncated).astype(s.reward.dtype)
        info = {**info, "truncation": s.truncated, "time_out": s.truncated,
                "steps": s.info["episode_length"].astype(s.reward.dtype), "episode_done": done}
        return brax_base.State(pipeline_state=s, obs={"state": s.obs,
                                                      "privileged_state": s.critic_obs},
                               reward=s.reward, done=done, metrics=dict(s.metrics), info=info)
