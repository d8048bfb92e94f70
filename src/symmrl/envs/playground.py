"""MuJoCo Playground environments as symmrl envs: `from_playground`.

``from_playground(env, symmetry)`` wraps a Playground ``MjxEnv`` (pure, unbatched, as
symmrl's) in a `PlaygroundEnv`, a symmrl `Env` that the rest of symmrl (``make``'s
wrappers, PPO and its three variants, eval, `GymVectorEnv`, `BraxEnv`) takes as any task:

* ``obs``: Playground's ``obs["state"]`` (or its obs, when that is one array);
* ``critic_obs``: ``obs["privileged_state"]`` (or the obs again);
* ``terminated``: Playground's ``done``; ``truncated`` comes from symmrl's own
  `EpisodeLimit` at ``episode_length`` (default: the env config's ``episode_length``);
* ``data``: the ``mjx.Data``; ``info["pg"]``: Playground's info dict; ``metrics``:
  Playground's metrics.

The symmetry is data passed in: an `MDPSymmetry` of the actor obs, critic obs and
action, and optionally a `StateMirror` (how qpos, qvel, ctrl and Playground's info
entries mirror) for `PlaygroundEnv.mirror_state` and so for mirrored rollouts and the
view's mirror twin. `symmrl.envs.playground_go1` has both for Playground's Go1 joystick.

Domain randomisation: Playground's ``randomization_fn(model, rngs) -> (models,
in_axes)`` (e.g. ``registry.get_domain_randomizer(name)``), which its brax wrapper
applies once for the whole batch, is passed as ``randomization_fn=`` here and becomes
symmrl's "vmap over the model": `reset` draws the env's randomised fields (those with
``in_axes`` 0) into ``info["dr"]``, which auto-reset keeps for the env's life (as
Playground draws them once), and `step` runs Playground's step on
``with_params(model, info["dr"])``. `mirror_state` leaves ``info["dr"]`` as it is (a
per-body or per-dof field's mirror would need the model's pairing), so mirrored
rollouts are exact only without it. Playground's ``impl`` default ``"warp"`` needs
NVIDIA Warp; `load` passes ``impl="jax"`` (MJX on JAX).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import jax
import jax.numpy as jnp

from symmrl.envs.base import Env, State, with_params
from symmrl.envs.info_spec import InfoSpec
from symmrl.symmetry import MDPSymmetry, SignedPerm

__all__ = ["OBS_KEY", "CRITIC_KEY", "PlaygroundEnv", "StateMirror", "from_playground",
           "load", "menagerie_missing"]

OBS_KEY, CRITIC_KEY = "state", "privileged_state"
"""Playground's observation keys: the actor's and the critic's."""


@dataclasses.dataclass(frozen=True)
class StateMirror:
    """How the mirror acts on a Playground state (for `PlaygroundEnv.mirror_state`).

    Attributes:
      qpos, qvel: signed permutations of ``data.qpos`` and ``data.qvel`` (root and joints);
        ``qacc_warmstart`` mirrors as ``qvel``.
      ctrl: of ``data.ctrl`` (e.g. position targets: the joint rep).
      info: Playground's info entries (every key of its reset dict).
    """

    qpos: SignedPerm
    qvel: SignedPerm
    ctrl: SignedPerm
    info: InfoSpec


def _split_obs(obs: Any) -> tuple[jax.Array, jax.Array]:
    if isinstance(obs, Mapping):
        if OBS_KEY not in obs:
            raise KeyError(f"Playground obs has keys {sorted(obs)}; need {OBS_KEY!r} (and "
                           f"{CRITIC_KEY!r} for the critic)")
        return obs[OBS_KEY], obs.get(CRITIC_KEY, obs[OBS_KEY])
    return obs, obs


class PlaygroundEnv(Env):
    """A Playground ``MjxEnv`` behind symmrl's `Env` contract (see the module docstring).

    Args:
      env: the Playground env (``reset(key)``, ``step(state, action)``, ``action_size``).
      symmetry: the `MDPSymmetry` of its actor obs, critic obs and action.
      mirror: how its state mirrors (None: `mirror_state` raises).
      episode_length: the time limit in steps (default: ``env._config.episode_length``,
        else 1000).
      randomization_fn: Playground's domain randomiser ``fn(mjx_model, rngs [B, 2]) ->
        (batched model, in_axes)``; None: the nominal model. Needs ``env._mjx_model``
        (Playground's envs keep their model there).

    Raises:
      ValueError: the symmetry's sizes differ from the env's obs and action sizes.
    """

    def __init__(self, env: Any, symmetry: MDPSymmetry, *, mirror: StateMirror | None = None,
                 episode_length: int | None = None,
                 randomization_fn: Callable[..., tuple[Any, Any]] | None = None):
        self.pg_env = env
        self._randomization_fn = randomization_fn
        if randomization_fn is not None and not hasattr(env, "_mjx_model"):
            raise ValueError(f"randomization_fn needs the env's model at ._mjx_model; "
                             f"{type(env).__name__} has none")
        self._symmetry = symmetry
        self._mirror = mirror
        if episode_length is None:
            episode_length = getattr(getattr(env, "_config", None), "episode_length", 1000)
        self._episode_length = int(episode_length)
        shape = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
        self._state_cls = type(shape)  # Playground's State (no import needed)
        obs, critic = _split_obs(shape.obs)
        self._sizes = (obs.shape[-1], critic.shape[-1], int(env.action_size))
        have = (symmetry.obs.size, symmetry.critic_obs.size, symmetry.action.size)
        if have != self._sizes:
            raise ValueError(f"symmetry sizes (obs, critic obs, action) {have} differ from "
                             f"the Playground env's {self._sizes}")

    obs_size = property(lambda self: self._sizes[0])
    critic_obs_size = property(lambda self: self._sizes[1])
    action_size = property(lambda self: self._sizes[2])
    symmetry = property(lambda self: self._symmetry)
    episode_length = property(lambda self: self._episode_length)

    @property
    def dt(self) -> float:
        """The control period, s (Playground's ``ctrl_dt``)."""
        return float(self.pg_env.dt)

    def _to_symmrl(self, s: Any, dr: dict | None) -> State:
        obs, critic = _split_obs(s.obs)
        zero = jnp.zeros((), jnp.float32)
        info = {"pg": s.info, "pg_obs": s.obs}
        if dr is not None:
            info["dr"] = dr
        return State(data=s.data, obs=obs, critic_obs=critic,
                     reward=jnp.asarray(s.reward, jnp.float32),
                     terminated=jnp.asarray(s.done, jnp.float32), truncated=zero,
                     info=info, metrics=dict(s.metrics))

    @contextlib.contextmanager
    def _model(self, dr: dict | None) -> Iterator[Any]:
        """The Playground env with this env's randomised model swapped in (traced)."""
        env = self.pg_env
        if dr is None:
            yield env
            return
        nominal = env._mjx_model
        env._mjx_model = with_params(nominal, dr)
        try:
            yield env
        finally:
            env._mjx_model = nominal

    def _draw_dr(self, key: jax.Array) -> dict | None:
        if self._randomization_fn is None:
            return None
        models, in_axes = self._randomization_fn(self.pg_env._mjx_model, key[None])
        leaves = jax.tree_util.tree_flatten_with_path(in_axes, is_leaf=lambda x: x is None)[0]
        dr = {}
        for path, axis in leaves:
            if axis == 0:
                name = ".".join(str(getattr(k, "name", getattr(k, "key", k))) for k in path)
                value = models
                for part in name.split("."):
                    value = getattr(value, part)
                dr[name] = value[0]
        return dr

    def reset(self, key: jax.Array) -> State:
        key, k_dr = jax.random.split(key) if self._randomization_fn else (key, None)
        dr = self._draw_dr(k_dr) if k_dr is not None else None
        with self._model(dr) as env:
            return self._to_symmrl(env.reset(key), dr)

    def step(self, state: State, action: jax.Array) -> State:
        # Playground's step updates its info dict in place: hand it a copy.
        pg = self._state_cls(data=state.data, obs=state.info["pg_obs"], reward=state.reward,
                             done=state.terminated, metrics=dict(state.metrics),
                             info=dict(state.info["pg"]))
        dr = state.info.get("dr")
        with self._model(dr) as env:
            return self._to_symmrl(env.step(pg, action), dr)

    def mirror_state(self, state: State) -> State:
        """The mirror image of an unbatched state: qpos, qvel, qacc_warmstart, ctrl, the
        observations and Playground's info (`StateMirror`); other ``data`` fields are
        derived (recomputed by the next ``mjx.step``)."""
        m = self._mirror
        if m is None:
            raise NotImplementedError("this PlaygroundEnv has no StateMirror; pass "
                                      "from_playground(env, symmetry, mirror=...)")
        d = state.data
        data = d.replace(qpos=m.qpos(d.qpos), qvel=m.qvel(d.qvel),
                         qacc_warmstart=m.qvel(d.qacc_warmstart), ctrl=m.ctrl(d.ctrl))
        sym = self.symmetry
        obs, critic = sym.obs(state.obs), sym.critic_obs(state.critic_obs)
        pg_obs = state.info["pg_obs"]
        if isinstance(pg_obs, Mapping):
            pg_obs = {**pg_obs, OBS_KEY: obs}
            if CRITIC_KEY in pg_obs:
                pg_obs[CRITIC_KEY] = critic
        else:
            pg_obs = obs
        info = {**state.info, "pg": m.info.mirror(state.info["pg"]), "pg_obs": pg_obs}
        return state.replace(data=data, obs=obs, critic_obs=critic, info=info)


def from_playground(env: Any, symmetry: MDPSymmetry, **kwargs: Any) -> PlaygroundEnv:
    """A Playground ``MjxEnv`` as a symmrl env; see `PlaygroundEnv` for the keyword
    arguments (``mirror``, ``episode_length``, ``randomization_fn``)."""
    return PlaygroundEnv(env, symmetry, **kwargs)


def menagerie_missing() -> str | None:
    """Why Playground's robots cannot load here (None: they can): ``mujoco_playground``
    not installed, or its Menagerie checkout (which it would clone at run time) absent."""
    try:
        from mujoco_playground._src import mjx_env
    except ImportError:
        return "mujoco_playground is not installed; pip install 'symmrl[playground]'"
    if not mjx_env.MENAGERIE_PATH.exists():
        return (f"the MuJoCo Menagerie assets are not at {mjx_env.MENAGERIE_PATH} "
                "(Playground clones them on first load; that needs network)")
    return None


def load(name: str, config_overrides: Mapping[str, Any] | None = None) -> Any:
    """Playground's ``registry.load(name)`` with ``impl="jax"`` (MJX on JAX) unless
    ``config_overrides`` sets it."""
    from symmrl._extras import require

    registry = require("mujoco_playground", "playground").registry
    overrides = {"impl": "jax", **(config_overrides or {})}
    return registry.load(name, config_overrides=overrides)
