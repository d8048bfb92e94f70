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

__all__ = ["MIN_STD", "STD_PARAMS", "EquivariantPolicy", "MLPPolicy", "std_param_name"]

STD_PARAMS = ("log", "raw")
"""How the state-independent std is parameterised: ``log`` (the parameter is log σ) or
``raw`` (the parameter is σ itself, clamped at `MIN_STD`, as rsl_rl's ActorCritic, which
the reference trained with). Under Adam a parameter moves by about the learning rate per
step, so raw σ anneals 1/σ times faster in log terms below σ = 1."""

MIN_STD = 1e-3
"""Floor of a raw σ (a step of Adam may push it below zero)."""


def std_param_name(std_param: str, tied: bool) -> str:
    """The std's parameter name: ``log_std`` / ``std`` (``_free`` when tied on orbits).

    Raises:
      ValueError: for an unknown parameterisation, listing the allowed ones.
    """
    if std_param not in STD_PARAMS:
        raise ValueError(f"unknown std_param {std_param!r}; choose one of: "
                         f"{', '.join(STD_PARAMS)}")
    return ("log_std" if std_param == "log" else "std") + ("_free" if tied else "")


def _std_param(module: nn.Module, std_param: str, init_std: float, size: int, tied: bool):
    """Declares the std parameter and returns log σ from it."""
    name = std_param_name(std_param, tied)
    if std_param == "log":
        return module.param(name, nn.initializers.constant(math.log(init_std)), (size,))
    std = module.param(name, nn.initializers.constant(init_std), (size,))
    return jnp.log(jnp.maximum(std, MIN_STD))


class MLPPolicy(nn.Module):
    """``obs [..., O] -> (mean [..., A], log_std [A])``; the std is a free A-vector.

    Params: ``mean`` (an `MLP`), and ``log_std [A]`` initialised to ``log(init_std)``
    (``std_param="log"``) or ``std [A]`` initialised to ``init_std`` (``"raw"``).
    ``weight_init`` and ``out_scale`` set the mean network's initial weights (`symmrl.nets.MLP`).
    """

    hidden: Sequence[int]
    action_size: int
    activation: str | Callable = "elu"
    init_std: float = 1.0
    std_param: str = "log"
    weight_init: str = "lecun"
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        mean = MLP(tuple(self.hidden), self.action_size, self.activation, self.weight_init,
                   self.out_scale, name="mean")(obs)
        log_std = _std_param(self, self.std_param, self.init_std, self.action_size, False)
        return mean, log_std


class EquivariantPolicy(nn.Module):
    """``obs -> (mean, log_std [A])`` with mean equivariant and σ tied on action orbits.

    Params: ``mean`` (an `EquivariantMLP` obs_rep → act_rep) and ``log_std_free
    [n_orbits]`` (``std_free`` for ``std_param="raw"``), one per orbit of the action
    coordinates under the group's permutations; σ is tied on orbits under either form.
    """

    obs_rep: Rep | SignedPerm
    act_rep: Rep | SignedPerm
    hidden: Sequence[int]
    activation: str | Callable = "elu"
    init_std: float = 1.0
    std_param: str = "log"
    weight_init: str = "lecun"
    out_scale: float = 1.0

    @nn.nowrap
    def mean_module(self) -> EquivariantMLP:
        """An unbound copy of the mean network (for counts and the dense export)."""
        return EquivariantMLP(
            self.obs_rep, self.act_rep, tuple(self.hidden), self.activation, self.weight_init,
            self.out_scale, parent=None
        )

    @nn.nowrap
    def action_orbits(self) -> tuple[np.ndarray, int]:
        """``(orbit[A], n_orbits)``: the log-std index of each action coordinate."""
        rin = as_rep(self.obs_rep)
        return perm_orbits(as_rep(self.act_rep, rin.group))

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        net = EquivariantMLP(
            self.obs_rep, self.act_rep, tuple(self.hidden), self.activation, self.weight_init,
            self.out_scale, name="mean"
        )
        mean = net(obs)
        orbit, n_orbits = self.action_orbits()
        free = _std_param(self, self.std_param, self.init_std, n_orbits, True)
        return mean, free[jnp.asarray(orbit)]
