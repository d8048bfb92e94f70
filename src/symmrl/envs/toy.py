"""A tiny pure-JAX mirror-symmetric env (a 2-D point mass) for wrapper and registry tests.

State: position ``p`` and velocity ``v`` in the plane; the action is a force. Reward
``-|p|²``; the episode terminates when ``|p| > term_radius``. The mirror is y → −y.
The mass is a domain-randomization parameter (``info["dr"]["mass"]``, drawn once per
env "at creation" and kept across auto-resets) and the critic's privileged extra.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from symmrl.envs.base import Env, State
from symmrl.symmetry import MDPSymmetry, ObsSpec, SignedPerm, Term, invariant

__all__ = ["PointMass", "ToyConfig", "make_env"]


@dataclasses.dataclass(frozen=True)
class ToyConfig:
    """Point-mass task settings (defaults are the reference values)."""

    episode_length: int = dataclasses.field(default=50, metadata={"doc": "steps per episode"})
    dt: float = dataclasses.field(default=0.1, metadata={"doc": "integration step, s"})
    term_radius: float = dataclasses.field(
        default=2.0, metadata={"doc": "terminate when |p| exceeds this, m"}
    )
    mass_range: tuple[float, float] = dataclasses.field(
        default=(0.5, 1.5), metadata={"doc": "DR range of the mass, kg"}
    )
    history_length: int = dataclasses.field(default=1, metadata={"doc": "stacked obs frames"})


_XY = SignedPerm([0, 1], [1, -1])  # a planar polar vector under y → −y


class PointMass(Env):
    """The 2-D point mass. ``obs = (px, py, vx, vy)``; ``critic_obs = obs ⊕ (mass,)``."""

    def __init__(self, config: ToyConfig = ToyConfig(), *, randomize: bool = True):
        self.config = config
        self.randomize = randomize

    obs_spec = ObsSpec((Term("pos", _XY, "position, m"), Term("vel", _XY, "velocity, m/s")))
    critic_extras_spec = ObsSpec((Term("mass", invariant(1), "mass, kg"),))

    obs_size = property(lambda self: 4)
    critic_obs_size = property(lambda self: 5)
    action_size = property(lambda self: 2)
    episode_length = property(lambda self: self.config.episode_length)
    history_length = property(lambda self: self.config.history_length)

    @property
    def symmetry(self) -> MDPSymmetry:
        obs = self.obs_spec.rep
        return MDPSymmetry(obs, obs.concat(self.critic_extras_spec.rep), _XY)

    def _obs(self, data: dict, mass: jax.Array) -> tuple[jax.Array, jax.Array]:
        obs = jnp.concatenate([data["p"], data["v"]])
        return obs, jnp.concatenate([obs, mass[None]])

    def reset(self, key: jax.Array) -> State:
        k_p, k_m = jax.random.split(key)
        p = jax.random.uniform(k_p, (2,), minval=-1.0, maxval=1.0)
        lo, hi = self.config.mass_range
        mass = jax.random.uniform(k_m, (), minval=lo, maxval=hi) if self.randomize else (
            jnp.asarray(0.5 * (lo + hi), jnp.float32)
        )
        data = {"p": p, "v": jnp.zeros(2)}
        obs, critic = self._obs(data, mass)
        zero = jnp.zeros(())
        return State(data, obs, critic, zero, zero, zero, info={"dr": {"mass": mass}},
                     metrics={"reward/position": zero})

    def step(self, state: State, action: jax.Array) -> State:
        mass = state.info["dr"]["mass"]
        v = state.data["v"] + self.config.dt * action / mass
        p = state.data["p"] + self.config.dt * v
        data = {"p": p, "v": v}
        obs, critic = self._obs(data, mass)
        reward = -jnp.sum(p**2)
        terminated = jnp.where(jnp.linalg.norm(p) > self.config.term_radius, 1.0, 0.0)
        return state.replace(data=data, obs=obs, critic_obs=critic, reward=reward,
                             terminated=terminated, truncated=jnp.zeros(()),
                             metrics={"reward/position": reward})

    def mirror_state(self, state: State) -> State:
        flip = lambda x: x * jnp.array([1.0, -1.0])
        data = {"p": flip(state.data["p"]), "v": flip(state.data["v"])}
        return state.replace(data=data, obs=self.symmetry.obs(state.obs),
                             critic_obs=self.symmetry.critic_obs(state.critic_obs))


def make_env(config: ToyConfig, *, randomize: bool = True) -> PointMass:
    """The registry factory for ``"toy"``."""
    return PointMass(config, randomize=randomize)
