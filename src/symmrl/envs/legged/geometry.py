"""Rigid-body geometry on one unbatched env: quaternions (wxyz, MuJoCo's order), yaw,
heading, the upright cosine. Conventions follow the reference (legged_gym's
``quat_apply_yaw``: the twist about world z, not an Euler yaw)."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp


def quat_rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    """Rotates ``v[3]`` by the unit quaternion ``q = (w, x, y, z)``."""
    w, u = q[0], q[1:]
    return v + 2.0 * jnp.cross(u, jnp.cross(u, v) + w * v)


def quat_rotate_inv(q: jax.Array, v: jax.Array) -> jax.Array:
    """Rotates ``v[3]`` by the inverse of ``q`` (world → body frame)."""
    return quat_rotate(q * jnp.array([1.0, -1.0, -1.0, -1.0]), v)


def yaw_quat(q: jax.Array) -> jax.Array:
    """The twist of ``q`` about world z (x, y zeroed, renormalised): `quat_apply_yaw`."""
    t = q * jnp.array([1.0, 0.0, 0.0, 1.0])
    return t / jnp.sqrt(jnp.sum(t * t) + 1e-12)


def wrap_angle(a: jax.Array) -> jax.Array:
    """Wraps to [−π, π)."""
    return jnp.mod(a + jnp.pi, 2 * jnp.pi) - jnp.pi


def heading(q: jax.Array) -> jax.Array:
    """Heading: atan2 of the yaw-rotated body x-axis (= 2·atan2(z, w) of the twist)."""
    f = quat_rotate(yaw_quat(q), jnp.array([1.0, 0.0, 0.0]))
    return jnp.arctan2(f[1], f[0])


def upright_cos(quat: jax.Array, upright_vec: Sequence[float]) -> jax.Array:
    """cos between the body x-axis (world) and the yaw-rotated ``upright_vec``."""
    u = jnp.asarray(upright_vec, quat.dtype)
    u = quat_rotate(yaw_quat(quat), u / jnp.linalg.norm(u))
    return jnp.dot(quat_rotate(quat, jnp.array([1.0, 0.0, 0.0])), u)
