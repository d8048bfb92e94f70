"""Exactly equivariant and invariant MLPs for signed-permutation reps of any finite group.

Design: **orbit weight tying** (`symmrl.nets.tying`). Each layer stores only the free
parameters θ of the equivariant linear maps (one per sign-consistent orbit of index pairs)
and builds its dense kernel inside ``__call__`` as ``θ[index] * sign``. Hence
f(ρ_in x) = ρ_out f(x) holds for *every* θ, not only at init, up to float rounding:

* minimal DoF (dim Hom_G; ≈1/|G| of dense), so Adam moments shrink with it;
* no basis solver (the maps are numpy gathers found once per rep pair and cached);
* the same FLOPs as a dense layer: one dense matmul; the gather is O(in·out), negligible
  next to a batch matmul; its backward is a segment sum into θ;
* a dense export is just the built kernel (`export_dense`).

Alternatives rejected: Reynolds projection
stores 2× the DoF; isotypic bases need a basis change around every activation; the
explicit two-stream form is C2-only. Hidden layers carry ``width/|G|`` copies of the
regular representation, a pure permutation, so pointwise activations commute with it.

Init: each free parameter is drawn like the lecun-normal entry of a dense layer of the
same width, with the fan-in corrected for the entries forced to zero in its output unit
(``weight_init="torch"``: uniform with a third of that variance, and uniform biases, as PyTorch's
``nn.Linear``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from symmrl.nets.mlp import MLP, check_init, dense_inits, get_activation
from symmrl.nets.tying import Tying, regular_rep, trivial_rep, tying
from symmrl.symmetry import Rep, SignedPerm, as_rep

__all__ = [
    "EquivariantDense",
    "EquivariantMLP",
    "InvariantMLP",
    "equivariant_counts",
    "export_dense",
    "layer_reps",
]

_TRUNC_STD = 0.87962566103423978  # std of a unit normal truncated to [-2, 2] (lecun_normal)


def _free_init(scale: np.ndarray, init: str = "lecun", gain: float = 1.0) -> Callable:
    """Each free parameter drawn like one entry of the dense layer (std ``scale``):
    truncated normal for ``lecun``; for ``torch``, uniform in ±scale (a third of the
    variance, as PyTorch's ``nn.Linear`` against lecun). ``gain`` multiplies the draw."""
    check_init(init)

    def draw(key, shape, dtype=jnp.float32):
        if init == "lecun":
            z = jax.random.truncated_normal(key, -2.0, 2.0, shape, dtype) / _TRUNC_STD
        else:
            z = jax.random.uniform(key, shape, dtype, -1.0, 1.0)
        z = z * jnp.asarray(scale, dtype)
        return z if gain == 1.0 else z * gain

    return draw


def _expand(theta: jax.Array, t: Tying) -> jax.Array:
    if t.n_free == 0:
        return jnp.zeros(t.shape, theta.dtype)
    return theta.at[t.index].get(mode="promise_in_bounds") * jnp.asarray(t.sign, theta.dtype)


class EquivariantDense(nn.Module):
    """An affine map ``[..., in_rep.size] -> [..., out_rep.size]`` equivariant for every θ.

    Params: ``kernel_free [n_free]`` and ``bias_free [n_bias]`` (the bias is ρ_out-invariant).
    ``weight_init`` (``lecun`` or ``torch``, see `symmrl.nets.INITS`) and ``scale`` (multiplies
    the kernel's draw) shape only the initial values; equivariance holds for every θ.
    """

    in_rep: Rep
    out_rep: Rep
    weight_init: str = "lecun"
    scale: float = 1.0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        kt = tying(self.out_rep, self.in_rep)
        bt = tying(self.out_rep, trivial_rep(self.out_rep.group, 1))
        theta_w = self.param("kernel_free", _free_init(kt.init_scale, self.weight_init, self.scale),
                             (kt.n_free,))
        _, b_init = dense_inits(self.weight_init, self.in_rep.size)
        theta_b = self.param("bias_free", b_init, (bt.n_free,))
        kernel = _expand(theta_w, kt).astype(x.dtype)
        bias = _expand(theta_b, bt)[0].astype(x.dtype)
        return x @ kernel + bias


def layer_reps(in_rep: Rep | SignedPerm, out_rep: Rep | SignedPerm, hidden: Sequence[int]):
    """The reps of every layer boundary: ``in_rep, regular×(h/|G|)..., out_rep``.

    Raises:
      ValueError: if a hidden width is not a multiple of |G|, or the reps' groups differ.
    """
    rin = as_rep(in_rep)
    rout = as_rep(out_rep, rin.group)
    order = rin.group.order
    reps = [rin]
    for i, h in enumerate(hidden):
        if h <= 0 or h % order:
            raise ValueError(
                f"hidden width {h} (layer {i}) is not a positive multiple of "
                f"|G| = {order} (group {rin.group.name}); the hidden layers carry copies "
                f"of the regular representation, e.g. use {max(order, h - h % order)}"
            )
        reps.append(regular_rep(rin.group, h // order))
    reps.append(rout)
    return reps


def _check_input(x: jax.Array, rep: Rep, who: str) -> None:
    if x.shape[-1] != rep.size:
        raise ValueError(
            f"{who} expects inputs whose last axis is {rep.size} (the size of its in_rep); "
            f"got shape {tuple(x.shape)}"
        )


def _stack(x: jax.Array, reps: Sequence[Rep], activation: str | Callable,
           weight_init: str = "lecun", out_scale: float = 1.0) -> jax.Array:
    """Builds the layers in the caller's compact scope, so params are ``layer_i``."""
    act = get_activation(activation)
    n = len(reps) - 1
    for i in range(n):
        scale = out_scale if i == n - 1 else 1.0
        x = EquivariantDense(reps[i], reps[i + 1], weight_init, scale, name=f"layer_{i}")(x)
        if i < n - 1:
            x = act(x)
    return x


class EquivariantMLP(nn.Module):
    """f: ``[..., in] -> [..., out]`` with f(ρ_in(g) x) = ρ_out(g) f(x) for all g and θ.

    Attributes:
      in_rep: a `Rep` (or a `SignedPerm`, meaning C2).
      out_rep: a `Rep` of the same group (or a `SignedPerm` for C2).
      hidden: hidden widths, each a multiple of |G|.
      activation: a pointwise activation name or callable.
      weight_init: ``lecun`` or ``torch`` (see `symmrl.nets.INITS`).
      out_scale: multiplies the last layer's kernel at init.
    """

    in_rep: Rep | SignedPerm
    out_rep: Rep | SignedPerm
    hidden: Sequence[int]
    activation: str | Callable = "elu"
    weight_init: str = "lecun"
    out_scale: float = 1.0

    @nn.nowrap
    def reps(self) -> list[Rep]:
        return layer_reps(self.in_rep, self.out_rep, tuple(self.hidden))

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        reps = self.reps()
        _check_input(x, reps[0], "EquivariantMLP")
        return _stack(x, reps, self.activation, self.weight_init, self.out_scale)


class InvariantMLP(nn.Module):
    """V: ``[..., in] -> [...]`` with V(ρ_in(g) x) = V(x) for all g and θ.

    An `EquivariantMLP` into one trivial coordinate (the last layer sums over each orbit
    of hidden units with one weight), squeezed.
    """

    in_rep: Rep | SignedPerm
    hidden: Sequence[int]
    activation: str | Callable = "elu"
    weight_init: str = "lecun"

    @nn.nowrap
    def reps(self) -> list[Rep]:
        rin = as_rep(self.in_rep)
        return layer_reps(rin, trivial_rep(rin.group, 1), tuple(self.hidden))

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        reps = self.reps()
        _check_input(x, reps[0], "InvariantMLP")
        return _stack(x, reps, self.activation, self.weight_init)[..., 0]


def equivariant_counts(module: EquivariantMLP | InvariantMLP) -> tuple[int, int]:
    """``(free, dense)`` parameter counts of an equivariant/invariant MLP (no init needed)."""
    reps = module.reps()
    free = dense = 0
    for ri, ro in itertools.pairwise(reps):
        free += tying(ro, ri).n_free + tying(ro, trivial_rep(ro.group, 1)).n_free
        dense += ri.size * ro.size + ro.size
    return free, dense


def export_dense(module: EquivariantMLP | InvariantMLP, variables: Any) -> tuple[MLP, dict]:
    """Bakes the tied weights into an ordinary `MLP` of the same widths.

    Returns:
      ``(mlp, mlp_variables)``; ``mlp.apply(mlp_variables, x)`` equals ``module.apply``
      (with a trailing axis of size 1 for an `InvariantMLP`) at the same cost as a dense MLP.
    """
    reps = module.reps()
    params = variables["params"]
    out: dict[str, dict[str, np.ndarray]] = {}
    for i, (ri, ro) in enumerate(itertools.pairwise(reps)):
        p = params[f"layer_{i}"]
        kt, bt = tying(ro, ri), tying(ro, trivial_rep(ro.group, 1))
        out[f"dense_{i}"] = {
            "kernel": jnp.asarray(kt.expand(np.asarray(p["kernel_free"]))),
            "bias": jnp.asarray(bt.expand(np.asarray(p["bias_free"]))[0]),
        }
    mlp = MLP(tuple(module.hidden), reps[-1].size, module.activation)
    return mlp, {"params": out}
