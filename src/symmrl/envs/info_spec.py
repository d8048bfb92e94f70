"""The layout of an env's ``state.info`` and the mirror's action on it: `InfoSpec`.

As `symmrl.symmetry.ObsSpec` declares each observation term with its representation,
an `InfoSpec` declares each ``info`` entry (`InfoTerm`): its name, how the mirror
acts on it and what it is. A task builds its reset dict with ``spec.build({...})``,
which refuses missing and unexpected keys, so the declaration cannot fall behind the
dict; ``spec.mirror(info)`` is then the mirror image used by a generic
`mirror_state`.

The mirror of an entry is one of:

* ``None``: unchanged (keys, counters, scalars such as masses and frictions);
* a `SignedPerm` (or C2 `Rep`): acts on the last axis; a 0-d array is a 1-vector;
* a `Transform` for what a signed permutation cannot say: `PhaseShift` (a gait clock's
  mirror is half a period on), `UnitFlip` (a U(0, 1) draw whose mirror is 1 − u),
  `RowsCols` (a ``[rows, cols]`` array such as per-foot positions);
* a nested `InfoSpec` for a dict entry.

Entries a spec does not declare are left to their owners: the wrappers mirror their
own (``final_obs``, ``final_critic_obs``) and keep the rest (counters, keys).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import jax.numpy as jnp
import numpy as np

from symmrl.symmetry import Rep, SignedPerm

__all__ = ["InfoSpec", "InfoTerm", "PhaseShift", "RowsCols", "Transform", "UnitFlip"]


class Transform:
    """A mirror action on an info entry that is not a signed permutation."""

    def __call__(self, x):
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class PhaseShift(Transform):
    """``x → (x + shift) mod period``: a gait phase whose mirror is half a period on."""

    shift: float = 0.5
    period: float = 1.0

    def __call__(self, x):
        return jnp.mod(x + self.shift, self.period)


@dataclasses.dataclass(frozen=True)
class UnitFlip(Transform):
    """``u_i → 1 − u_i`` where ``flip[i]``: U(0, 1) draws of mirror-odd quantities."""

    flip: tuple[bool, ...]

    def __call__(self, x):
        if x.shape[-1] != len(self.flip):
            raise ValueError(f"UnitFlip over {len(self.flip)} entries applied to shape {x.shape}")
        return jnp.where(np.asarray(self.flip), 1.0 - x, x)


@dataclasses.dataclass(frozen=True)
class RowsCols(Transform):
    """A ``[..., rows, cols]`` array: ``rows`` permutes the rows (e.g. legs), then ``cols``
    acts on each row (e.g. a polar vector)."""

    rows: SignedPerm
    cols: SignedPerm

    def __call__(self, x):
        return self.cols(self.rows(x.swapaxes(-1, -2)).swapaxes(-1, -2))


@dataclasses.dataclass(frozen=True)
class InfoTerm:
    """One ``info`` entry: its name, the mirror's action on it, and what it is."""

    name: str
    mirror: SignedPerm | Rep | Transform | InfoSpec | None
    doc: str = ""


@dataclasses.dataclass(frozen=True)
class InfoSpec:
    """The declared entries of an info dict (see the module docstring)."""

    terms: tuple[InfoTerm, ...]

    def __post_init__(self):
        object.__setattr__(self, "terms", tuple(self.terms))
        names = [t.name for t in self.terms]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate info entries: {dup}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.terms)

    def __add__(self, other: InfoSpec) -> InfoSpec:
        """Both specs' entries (e.g. the legged machinery's and a task's)."""
        return InfoSpec(self.terms + other.terms)

    def build(self, info: Mapping[str, Any], where: str = "info") -> dict[str, Any]:
        """Returns ``info`` as a dict after checking it has exactly the declared entries.

        Raises:
          KeyError: naming the missing and the unexpected entries.
        """
        missing = [n for n in self.names if n not in info]
        extra = [n for n in info if n not in self.names]
        if missing or extra:
            raise KeyError(f"{where} entries missing from the InfoSpec's declaration or the "
                           f"dict: declared but absent {missing}; present but undeclared {extra}")
        for t in self.terms:
            if isinstance(t.mirror, InfoSpec):
                t.mirror.build(info[t.name], f"{where}[{t.name!r}]")
        return dict(info)

    def mirror(self, info: Mapping[str, Any]) -> dict[str, Any]:
        """The mirror image of ``info``; undeclared entries are returned unchanged."""
        out = dict(info)
        for t in self.terms:
            out[t.name] = _apply(t.mirror, info[t.name])
        return out


def _apply(mirror: Any, x: Any) -> Any:
    if mirror is None:
        return x
    if isinstance(mirror, InfoSpec):
        return mirror.mirror(x)
    if isinstance(mirror, (SignedPerm, Rep)) and x.ndim == 0:
        return mirror(x.reshape(1)).reshape(())
    return mirror(x)
