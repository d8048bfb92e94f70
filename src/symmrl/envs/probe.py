"""The probe task: a tiny pure-JAX, mirror-symmetric goal-reaching point mass (no MJX).

A correct PPO solves it in well under a minute on two CPU cores, so it is the learning
test of every variant (``tests/test_ppo.py``), the target of the fast CLI smoke, and
the toy env of the wrapper and registry tests.

* state: position ``p``, velocity ``v``, goal ``g`` in the plane; mass ``m`` and damping
  ``c`` are per-env domain-randomization parameters (``info["dr"]``) kept across resets;
* action: a 2-D force, clipped to [−1, 1]² (``v += dt·(force_gain·a/m − c·v)``);
* obs (6): p, v, g, all planar polar vectors; critic extras (2): (m, c), invariant;
* reward: ``exp(−|p − g|² / reward_width²)`` in (0, 1]; a random policy earns little, a
  good one about ``episode_length`` minus the approach time;
* termination: ``|p| > arena_radius`` (the episode loses its remaining reward);
  truncation: the time limit (`EpisodeLimit`, ``episode_length`` steps).

The mirror is y → −y on p, v, g and the force.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from symmrl.envs.base import Env, State
from symmrl.envs.info_spec import InfoSpec, InfoTerm
from symmrl.envs.registry import TaskSpec
from symmrl.symmetry import MDPSymmetry, ObsSpec, SignedPerm, Term, invariant

__all__ = ["TASK", "Probe", "ProbeConfig", "make_env"]

_XY = SignedPerm([0, 1], [1, -1])  # a planar polar vector under y → −y


@dataclasses.dataclass(frozen=True)
class ProbeConfig:
    """Probe task settings."""

    episode_length: int = 50
    """steps per episode"""
    dt: float = 0.1
    """integration step, s"""
    force_gain: float = 3.0
    """N per unit action"""
    arena_radius: float = 2.5
    """terminate when |p| exceeds this, m"""
    reward_width: float = 0.5
    """reward length scale, m"""
    mass_range: tuple[float, float] = (0.5, 1.5)
    """DR range of the mass, kg"""
    damping_range: tuple[float, float] = (0.5, 2.0)
    """DR range of the linear damping, 1/s"""
    history_length: int = 1
    """stacked obs frames"""

    def __post_init__(self):
        if not self.history_length >= 1:
            raise ValueError(f"history_length must be >= 1 frames (1: the current one "
                             f"only), got {self.history_length!r}")


INFO = InfoSpec((InfoTerm("dr", None, "mass, damping: drawn at creation, kept across resets"),))


class Probe(Env):
    """The probe point mass; see the module docstring."""

    obs_spec = ObsSpec((
        Term("pos", _XY, "position, m"),
        Term("vel", _XY, "velocity, m/s"),
        Term("goal", _XY, "goal position, m"),
    ))
    critic_extras_spec = ObsSpec((
        Term("mass", invariant(1), "mass, kg"),
        Term("damping", invariant(1), "linear damping, 1/s"),
    ))

    def __init__(self, config: ProbeConfig = ProbeConfig(), *, randomize: bool = True):
        self.config = config
        self.randomize = randomize

    obs_size = property(lambda self: 6)
    critic_obs_size = property(lambda self: 8)
    action_size = property(lambda self: 2)
    episode_length = property(lambda self: self.config.episode_length)
    action_limit = 1.0
    """`step` clips the force command to [−1, 1]²."""
    history_length = property(lambda self: self.config.history_length)

    @property
    def symmetry(self) -> MDPSymmetry:
        obs = self.obs_spec.rep
        return MDPSymmetry(obs, obs.concat(self.critic_extras_spec.rep), _XY)

    def _obs(self, data: dict, dr: dict) -> tuple[jax.Array, jax.Array]:
        obs = jnp.concatenate([data["p"], data["v"], data["goal"]])
        return obs, jnp.concatenate([obs, dr["mass"][None], dr["damping"][None]])

    def _draw(self, key: jax.Array, lo_hi: tuple[float, float]) -> jax.Array:
        lo, hi = lo_hi
        if not self.randomize:
            return jnp.asarray(0.5 * (lo + hi), jnp.float32)
        return jax.random.uniform(key, (), minval=lo, maxval=hi)

    def reset(self, key: jax.Array) -> State:
        k_p, k_g, k_m, k_c = jax.random.split(key, 4)
        data = {
            "p": jax.random.uniform(k_p, (2,), minval=-1.0, maxval=1.0),
            "v": jnp.zeros(2),
            "goal": jax.random.uniform(k_g, (2,), minval=-1.0, maxval=1.0),
        }
        dr = {"mass": self._draw(k_m, self.config.mass_range),
              "damping": self._draw(k_c, self.config.damping_range)}
        obs, critic = self._obs(data, dr)
        zero = jnp.zeros(())
        return State(data, obs, critic, zero, zero, zero, info=INFO.build({"dr": dr}),
                     metrics={"reward/goal": zero, "distance": jnp.linalg.norm(
                         data["p"] - data["goal"])})

    def step(self, state: State, action: jax.Array) -> State:
        c, dr = self.config, state.info["dr"]
        force = c.force_gain * jnp.clip(action, -self.action_limit, self.action_limit)
        v = state.data["v"] + c.dt * (force / dr["mass"] - dr["damping"] * state.data["v"])
        p = state.data["p"] + c.dt * v
        data = {**state.data, "p": p, "v": v}
        obs, critic = self._obs(data, dr)
        dist = jnp.linalg.norm(p - data["goal"])
        reward = jnp.exp(-(dist / c.reward_width) ** 2)
        terminated = (jnp.linalg.norm(p) > c.arena_radius).astype(reward.dtype)
        return state.replace(data=data, obs=obs, critic_obs=critic, reward=reward,
                             terminated=terminated, truncated=jnp.zeros(()),
                             metrics={"reward/goal": reward, "distance": dist})

    def mirror_state(self, state: State) -> State:
        flip = lambda x: x * jnp.array([1.0, -1.0])
        data = {k: flip(state.data[k]) for k in ("p", "v", "goal")}
        return state.replace(data=data, obs=self.symmetry.obs(state.obs),
                             critic_obs=self.symmetry.critic_obs(state.critic_obs),
                             info=INFO.mirror(state.info))


def make_env(config: ProbeConfig, *, randomize: bool = True) -> Probe:
    """The registry factory for ``"probe"``."""
    return Probe(config, randomize=randomize)


TASK = TaskSpec(make_env, ProbeConfig)
"""The registry's entry: evaluated by its mean return (no protocol of its own)."""
