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
    With ``adaptation_hidden``, an adaptation module ``adaptation`` (an `MLP` obs →
    ``latent_size``, the same activation and init) feeds the mean network, which reads
    ``concat(obs, latent)`` (the reference's dribbling actor).
    """

    hidden: Sequence[int]
    action_size: int
    activation: str | Callable = "elu"
    init_std: float = 1.0
    std_param: str = "log"
    weight_init: str = "lecun"
    out_scale: float = 1.0
    adaptation_hidden: Sequence[int] = ()
    latent_size: int = 0

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = obs
        if self.adaptation_hidden:
            latent = MLP(tuple(self.adaptation_hidden), self.latent_size, self.activation,
                         self.weight_init, name="adaptation")(obs)
            x = jnp.concatenate([obs, latent], axis=-1)
        mean = MLP(tuple(self.hidden), self.action_size, self.activation, self.weight_init,
                   self.out_scale, name="mean")(x)
        log_std = _std_param(self, self.std_param, self.init_std, self.action_size, False)
        return mean, log_std


class EquivariantPolicy(nn.Module):
    """``obs -> (mean, log_std [A])`` with mean equivariant and σ tied on action orbits.

    Params: ``mean`` (an `EquivariantMLP` obs_rep → act_rep) and ``log_std_free
    [n_orbits]`` (``std_free`` for ``std_param="raw"``), one per orbit of the action
    coordinates under the group's permutations; σ is tied on orbits under either form.
    With ``adaptation_hidden``, an equivariant adaptation module ``adaptation``
    (obs_rep → ``latent_rep``) feeds the mean network, which reads ``concat(obs,
    latent)`` with the representation obs_rep ⊕ latent_rep, so the mean stays
    equivariant (the reference's dribbling EMLPs).
    """

    obs_rep: Rep | SignedPerm
    act_rep: Rep | SignedPerm
    hidden: Sequence[int]
    activation: str | Callable = "elu"
    init_std: float = 1.0
    std_param: str = "log"
    weight_init: str = "lecun"
    out_scale: float = 1.0
    adaptation_hidden: Sequence[int] = ()
    latent_rep: Rep | SignedPerm | None = None

    @nn.nowrap
    def mean_in_rep(self) -> Rep | SignedPerm:
        """The mean network's input representation: obs_rep (⊕ latent_rep)."""
        if not self.adaptation_hidden:
            return self.obs_rep
        rin = as_rep(self.obs_rep)
        return rin.concat(as_rep(self.latent_rep, rin.group))

    @nn.nowrap
    def mean_module(self) -> EquivariantMLP:
        """An unbound copy of the mean network (for counts and the dense export)."""
        return EquivariantMLP(
            self.mean_in_rep(), self.act_rep, tuple(self.hidden), self.activation,
            self.weight_init, self.out_scale, parent=None
        )

    @nn.nowrap
    def adaptation_module(self) -> EquivariantMLP | None:
        """An unbound copy of the adaptation module (None without one)."""
        if not self.adaptation_hidden:
            return None
        if self.latent_rep is None:
            raise ValueError("an adaptation module needs latent_rep, the representation of "
                             "its output")
        return EquivariantMLP(self.obs_rep, self.latent_rep, tuple(self.adaptation_hidden),
                              self.activation, self.weight_init, parent=None)

    @nn.nowrap
    def action_orbits(self) -> tuple[np.ndarray, int]:
        """``(orbit[A], n_orbits)``: the log-std index of each action coordinate."""
        rin = as_rep(self.obs_rep)
        return perm_orbits(as_rep(self.act_rep, rin.group))

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = obs
        if self.adaptation_hidden:
            adapt = self.adaptation_module()
            latent = EquivariantMLP(adapt.in_rep, adapt.out_rep, adapt.hidden, self.activation,
                                    self.weight_init, name="adaptation")(obs)
            x = jnp.concatenate([obs, latent], axis=-1)
        net = EquivariantMLP(
            self.mean_in_rep(), self.act_rep, tuple(self.hidden), self.activation,
            self.weight_init, self.out_scale, name="mean"
        )
        mean = net(x)
        orbit, n_orbits = self.action_orbits()
        free = _std_param(self, self.std_param, self.init_std, n_orbits, True)
        return mean, free[jnp.asarray(orbit)]
