"""Orbit weight tying: the exact parametrisation of equivariant linear maps (numpy, setup time).

For signed-permutation representations ρ_in, ρ_out of a finite group G, the linear maps
W with ρ_out(g) W ρ_in(g)⁻¹ = W for all g are spanned by *orbit sums* of matrix units:
G acts on index pairs with a sign, ``W[i, k] = s_out_g[i] s_in_g[k] W[p_out_g[i], p_in_g[k]]``.
An orbit whose stabiliser carries a −1 sign is forced to zero; every other orbit has one
free parameter. This module computes, once per pair of reps (cached), an int map into
the free-parameter vector and a sign map (0 where forced to zero), so that inside a jitted
forward ``kernel = theta[index] * sign`` is exactly equivariant for every ``theta``.

The number of free parameters equals dim Hom_G(ρ_in, ρ_out) = (1/|G|) Σ_g χ_in(g) χ_out(g)
(the tests check this). Everything here is numpy; nothing is traced.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from symmrl.symmetry import Group, Rep, SignedPerm, as_rep

__all__ = ["Tying", "perm_orbits", "regular_rep", "symmetrize_map", "trivial_rep", "tying"]


@dataclasses.dataclass(frozen=True, eq=False)
class Tying:
    """How a ``[n_in, n_out]`` kernel (``y = x @ kernel``) is built from free parameters.

    Attributes:
      index: ``[n_in, n_out]`` int32 index into the free-parameter vector.
      sign: ``[n_in, n_out]`` float32, ±1, or 0 where the entry is forced to zero.
      n_free: number of free parameters (one per sign-consistent orbit).
      init_scale: ``[n_free]`` float32 std of each free parameter at init: a dense
        lecun-normal draw corrected for the forced zeros of its output column,
        ``1/sqrt(#non-zero entries of that column)``.
    """

    index: np.ndarray
    sign: np.ndarray
    n_free: int
    init_scale: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.index.shape

    def expand(self, theta: np.ndarray) -> np.ndarray:
        """The dense kernel from free parameters (numpy; used by the dense export)."""
        theta = np.asarray(theta)
        if self.n_free == 0:
            return np.zeros(self.shape, dtype=np.float32)
        return (theta[self.index] * self.sign).astype(theta.dtype)


@functools.lru_cache(maxsize=512)
def tying(out_rep: Rep, in_rep: Rep) -> Tying:
    """The orbit tying of equivariant maps from ``in_rep`` to ``out_rep`` (same group).

    Raises:
      ValueError: if the reps belong to different groups.
    """
    if out_rep.group is not in_rep.group:
        raise ValueError(
            f"input and output reps belong to different groups ({in_rep.group.name}, "
            f"{out_rep.group.name})"
        )
    n_in, n_out = in_rep.size, out_rep.size
    pi, si = in_rep.perms().astype(np.int64), in_rep.signs()  # [G, n_in]
    po, so = out_rep.perms().astype(np.int64), out_rep.signs()  # [G, n_out]
    # Kernel entry (k, i) is W[i, k]; g sends it to (p_in[k], p_out[i]) with a sign:
    # kernel[pos] = sgn_g(pos) * kernel[g·pos] for every g.
    target = pi[:, :, None] * n_out + po[:, None, :]  # [G, n_in, n_out]
    sgn = si[:, :, None] * so[:, None, :]
    flat = np.arange(n_in * n_out, dtype=np.int64).reshape(n_in, n_out)
    stab_flip = np.any((target == flat) & (sgn < 0), axis=0)  # inconsistent orbit
    g_star = np.argmin(target, axis=0)  # the element reaching the orbit's representative
    rep = np.take_along_axis(target, g_star[None], axis=0)[0]
    rep_sign = np.take_along_axis(sgn, g_star[None], axis=0)[0]
    free = ~stab_flip
    uniq, inv = np.unique(rep[free], return_inverse=True)
    index = np.zeros((n_in, n_out), dtype=np.int32)
    index[free] = inv.astype(np.int32)
    sign = np.where(free, rep_sign, 0.0).astype(np.float32)
    nnz_col = np.maximum(free.sum(axis=0), 1)  # non-zero fan-in of each output unit
    init_scale = (1.0 / np.sqrt(nnz_col[uniq % n_out])).astype(np.float32)
    for a in (index, sign, init_scale):
        a.setflags(write=False)
    return Tying(index=index, sign=sign, n_free=len(uniq), init_scale=init_scale)


def trivial_rep(group: Group, n: int = 1) -> Rep:
    """``n`` invariant coordinates of ``group``."""
    return _trivial_rep(group, n)


@functools.lru_cache(maxsize=64)
def _trivial_rep(group: Group, n: int) -> Rep:
    return Rep(group, tuple(SignedPerm.identity(n) for _ in group.generators))


def regular_rep(group: Group, copies: int = 1) -> Rep:
    """``copies`` blocks of the regular representation, each block |G| consecutive units.

    In block coordinates indexed by group elements, ``(ρ(g)x)[h] = x[g⁻¹h]``: a pure
    permutation (no signs), so pointwise activations commute with it. For C2 it swaps
    the two units of each pair.
    """
    return _regular_rep(group, copies)


@functools.lru_cache(maxsize=64)
def _regular_rep(group: Group, copies: int) -> Rep:
    table = group.table
    inv = np.argmax(table == 0, axis=1)  # elements[0] is the identity
    gens = []
    for g in group.generators:
        gi = group.elements.index(g)
        gens.append(SignedPerm(table[inv[gi]]).tile(copies))
    return Rep(group, tuple(gens))


@functools.lru_cache(maxsize=256)
def perm_orbits(rep: Rep) -> tuple[np.ndarray, int]:
    """Orbits of the coordinates under the permutations of ``rep`` (signs ignored).

    Returns:
      ``(orbit[n] int32, n_orbits)``; orbits are numbered in order of first coordinate.
    """
    reach = rep.perms().min(axis=0)  # the group is closed: the orbit min is reached at once
    uniq, orbit = np.unique(reach, return_inverse=True)
    orbit = orbit.astype(np.int32)
    orbit.setflags(write=False)
    return orbit, len(uniq)


def symmetrize_map(rep: Rep | SignedPerm) -> Tying:
    """The tying of invariant vectors ``v = ρ(g) v``: ``v = theta[index[0]] * sign[0]``."""
    rep = as_rep(rep)
    return tying(rep, trivial_rep(rep.group, 1))
