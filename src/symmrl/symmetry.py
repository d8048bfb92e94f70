"""Symmetry as data: signed permutations, finite groups, representations, observation specs.

This module is the one source of truth for how the mirror acts. Envs declare the
representation of each observation term next to the term (`Term`), nets take the
resulting representations, PPO uses them to augment minibatches, and tests use them
to check equivariance numerically.

Conventions:
  * A signed permutation acts on the last axis: ``(g·x)[i] = sign[i] * x[perm[i]]``.
  * Quadruped joint order is FL, FR, RL, RR × (hip, thigh, calf); the sagittal mirror
    (y → −y) swaps left and right legs and flips the sign of hip (abduction) joints.
  * For the group C2 a bare `SignedPerm` (an involution) is accepted wherever a `Rep`
    is expected: it is the image of the one non-trivial element.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "C2",
    "QUADRUPED_JOINT_PERM",
    "QUADRUPED_JOINT_SIGN",
    "Group",
    "MDPSymmetry",
    "ObsSpec",
    "Rep",
    "SignedPerm",
    "Term",
    "as_rep",
    "axial_vector",
    "invariant",
    "leg_perm_joints",
    "negated",
    "polar_vector",
    "quadruped_joints",
    "quadruped_legs",
    "swap_pair",
    "velocity_command",
]


# --------------------------------------------------------------------------- SignedPerm


class SignedPerm:
    """A signed permutation matrix, stored as ``perm`` and ``sign``.

    ``rep(x)`` computes ``x[..., perm] * sign`` on the last axis of any batch (numpy or
    jax arrays); it is exact in floating point.

    Args:
      perm: a permutation of ``range(n)``.
      sign: ``n`` entries, each +1 or −1 (default all +1).

    Raises:
      ValueError: if ``perm`` is not a permutation, a sign is not ±1, or sizes differ.
    """

    __slots__ = ("_perm_np", "_sign_np", "_trivial_sign", "perm", "sign")

    def __init__(self, perm: Sequence[int], sign: Sequence[float] | None = None):
        perm_t = tuple(int(p) for p in perm)
        n = len(perm_t)
        if sorted(perm_t) != list(range(n)):
            bad = sorted(set(perm_t) ^ set(range(n)))
            raise ValueError(
                f"perm must be a permutation of 0..{n - 1}; got {list(perm_t)} "
                f"(missing or repeated: {bad})"
            )
        if sign is None:
            sign_t = (1,) * n
        else:
            sign_t = tuple(sign)
            if len(sign_t) != n:
                raise ValueError(f"sign has {len(sign_t)} entries but perm has {n}")
            bad = [(i, s) for i, s in enumerate(sign_t) if s not in (1, -1)]
            if bad:
                raise ValueError(f"sign entries must be +1 or -1; bad (index, value): {bad}")
            sign_t = tuple(int(s) for s in sign_t)
        object.__setattr__(self, "perm", perm_t)
        object.__setattr__(self, "sign", sign_t)
        object.__setattr__(self, "_perm_np", np.asarray(perm_t, dtype=np.int32))
        object.__setattr__(self, "_sign_np", np.asarray(sign_t, dtype=np.float32))
        object.__setattr__(self, "_trivial_sign", all(s == 1 for s in sign_t))

    def __setattr__(self, name, value):
        raise AttributeError("SignedPerm is immutable")

    # -- construction helpers
    @classmethod
    def identity(cls, n: int) -> SignedPerm:
        """The identity on ``n`` coordinates."""
        return cls(range(n))

    @classmethod
    def from_matrix(cls, m: np.ndarray, atol: float = 1e-9) -> SignedPerm:
        """Reads a dense signed-permutation matrix (``y = m @ x``)."""
        m = np.asarray(m)
        if m.ndim != 2 or m.shape[0] != m.shape[1]:
            raise ValueError(f"expected a square matrix, got shape {m.shape}")
        perm, sign = [], []
        for i, row in enumerate(m):
            nz = np.flatnonzero(np.abs(row) > atol)
            if len(nz) != 1 or abs(abs(row[nz[0]]) - 1) > atol:
                raise ValueError(f"row {i} of the matrix is not a signed unit vector: {row}")
            perm.append(int(nz[0]))
            sign.append(int(np.sign(row[nz[0]])))
        return cls(perm, sign)

    @staticmethod
    def concat(parts: Iterable[SignedPerm]) -> SignedPerm:
        """Direct sum: acts on the concatenation of the parts' coordinates, in order."""
        perm: list[int] = []
        sign: list[int] = []
        offset = 0
        for p in parts:
            p = _as_signed_perm(p)
            perm.extend(i + offset for i in p.perm)
            sign.extend(p.sign)
            offset += p.size
        return SignedPerm(perm, sign)

    # -- properties
    @property
    def size(self) -> int:
        return len(self.perm)

    @property
    def matrix(self) -> np.ndarray:
        """The dense ``[n, n]`` matrix M with ``rep(x) == M @ x``."""
        m = np.zeros((self.size, self.size), dtype=np.float32)
        m[np.arange(self.size), self._perm_np] = self._sign_np
        return m

    @property
    def perm_array(self) -> np.ndarray:
        return self._perm_np

    @property
    def sign_array(self) -> np.ndarray:
        return self._sign_np

    # -- algebra
    def __call__(self, x: Any) -> Any:
        """Applies the representation on the last axis of ``x`` (numpy or jax)."""
        if x.shape[-1] != self.size:
            raise ValueError(
                f"representation of size {self.size} applied to an array whose last axis "
                f"is {x.shape[-1]} (shape {tuple(x.shape)})"
            )
        y = x[..., self._perm_np]
        if self._trivial_sign:
            return y
        return y * self._sign_np.astype(x.dtype)

    def inverse(self) -> SignedPerm:
        """The inverse (for a signed permutation, its transpose)."""
        inv = np.empty(self.size, dtype=np.int64)
        inv[self._perm_np] = np.arange(self.size)
        return SignedPerm(inv, self._sign_np[inv].astype(int))

    def compose(self, other: SignedPerm) -> SignedPerm:
        """``self ∘ other``: first ``other``, then ``self``."""
        other = _as_signed_perm(other)
        if other.size != self.size:
            raise ValueError(f"cannot compose sizes {self.size} and {other.size}")
        q, t = other._perm_np, other._sign_np
        return SignedPerm(q[self._perm_np], (self._sign_np * t[self._perm_np]).astype(int))

    __matmul__ = compose

    def __pow__(self, k: int) -> SignedPerm:
        out = SignedPerm.identity(self.size)
        base = self if k >= 0 else self.inverse()
        for _ in range(abs(k)):
            out = base.compose(out)
        return out

    def tile(self, n: int) -> SignedPerm:
        """The same representation on ``n`` stacked copies (history frames)."""
        if n < 1:
            raise ValueError(f"tile needs n >= 1, got {n}")
        return SignedPerm.concat([self] * n)

    def is_identity(self) -> bool:
        return self._trivial_sign and self.perm == tuple(range(self.size))

    def is_involution(self) -> bool:
        return self.compose(self).is_identity()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SignedPerm) and (self.perm, self.sign) == (other.perm, other.sign)

    def __hash__(self) -> int:
        return hash((self.perm, self.sign))

    def __repr__(self) -> str:
        return f"SignedPerm(perm={list(self.perm)}, sign={list(self.sign)})"

    def __reduce__(self):
        return (SignedPerm, (self.perm, self.sign))


def _as_signed_perm(x: Any) -> SignedPerm:
    if isinstance(x, SignedPerm):
        return x
    raise TypeError(f"expected a SignedPerm, got {type(x).__name__}")


# --------------------------------------------------------------------------- groups


@dataclasses.dataclass(frozen=True, eq=False)
class Group:
    """A finite group, given by generators of a faithful signed-permutation action.

    The elements are found by closure; ``elements[0]`` is the identity. The Cayley
    table is computed once, so representations can be checked against it.

    Args:
      generators: signed permutations of one size that generate the group.
      name: for messages.
    """

    generators: tuple[SignedPerm, ...]
    name: str = "G"

    def __post_init__(self):
        gens = tuple(self.generators)
        if not gens:
            raise ValueError("a group needs at least one generator")
        sizes = {g.size for g in gens}
        if len(sizes) != 1:
            raise ValueError(f"generators must act on one space; sizes {sorted(sizes)}")
        object.__setattr__(self, "generators", gens)
        elements = _closure(gens)
        index = {e: i for i, e in enumerate(elements)}
        table = np.array([[index[a.compose(b)] for b in elements] for a in elements])
        object.__setattr__(self, "_elements", elements)
        object.__setattr__(self, "_index", index)
        object.__setattr__(self, "_table", table)

    @classmethod
    def cyclic(cls, n: int, name: str | None = None) -> Group:
        """C_n from its regular representation (C2 is the mirror group)."""
        return cls((SignedPerm([(i + 1) % n for i in range(n)]),), name or f"C{n}")

    @classmethod
    def klein(cls) -> Group:
        """K4 = C2 × C2: two commuting reflections (e.g. sagittal and transversal)."""
        a = SignedPerm([1, 0, 3, 2])
        b = SignedPerm([2, 3, 0, 1])
        return cls((a, b), "K4")

    @property
    def elements(self) -> tuple[SignedPerm, ...]:
        return self._elements

    @property
    def order(self) -> int:
        return len(self._elements)

    @property
    def table(self) -> np.ndarray:
        """``table[i, j]`` is the index of ``elements[i] ∘ elements[j]``."""
        return self._table

    def __repr__(self) -> str:
        return f"Group({self.name}, order={self.order})"


def _closure(gens: Sequence[SignedPerm]) -> tuple[SignedPerm, ...]:
    ident = SignedPerm.identity(gens[0].size)
    elements = [ident]
    seen = {ident}
    frontier = [ident]
    while frontier:
        nxt = []
        for e in frontier:
            for g in gens:
                h = g.compose(e)
                if h not in seen:
                    seen.add(h)
                    elements.append(h)
                    nxt.append(h)
        frontier = nxt
        if len(elements) > 100_000:
            raise ValueError("group closure exceeded 100000 elements; is it finite?")
    return tuple(elements)


C2 = Group.cyclic(2)


@dataclasses.dataclass(frozen=True, eq=False)
class Rep:
    """A signed-permutation representation of a `Group`: the images of its generators.

    The images must satisfy the group's relations; this is checked at construction by
    closing the joint action (group ⊕ images) and comparing orders.

    Args:
      group: the abstract group.
      generators: one `SignedPerm` per group generator, all of one size.
    """

    group: Group
    generators: tuple[SignedPerm, ...]

    def __post_init__(self):
        gens = tuple(_as_signed_perm(g) for g in self.generators)
        if len(gens) != len(self.group.generators):
            raise ValueError(
                f"{self.group.name} has {len(self.group.generators)} generators; "
                f"got {len(gens)} images"
            )
        sizes = {g.size for g in gens}
        if len(sizes) != 1:
            raise ValueError(f"generator images must have one size; got {sorted(sizes)}")
        object.__setattr__(self, "generators", gens)
        joint = _closure(
            [SignedPerm.concat([a, b]) for a, b in zip(self.group.generators, gens, strict=True)]
        )
        if len(joint) != self.group.order:
            raise ValueError(
                f"the images do not define a representation of {self.group.name}: they "
                f"violate its relations (joint closure has {len(joint)} elements, the "
                f"group {self.group.order}); e.g. a C2 image must be an involution"
            )
        n_g = self.group.generators[0].size
        images = [None] * self.group.order
        for j in joint:
            g_part = SignedPerm([p for p in j.perm[:n_g]], j.sign[:n_g])
            images[self.group._index[g_part]] = SignedPerm(
                [p - n_g for p in j.perm[n_g:]], j.sign[n_g:]
            )
        object.__setattr__(self, "_images", tuple(images))

    @property
    def size(self) -> int:
        return self.generators[0].size

    @property
    def elements(self) -> tuple[SignedPerm, ...]:
        """The image of each group element, aligned with ``group.elements``."""
        return self._images

    def matrices(self) -> np.ndarray:
        """``[|G|, n, n]`` dense matrices."""
        return np.stack([e.matrix for e in self._images])

    def perms(self) -> np.ndarray:
        """``[|G|, n]`` int permutations, for gathers inside jitted code."""
        return np.stack([e.perm_array for e in self._images])

    def signs(self) -> np.ndarray:
        """``[|G|, n]`` float signs."""
        return np.stack([e.sign_array for e in self._images])

    def __call__(self, x: Any, element: int = 1) -> Any:
        """Applies the image of ``group.elements[element]`` (default: the first non-identity)."""
        return self._images[element](x)

    def concat(self, *others: Rep | SignedPerm) -> Rep:
        """Direct sum with other representations of the same group."""
        reps = [self] + [as_rep(o, self.group) for o in others]
        return Rep.direct_sum(reps)

    @staticmethod
    def direct_sum(reps: Sequence[Rep]) -> Rep:
        group = reps[0].group
        for r in reps:
            if r.group is not group:
                raise ValueError(f"cannot add representations of {r.group} and {group}")
        gens = tuple(
            SignedPerm.concat([r.generators[k] for r in reps]) for k in range(len(group.generators))
        )
        return Rep(group, gens)

    def tile(self, n: int) -> Rep:
        return Rep(self.group, tuple(g.tile(n) for g in self.generators))

    def multiplicities(self) -> tuple[int, int]:
        """For C2: (number of +1 eigenvalues, number of −1 eigenvalues)."""
        if self.group.order != 2:
            raise ValueError("multiplicities() is defined for C2 representations")
        tr = int(np.trace(self._images[1].matrix))
        return (self.size + tr) // 2, (self.size - tr) // 2

    def invariant_projector(self) -> np.ndarray:
        """``[n, n]`` projector onto the fixed subspace: the group average of the images."""
        return self.matrices().mean(axis=0)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Rep)
            and other.group is self.group
            and other.generators == self.generators
        )

    def __hash__(self) -> int:
        return hash((id(self.group), self.generators))

    def __repr__(self) -> str:
        return f"Rep({self.group.name}, size={self.size})"


def as_rep(x: Rep | SignedPerm, group: Group | None = None) -> Rep:
    """Turns a `SignedPerm` into a C2 `Rep` (its image of the mirror); passes a `Rep` on.

    Raises:
      TypeError: for anything else.
      ValueError: if a SignedPerm is given for a group other than C2, or is not an involution.
    """
    if isinstance(x, Rep):
        if group is not None and x.group is not group:
            raise ValueError(f"representation of {x.group.name}, expected {group.name}")
        return x
    if isinstance(x, SignedPerm):
        if group is not None and group is not C2:
            raise ValueError(
                f"a bare SignedPerm stands for a C2 representation; for {group.name} "
                "build Rep(group, generators)"
            )
        if not x.is_involution():
            raise ValueError(f"a C2 mirror must be an involution (g·g = e); {x} is not")
        return Rep(C2, (x,))
    raise TypeError(f"expected a Rep or SignedPerm, got {type(x).__name__}")


# --------------------------------------------------------------------------- blocks (C2)


def invariant(n: int = 1) -> SignedPerm:
    """``n`` scalars unchanged by the mirror (heights, friction, masses, vx)."""
    return SignedPerm.identity(n)


def negated(n: int = 1) -> SignedPerm:
    """``n`` scalars that change sign (a lateral offset, a yaw rate)."""
    return SignedPerm(range(n), [-1] * n)


def polar_vector() -> SignedPerm:
    """A 3-vector (position, velocity, gravity, force) under y → −y: (x, −y, z)."""
    return SignedPerm([0, 1, 2], [1, -1, 1])


def axial_vector() -> SignedPerm:
    """A pseudo-vector (angular velocity, torque) under y → −y: (−x, y, −z)."""
    return SignedPerm([0, 1, 2], [-1, 1, -1])


def swap_pair() -> SignedPerm:
    """Two entries that trade places (clocks of mirrored legs, door side one-hot)."""
    return SignedPerm([1, 0])


def velocity_command() -> SignedPerm:
    """A (vx, vy, ωz) command: (vx, −vy, −ωz)."""
    return SignedPerm([0, 1, 2], [1, -1, -1])


QUADRUPED_JOINT_PERM = (3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8)
QUADRUPED_JOINT_SIGN = (-1, 1, 1) * 4


def leg_perm_joints(
    leg_perm: Sequence[int], joint_signs: Sequence[int], joints_per_leg: int | None = None
) -> SignedPerm:
    """A joint-space representation from a leg permutation and per-joint signs.

    Args:
      leg_perm: ``leg_perm[i]`` is the leg whose values land on leg ``i``.
      joint_signs: the sign of each joint within a leg (length ``joints_per_leg``), or of
        every joint (length ``len(leg_perm) * joints_per_leg``).
      joints_per_leg: defaults to ``len(joint_signs)`` when that is per leg.
    """
    nl = len(leg_perm)
    if joints_per_leg is None:
        joints_per_leg = len(joint_signs) if len(joint_signs) != nl * 3 else 3
    signs = list(joint_signs)
    if len(signs) == joints_per_leg:
        signs = signs * nl
    if len(signs) != nl * joints_per_leg:
        raise ValueError(
            f"joint_signs has {len(joint_signs)} entries; need {joints_per_leg} or "
            f"{nl * joints_per_leg}"
        )
    perm = [leg_perm[i // joints_per_leg] * joints_per_leg + i % joints_per_leg
            for i in range(nl * joints_per_leg)]
    return SignedPerm(perm, signs)


def quadruped_joints() -> SignedPerm:
    """12 joint values (q, q̇, actions, targets) in FL, FR, RL, RR × (hip, thigh, calf) order."""
    return SignedPerm(QUADRUPED_JOINT_PERM, QUADRUPED_JOINT_SIGN)


def quadruped_legs(values_per_leg: int = 1) -> SignedPerm:
    """Per-leg values that swap left/right without sign change (friction, contacts, clocks)."""
    return leg_perm_joints([1, 0, 3, 2], [1] * values_per_leg, values_per_leg)


# --------------------------------------------------------------------------- obs specs


@dataclasses.dataclass(frozen=True)
class Term:
    """One named observation term and how the mirror acts on it.

    Args:
      name: unique within a spec.
      rep: the term's representation (a `SignedPerm` for C2, or a `Rep`).
      doc: what the term is, with units and scale.
    """

    name: str
    rep: SignedPerm | Rep
    doc: str = ""

    @property
    def size(self) -> int:
        return self.rep.size


@dataclasses.dataclass(frozen=True)
class ObsSpec:
    """An ordered list of named terms: the layout of one observation vector.

    ``spec.rep`` is the direct sum of the terms' representations; ``spec.slice(name)``
    locates a term (``frame=`` picks a history frame after `stack`).
    """

    terms: tuple[Term, ...]
    frames: int = 1

    def __post_init__(self):
        object.__setattr__(self, "terms", tuple(self.terms))
        names = [t.name for t in self.terms]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate observation term names: {dup}")
        if self.frames < 1:
            raise ValueError(f"frames must be >= 1, got {self.frames}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.terms)

    @property
    def frame_size(self) -> int:
        return sum(t.size for t in self.terms)

    @property
    def size(self) -> int:
        return self.frame_size * self.frames

    @property
    def group(self) -> Group:
        return self.rep.group

    @property
    def rep(self) -> Rep:
        frame = Rep.direct_sum([as_rep(t.rep) for t in self.terms])
        return frame.tile(self.frames) if self.frames > 1 else frame

    def term(self, name: str) -> Term:
        for t in self.terms:
            if t.name == name:
                return t
        raise KeyError(f"unknown observation term {name!r}; terms: {', '.join(self.names)}")

    def slice(self, name: str, frame: int = -1) -> slice:
        """Where term ``name`` lies in the flat vector; ``frame`` −1 is the newest."""
        if not -self.frames <= frame < self.frames:
            raise IndexError(f"frame {frame} out of range for {self.frames} frames")
        frame %= self.frames
        offset = frame * self.frame_size
        for t in self.terms:
            if t.name == name:
                return slice(offset, offset + t.size)
            offset += t.size
        raise KeyError(f"unknown observation term {name!r}; terms: {', '.join(self.names)}")

    def stack(self, n: int) -> ObsSpec:
        """The spec of ``n`` frames of this (single-frame) spec, oldest first."""
        if self.frames != 1:
            raise ValueError("stack() applies to a single-frame spec")
        return ObsSpec(self.terms, frames=n)

    def build(self, values: dict[str, Any], xp: Any = np) -> Any:
        """Concatenates a dict of per-term arrays in spec order (single frame).

        Raises:
          KeyError: on a missing or unexpected term.
          ValueError: on a term of the wrong size.
        """
        missing = [n for n in self.names if n not in values]
        extra = [n for n in values if n not in self.names]
        if missing or extra:
            raise KeyError(f"observation terms missing: {missing}; unexpected: {extra}")
        parts = []
        for t in self.terms:
            v = values[t.name]
            if v.shape[-1] != t.size:
                raise ValueError(f"term {t.name!r} has size {v.shape[-1]}, spec says {t.size}")
            parts.append(v)
        return xp.concatenate(parts, axis=-1)


@dataclasses.dataclass(frozen=True)
class MDPSymmetry:
    """How the group acts on an env's actor observation, critic observation and action.

    The value function is invariant; rewards and dones are invariant. ``adaptation``
    (optional) is the representation of what an adaptation module of the actor's
    observation outputs, the quantities it stands for (dribble: the critic's privileged
    base and ball velocities; `PPOConfig.adaptation_hidden`); None: the task declares none.
    """

    obs: Rep
    critic_obs: Rep
    action: Rep
    adaptation: Rep | None = None

    def __post_init__(self):
        obs, critic, act = as_rep(self.obs), as_rep(self.critic_obs), as_rep(self.action)
        if not (obs.group is critic.group is act.group):
            raise ValueError("obs, critic_obs and action must represent one group")
        object.__setattr__(self, "obs", obs)
        object.__setattr__(self, "critic_obs", critic)
        object.__setattr__(self, "action", act)
        if self.adaptation is not None:  # ValueError for another group
            object.__setattr__(self, "adaptation", as_rep(self.adaptation, obs.group))

    @property
    def group(self) -> Group:
        return self.obs.group
