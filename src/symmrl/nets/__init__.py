"""Networks: dense, exactly equivariant and invariant MLPs, Gaussian heads, the factory.

Public API: `MLP`, `EquivariantMLP`, `InvariantMLP`, `MLPPolicy`, `EquivariantPolicy`,
`make_actor_critic` / `ActorCritic`, `export_dense`, `param_counts`, and the pure
Gaussian functions in `symmrl.nets.distribution`.
"""

from symmrl.nets import distribution
from symmrl.nets.equivariant import EquivariantDense, EquivariantMLP, InvariantMLP, export_dense
from symmrl.nets.factory import KINDS, ActorCritic, count_params, make_actor_critic, param_counts
from symmrl.nets.mlp import ACTIVATIONS, INITS, MLP
from symmrl.nets.policy import STD_PARAMS, EquivariantPolicy, MLPPolicy
from symmrl.nets.tying import regular_rep, trivial_rep

__all__ = [
    "ACTIVATIONS",
    "INITS",
    "KINDS",
    "MLP",
    "ActorCritic",
    "EquivariantDense",
    "EquivariantMLP",
    "EquivariantPolicy",
    "InvariantMLP",
    "MLPPolicy",
    "STD_PARAMS",
    "count_params",
    "distribution",
    "export_dense",
    "make_actor_critic",
    "param_counts",
    "regular_rep",
    "trivial_rep",
]
