"""The plain dense MLP and the activation names shared by every net in `symmrl.nets`."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

__all__ = ["ACTIVATIONS", "MLP", "get_activation"]

ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "elu": jax.nn.elu,
    "relu": jax.nn.relu,
    "tanh": jnp.tanh,
    "silu": jax.nn.silu,
    "gelu": jax.nn.gelu,
    "softplus": jax.nn.softplus,
    "identity": lambda x: x,
}


def get_activation(activation: str | Callable) -> Callable[[jax.Array], jax.Array]:
    """Looks up an activation by name (or passes a callable through).

    Raises:
      ValueError: for an unknown name, listing the known ones.
    """
    if callable(activation):
        return activation
    try:
        return ACTIVATIONS[activation]
    except KeyError:
        raise ValueError(
            f"unknown activation {activation!r}; choose one of: {', '.join(sorted(ACTIVATIONS))}"
        ) from None


class MLP(nn.Module):
    """A dense MLP ``[..., in] -> [..., out_size]``; no activation after the last layer.

    Layers are named ``dense_0 .. dense_L`` (``kernel [in, out]``, ``bias [out]``), the
    layout the equivariant nets export to. Kernels are lecun-normal, biases zero.

    Attributes:
      hidden: hidden widths, e.g. ``(512, 256, 128)``.
      out_size: output width.
      activation: a name from `ACTIVATIONS` or a callable.
    """

    hidden: Sequence[int]
    out_size: int
    activation: str | Callable = "elu"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = get_activation(self.activation)
        widths = (*tuple(self.hidden), self.out_size)
        for i, w in enumerate(widths):
            x = nn.Dense(w, name=f"dense_{i}")(x)
            if i < len(widths) - 1:
                x = act(x)
        return x
