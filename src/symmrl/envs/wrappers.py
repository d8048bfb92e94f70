"""Thin env wrappers (each testable alone) and `VecEnv`, their composition.

Per-env wrappers act on one unbatched `State`, innermost first:

  task env → `NanGuard` → `ObsHistory` (if ``history_length > 1``) → `EpisodeLimit`
  → `AutoReset`, then `VecEnv` vmaps the stack and calls the env's `update_shared`.

Info entries written here (present from ``reset`` on, so ``where`` can select whole
states): ``info["episode_step"]`` (EpisodeLimit), ``info["reset_key"]``,
``info["final_obs"]``, ``info["final_critic_obs"]``, ``info["episode_return"]``,
``info["episode_length"]`` (AutoReset), and ``metrics["nan_resets"]`` (NanGuard).

Domain randomization is "vmap over the model": a task keeps its per-env parameters in
``state.info["dr"]`` and builds its model inside ``step`` with `with_params`; under
``vmap`` only those fields are batched and no model copies live in the state.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from symmrl.envs.base import Env, State, with_params
from symmrl.symmetry import MDPSymmetry, ObsSpec, as_rep

__all__ = [
    "AutoReset",
    "EpisodeLimit",
    "NanGuard",
    "ObsHistory",
    "VecEnv",
    "Wrapper",
    "replicated_mean",
    "with_params",
    "wrap",
]


# --------------------------------------------------------------------------- helpers


def replicated_mean(x: jax.Array) -> jax.Array:
    """The batch mean of ``x[B, ...]``, broadcast back to ``[B, ...]`` (for `update_shared`)."""
    return jnp.broadcast_to(jnp.mean(x, axis=0), x.shape).astype(x.dtype)


def all_finite(tree: Any) -> jax.Array:
    """Scalar: every float leaf of ``tree`` is finite (integer leaves are skipped)."""
    leaves = [x for x in jax.tree.leaves(tree) if jnp.issubdtype(jnp.asarray(x).dtype, jnp.inexact)]
    ok = jnp.array(True)
    for x in leaves:
        ok = ok & jnp.all(jnp.isfinite(x))
    return ok


def _select(pred: jax.Array, a: Any, b: Any) -> Any:
    """``a`` where ``pred`` (a scalar) else ``b``, leaf by leaf (unbatched)."""
    return jax.tree.map(lambda x, y: jnp.where(pred, x, y), a, b)


# --------------------------------------------------------------------------- base


class _Forwarding:
    """Sizes, symmetry and specs read through to ``self.env`` (wrappers and `VecEnv`)."""

    env: Env

    @property
    def unwrapped(self) -> Env:
        return self.env.unwrapped if isinstance(self.env, Wrapper) else self.env

    obs_size = property(lambda self: self.env.obs_size)
    critic_obs_size = property(lambda self: self.env.critic_obs_size)
    action_size = property(lambda self: self.env.action_size)
    symmetry = property(lambda self: self.env.symmetry)
    episode_length = property(lambda self: self.env.episode_length)
    action_limit = property(lambda self: self.env.action_limit)
    obs_spec = property(lambda self: self.env.obs_spec)
    critic_extras_spec = property(lambda self: self.env.critic_extras_spec)


class Wrapper(_Forwarding, Env):
    """Forwards everything to the wrapped env; subclasses override what they change."""

    def __init__(self, env: Env):
        self.env = env

    history_length = property(lambda self: self.env.history_length)
    persistent_info = property(lambda self: self.env.persistent_info)

    def reset(self, key: jax.Array) -> State:
        return self.env.reset(key)

    def step(self, state: State, action: jax.Array) -> State:
        return self.env.step(state, action)

    def carry_over(self, old: State, new: State) -> State:
        return self.env.carry_over(old, new)

    def mirror_state(self, state: State) -> State:
        return self.env.mirror_state(state)

    def update_shared(self, state: State) -> State:
        return self.env.update_shared(state)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.env!r})"


# --------------------------------------------------------------------------- NaN guard


class NanGuard(Wrapper):
    """Terminates an env whose physics or observations became non-finite.

    Checks ``data.qpos`` and ``data.qvel`` (every float leaf of ``data`` when it has no
    such fields), ``obs``, ``critic_obs`` and ``reward``. Where any is non-finite:
    ``terminated = 1``, and obs, critic obs, reward and metrics are replaced by zeros, so
    nothing non-finite leaks out (auto-reset then replaces the physics state).
    ``metrics["nan_resets"]`` is 1.0 on that step. Purely per-env: no batch coupling.
    """

    def reset(self, key: jax.Array) -> State:
        s = self.env.reset(key)
        return s.replace(metrics={**s.metrics, "nan_resets": jnp.zeros((), jnp.float32)})

    def step(self, state: State, action: jax.Array) -> State:
        s = self.env.step(state, action)
        d = s.data
        phys = (d.qpos, d.qvel) if hasattr(d, "qpos") and hasattr(d, "qvel") else d
        ok = all_finite((phys, s.obs, s.critic_obs, s.reward))
        zero = lambda x: jnp.where(ok, x, jnp.zeros_like(x))
        metrics = {k: zero(v) for k, v in s.metrics.items()}
        metrics["nan_resets"] = (~ok).astype(jnp.float32)  # not weak-typed (no retrace)
        return s.replace(
            obs=zero(s.obs),
            critic_obs=zero(s.critic_obs),
            reward=zero(s.reward),
            terminated=jnp.where(ok, s.terminated, jnp.ones_like(s.terminated)),
            metrics=metrics,
        )


# --------------------------------------------------------------------------- history


class ObsHistory(Wrapper):
    """Stacks the last ``n`` actor frames, oldest → newest, into ``obs``.

    The wrapped env's ``critic_obs`` must be ``concat(obs, extras)`` with ``obs`` one frame
    (``obs_spec``) and ``extras`` the privileged part (``critic_extras_spec``). Wrapped:
    ``obs = frames[n * F]``, ``critic_obs = concat(frames, extras)``. On reset the older
    frames are zero and the newest is the reset observation. The history lives in ``obs``
    itself; the inner env is always stepped with its own single-frame ``obs``.
    """

    def __init__(self, env: Env, n: int):
        super().__init__(env)
        if n < 1:
            raise ValueError(f"history length must be >= 1, got {n}")
        spec, extras = env.obs_spec, env.critic_extras_spec
        if spec is None or extras is None:
            raise ValueError(
                f"{type(env).__name__} must declare obs_spec and critic_extras_spec "
                "for an observation history"
            )
        if spec.size != env.obs_size or spec.size + extras.size != env.critic_obs_size:
            raise ValueError(
                f"specs do not match sizes: obs_spec {spec.size} vs obs_size {env.obs_size}, "
                f"obs_spec + critic_extras_spec {spec.size + extras.size} vs critic_obs_size "
                f"{env.critic_obs_size}"
            )
        if spec.rep != as_rep(env.symmetry.obs):
            raise ValueError(f"{type(env).__name__}.obs_spec.rep differs from symmetry.obs")
        self.n = n
        self._frame = spec.size

    @property
    def obs_size(self) -> int:
        return self.n * self._frame

    @property
    def critic_obs_size(self) -> int:
        return self.n * self._frame + self.env.critic_extras_spec.size

    @property
    def obs_spec(self) -> ObsSpec:
        """The stacked spec (``frames = n``)."""
        return self.env.obs_spec.stack(self.n)

    @property
    def history_length(self) -> int:
        return self.n

    @property
    def symmetry(self) -> MDPSymmetry:
        """Frame rep tiled ``n`` times; critic: tiled ⊕ extras rep; action and adaptation
        output unchanged."""
        frame = self.env.obs_spec.rep
        stacked = frame.tile(self.n)
        extras = self.env.critic_extras_spec
        critic = stacked.concat(extras.rep) if extras.terms else stacked
        inner = self.env.symmetry
        return MDPSymmetry(stacked, critic, as_rep(inner.action), inner.adaptation)

    def _wrap(self, s: State, frames: jax.Array) -> State:
        extras = s.critic_obs[self._frame :]
        return s.replace(obs=frames, critic_obs=jnp.concatenate([frames, extras], axis=-1))

    def _inner(self, s: State) -> State:
        frame = s.obs[-self._frame :]
        extras = s.critic_obs[self.obs_size :]
        return s.replace(obs=frame, critic_obs=jnp.concatenate([frame, extras], axis=-1))

    def reset(self, key: jax.Array) -> State:
        s = self.env.reset(key)
        pad = jnp.zeros(((self.n - 1) * self._frame,), s.obs.dtype)
        return self._wrap(s, jnp.concatenate([pad, s.obs]))

    def step(self, state: State, action: jax.Array) -> State:
        s = self.env.step(self._inner(state), action)
        frames = jnp.concatenate([state.obs[self._frame :], s.obs])
        return self._wrap(s, frames)

    def mirror_state(self, state: State) -> State:
        """Mirrors the inner state and every history frame."""
        s = self.env.mirror_state(self._inner(state))
        return self._wrap(s, self.symmetry.obs(state.obs))


# --------------------------------------------------------------------------- time limit


class EpisodeLimit(Wrapper):
    """Counts steps in ``info["episode_step"]``; ``truncated = 1`` at the limit.

    Truncation is set only where the step did not terminate; it is never folded into
    ``terminated``. Resets to 0 on ``reset`` (and hence on auto-reset).
    """

    def __init__(self, env: Env, episode_length: int | None = None):
        super().__init__(env)
        self._limit = int(env.episode_length if episode_length is None else episode_length)
        if self._limit < 1:
            raise ValueError(f"episode_length must be >= 1, got {self._limit}")

    @property
    def episode_length(self) -> int:
        return self._limit

    def reset(self, key: jax.Array) -> State:
        s = self.env.reset(key)
        return s.replace(info={**s.info, "episode_step": jnp.zeros((), jnp.int32)})

    def step(self, state: State, action: jax.Array) -> State:
        s = self.env.step(state, action)
        t = state.info["episode_step"] + 1
        at_limit = (t >= self._limit) | (s.truncated > 0)
        truncated = jnp.where(at_limit & (s.terminated == 0), 1.0, 0.0).astype(s.truncated.dtype)
        return s.replace(truncated=truncated, info={**s.info, "episode_step": t})


# --------------------------------------------------------------------------- auto-reset


class AutoReset(Wrapper):
    """Where ``terminated | truncated``, swaps in a fresh ``reset`` of a new key.

    The reset is computed every step and selected with ``where`` (keep ``reset`` cheap).
    ``carry_over(old, new)`` of the env copies persistent info (DR parameters, shared
    curricula) into the reset state. The returned state keeps the step's ``reward``,
    ``terminated``, ``truncated`` and ``metrics``; its ``obs``/``critic_obs``/``data`` and
    other info belong to the new episode. Info entries:

      reset_key: the key the next auto-reset splits.
      final_obs, final_critic_obs: the last observations of the finished episode where it
        ended, else equal to ``obs`` / ``critic_obs``.
      episode_return, episode_length: the return and length of the episode up to and
        including this step; at an episode end, the finished episode's (they restart on
        the next step).
    """

    def _bookkeeping(self, s: State, key, ret, length) -> State:
        info = {
            **s.info,
            "reset_key": key,
            "final_obs": s.obs,
            "final_critic_obs": s.critic_obs,
            "episode_return": ret,
            "episode_length": length,
        }
        return s.replace(info=info)

    def reset(self, key: jax.Array) -> State:
        key, sub = jax.random.split(key)
        s = self.env.reset(sub)
        zero = jnp.zeros((), jnp.float32)
        return self._bookkeeping(s, key, zero, jnp.zeros((), jnp.int32))

    def step(self, state: State, action: jax.Array) -> State:
        prev_done = (state.terminated > 0) | (state.truncated > 0)
        ret = jnp.where(prev_done, 0.0, state.info["episode_return"])
        length = jnp.where(prev_done, 0, state.info["episode_length"])
        s = self.env.step(state, action)
        ret = (ret + s.reward).astype(jnp.float32)
        length = (length + 1).astype(jnp.int32)
        done = (s.terminated > 0) | (s.truncated > 0)

        key, sub = jax.random.split(state.info["reset_key"])
        fresh = self.env.carry_over(s, self.env.reset(sub))
        stepped = self._bookkeeping(s, key, ret, length)
        fresh = self._bookkeeping(fresh, key, ret, length)
        fresh = fresh.replace(
            info={**fresh.info, "final_obs": s.obs, "final_critic_obs": s.critic_obs},
            reward=s.reward,
            terminated=s.terminated,
            truncated=s.truncated,
            metrics=s.metrics,
        )
        return _select(done, fresh, stepped)

    def mirror_state(self, state: State) -> State:
        s = self.env.mirror_state(state)
        sym = self.symmetry
        info = {
            **s.info,
            "final_obs": sym.obs(state.info["final_obs"]),
            "final_critic_obs": sym.critic_obs(state.info["final_critic_obs"]),
        }
        return s.replace(info=info)


# --------------------------------------------------------------------------- batching


class VecEnv(_Forwarding):
    """A batched env: ``vmap`` of a per-env wrapper stack over ``num_envs`` envs.

    ``reset(key) -> State`` and ``step(state, action[B, A]) -> State`` with every leaf
    ``[B, ...]``. After each batched step the env's ``update_shared(state)`` hook runs
    (global curricula from batch means). Sizes and ``symmetry`` are those of the
    wrapped per-env stack (history included); ``unwrapped`` is the pure task env (its
    ``mirror_state`` acts on pure, unbatched states).
    """

    def __init__(self, env: Env, num_envs: int):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.env = env
        self.num_envs = int(num_envs)

    # what survives an auto-reset (the checkpoints of `--checkpoint-physics none` keep it)
    persistent_info = property(lambda self: self.env.persistent_info)

    def mirror_state(self, state: State) -> State:
        """The mirror image of a batched state (needs the task's ``mirror_state``)."""
        return jax.vmap(self.env.mirror_state)(state)

    def reset(self, key: jax.Array) -> State:
        keys = jax.random.split(key, self.num_envs)
        return jax.vmap(self.env.reset)(keys)

    def spread_episode_starts(self, state: State, key: jax.Array) -> State:
        """Each env's time-limit counter (`EpisodeLimit`'s ``info["episode_step"]``)
        drawn from U{0, ..., episode_length - 1}, so that the first truncations are
        spread out (rsl_rl's ``init_at_random_ep_len``); unchanged without one."""
        if "episode_step" not in state.info:
            return state
        steps = jax.random.randint(key, (self.num_envs,), 0, self.episode_length)
        return state.replace(info={**state.info, "episode_step": steps})

    def step(self, state: State, action: jax.Array) -> State:
        if action.shape[:1] != (self.num_envs,):
            raise ValueError(
                f"action must have shape [{self.num_envs}, {self.action_size}]; got "
                f"{tuple(action.shape)}"
            )
        s = jax.vmap(self.env.step)(state, action)
        return self.env.update_shared(s)

    def __repr__(self) -> str:
        return f"VecEnv({self.env!r}, num_envs={self.num_envs})"


def wrap(env: Env, num_envs: int, *, episode_length: int | None = None) -> VecEnv:
    """The standard stack: NanGuard, ObsHistory (if any), EpisodeLimit, AutoReset, VecEnv."""
    e: Env = NanGuard(env)
    if env.history_length > 1:
        e = ObsHistory(e, env.history_length)
    e = EpisodeLimit(e, episode_length)
    e = AutoReset(e)
    return VecEnv(e, num_envs)
