"""Gaussian policy heads: a mean network plus a state-independent log-std.

The equivariant head ties the log-std across each orbit of the action rep's permutation
(σ = |ρ_a| σ), so with an equivariant mean π(ρ_a a | ρ_s s) = π(a | s) exactly for all
parameters. A free per-action std (as in the reference) would break this: the mirrored
sample would be scored under a different σ, and PPO's reuse of logp_old for mirrored
samples would be wrong.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from symmrl.nets.equivariant import EquivariantMLP
from symmrl.nets.mlp import MLP
from symmrl.nets.tying import perm_orbits
from symmrl.symmetry import Rep, SignedPerm, as_rep

__all__ = ["EquivariantPolicy", "MLPPolicy"]


class MLPPolicy(nn.Module):
    """``obs [..., O] -> (mean [..., A], log_std [A])``; the log-std is a free A-vector.

    Params: ``mean`` (an `MLP`), ``log_std [A]`` initialised to ``log(init_std)``.
    """

    hidden: Sequence[int]
    action_size: int
    activation: str | Callable = "elu"
    init_std: float = 1.0

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        mean = MLP(tuple(self.hidden), self.action_size, self.activation, name="mean")(obs)
        log_std = self.param(
            "log_std", nn.initializers.constant(math.log(self.init_std)), (self.action_size,)
        )
        return mean, log_std


class EquivariantPolicy(nn.Module):
    """``obs -> (mean, log_std [A])`` with mean equivariant and σ tied on action orbits.

    Params: ``mean`` (an `EquivariantMLP` obs_rep → act_rep) and ``log_std_free
    [n_orbits]``, one per orbit of the action coordinates under the group's permutations.
    """

    obs_rep: Rep | SignedPerm
    act_rep: Rep | SignedPerm
    hidden: Sequence[int]
    activation: str | Callable = "elu"
    init_std: float = 1.0

    @nn.nowrap
    def mean_module(self) -> EquivariantMLP:
        """An unbound copy of the mean network (for counts and the dense export)."""
        return EquivariantMLP(
            self.obs_rep, self.act_rep, tuple(self.hidden), self.activation, parent=None
        )

    @nn.nowrap
    def action_orbits(self) -> tuple[np.ndarray, int]:
        """``(orbit[A], n_orbits)``: the log-std index of each action coordinate."""
        rin = as_rep(self.obs_rep)
        return perm_orbits(as_rep(self.act_rep, rin.group))

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        net = EquivariantMLP(
            self.obs_rep, self.act_rep, tuple(self.hidden), self.activation, name="mean"
        )
        mean = net(obs)
        orbit, n_orbits = self.action_orbits()
        free = self.param(
            "log_std_free", nn.initializers.constant(math.log(self.init_std)), (n_orbits,)
        )
        return mean, free[jnp.asarray(orbit)]
