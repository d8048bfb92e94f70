"""The plain dense MLP and the activation names shared by every net in `symmrl.nets`."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

__all__ = ["ACTIVATIONS", "INITS", "MLP", "dense_inits", "get_activation"]

INITS = ("lecun", "torch")
"""Weight initialisations: ``lecun`` (flax's default: lecun-normal kernels, zero biases)
and ``torch`` (PyTorch's ``nn.Linear`` default, as the reference's rsl_rl nets: kernel and
bias uniform in ±1/sqrt(fan_in), i.e. a third of lecun's kernel variance)."""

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


def check_init(init: str) -> str:
    """Validates an initialisation name, with an error that lists the allowed ones."""
    if init not in INITS:
        raise ValueError(f"unknown init {init!r}; choose one of: {', '.join(INITS)}")
    return init


def _scaled(fn: Callable, scale: float) -> Callable:
    if scale == 1.0:
        return fn
    return lambda key, shape, dtype=jnp.float32: fn(key, shape, dtype) * scale


def dense_inits(init: str, fan_in: int, scale: float = 1.0) -> tuple[Callable, Callable]:
    """``(kernel_init, bias_init)`` of a dense layer with ``fan_in`` inputs.

    ``scale`` multiplies the kernel's draw (e.g. 0.01 for a near-zero output layer).
    """
    if check_init(init) == "lecun":
        return _scaled(nn.initializers.lecun_normal(), scale), nn.initializers.zeros_init()
    bound = 1.0 / max(fan_in, 1) ** 0.5
    uniform = lambda key, shape, dtype=jnp.float32: jax.random.uniform(
        key, shape, dtype, -bound, bound)
    return _scaled(uniform, scale), uniform


class MLP(nn.Module):
    """A dense MLP ``[..., in] -> [..., out_size]``; no activation after the last layer.

    Layers are named ``dense_0 .. dense_L`` (``kernel [in, out]``, ``bias [out]``), the
    layout the equivariant nets export to.

    Attributes:
      hidden: hidden widths, e.g. ``(512, 256, 128)``.
      out_size: output width.
      activation: a name from `ACTIVATIONS` or a callable.
      weight_init: a name from `INITS` (default ``lecun``: lecun-normal kernels, zero biases).
      out_scale: multiplies the last layer's kernel at init.
    """

    hidden: Sequence[int]
    out_size: int
    activation: str | Callable = "elu"
    weight_init: str = "lecun"
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = get_activation(self.activation)
        widths = (*tuple(self.hidden), self.out_size)
        for i, w in enumerate(widths):
            scale = self.out_scale if i == len(widths) - 1 else 1.0
            k_init, b_init = dense_inits(self.weight_init, x.shape[-1], scale)
            x = nn.Dense(w, kernel_init=k_init, bias_init=b_init, name=f"dense_{i}")(x)
            if i < len(widths) - 1:
                x = act(x)
        return x
