"""Reward terms the SymmLoco tasks share, and the negative-scale reward curriculum.

Each term is a pure function of one unbatched env's quantities and returns the *raw*
(unscaled) value; a task multiplies by scale·dt·curriculum (`scale_terms`), sums, and
clips at ≥ 0 (SymmLoco's ``legged_robot.py`` reward functions, ``only_positive_rewards``).
The terms the three CyberDog2 tasks share, fed from an env, are
`symmrl.envs.legged.rear_stand.RearStand.reward_terms`. Leg order
FL, FR, RL, RR (front ``[:2]``, rear ``[2:]``). The quantities they are fed (upright
cosine, heading, contact forces, PD targets, joint limits) come from
`symmrl.envs.legged` and the robot (`symmrl.envs.robots.base.Robot`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

# --------------------------------------------------------------------------- terms


def r_feet_slip(foot_vxy: jax.Array, foot_wz: jax.Array, foot_h: jax.Array) -> jax.Array:
    """Σ over feet lower than 3 cm of |v_xy|² + (ω_z/π)². Shapes [4, 2], [4], [4]."""
    low = foot_h < 0.03
    return jnp.sum(low * (jnp.sum(foot_vxy**2, -1) + (foot_wz / jnp.pi) ** 2))


def r_collision(flags: jax.Array, t: jax.Array) -> jax.Array:
    """Number of penalised bodies in contact (|F| > 0.1), only after the first 30 steps."""
    return jnp.sum(flags) * (t > 30).astype(flags.dtype)


def r_torque_limits(tau: jax.Array, soft: float = 6.0) -> jax.Array:
    return jnp.sum(jax.nn.relu(jnp.abs(tau) - soft))


def r_rear_air(rear_foot_fz: jax.Array, rear_calf_fz: jax.Array) -> jax.Array:
    """1[both rear feet unloaded] + #rear calves loaded while their foot is not."""
    foot_air = rear_foot_fz < 1.0
    n = jnp.all(foot_air) + jnp.sum((rear_calf_fz >= 1.0) & foot_air)
    return n.astype(rear_foot_fz.dtype)


def r_action_rate(a: jax.Array, a_prev: jax.Array) -> jax.Array:
    return jnp.sum((a - a_prev) ** 2)


def r_action_q_diff(target: jax.Array, q_pre: jax.Array, t: jax.Array) -> jax.Array:
    """Σ(target − q)² of the action's PD targets with the pre-step q, only while t ≤ 30."""
    return jnp.sum((target - q_pre) ** 2) * (t <= 30)


def r_dof_vel(qd: jax.Array) -> jax.Array:
    return jnp.sum(qd**2)


def r_dof_acc(qd: jax.Array, qd_prev: jax.Array, dt: float) -> jax.Array:
    return jnp.sum(((qd_prev - qd) / dt) ** 2)


def soft_limits(lower, upper, frac: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits ``[J]`` shrunk to ``frac`` of each range about its centre."""
    lower, upper = np.asarray(lower), np.asarray(upper)
    mid = 0.5 * (lower + upper)
    half = 0.5 * frac * (upper - lower)
    return mid - half, mid + half


def r_dof_pos_limits(q: jax.Array, lo: np.ndarray, hi: np.ndarray) -> jax.Array:
    """Σ of how far q lies outside [lo, hi] (the `soft_limits`)."""
    return jnp.sum(jax.nn.relu(lo - q) + jax.nn.relu(q - hi))


def r_upright(c: jax.Array) -> jax.Array:
    return (0.5 * c + 0.5) ** 2


def r_lift_up_linear(h: jax.Array) -> jax.Array:
    return jnp.clip((h - 0.15) / 0.27, 0.0, 1.0)


def r_foot_shift(feet: jax.Array, feet_init: jax.Array, t: jax.Array,
                 terrain_z: jax.Array | float = 0.0) -> jax.Array:
    """While t < 30: rear feet drift from (xy_init, 0.02) + front feet moving back/sideways.

    ``feet``, ``feet_init`` ``[4, 3]`` (FL, FR, RL, RR), world frame.
    """
    rear_goal = jnp.concatenate([feet_init[2:, :2], jnp.full((2, 1), 0.02) + terrain_z], -1)
    rear = jnp.mean(jnp.linalg.norm(feet[2:] - rear_goal, axis=-1))
    dx = jax.nn.relu(feet_init[:2, 0] - feet[:2, 0])
    dy = jnp.abs(feet[:2, 1] - feet_init[:2, 1])
    front = jnp.mean(jnp.sqrt(dx**2 + dy**2 + 1e-12))
    return (rear + front) * (t < 30)


def _phi(x: jax.Array, sigma: float = 0.07) -> jax.Array:
    return jax.scipy.stats.norm.cdf(x, scale=sigma)


def r_feet_clearance(rear_z: jax.Array, rear_phase: jax.Array, t: jax.Array,
                     terrain_z: jax.Array | float = 0.0) -> jax.Array:
    """Rear-foot swing-height tracking (stand/slope), only after t > 30. Shapes [2]."""
    f = jnp.mod(rear_phase, 1.0)
    phat = 1.0 - jnp.abs(1.0 - 2.0 * jnp.clip(2.0 * f - 1.0, 0.0, 1.0))
    c = _phi(f) * (1 - _phi(f - 0.5)) + _phi(f - 1.0) * (1 - _phi(f - 1.5))
    err = (0.05 * phat + terrain_z + 0.02 - rear_z) ** 2
    return jnp.sum(err * (1.0 - c)) * (t > 30)


# --------------------------------------------------------------------------- curriculum


def scale_terms(raw: dict[str, jax.Array], scales: Any, dt: float,
                cl: jax.Array | None = None) -> dict[str, jax.Array]:
    """Every raw term × its scale × ``dt``, in the order of the fields of ``scales`` (a
    task's reward-scales dataclass: the order the reward sums them in).

    With ``cl`` the negative scales are × cl (`curriculum_scales`), the positive ones
    arrays of the default float; without it every scale is the plain float.

    Raises:
      KeyError: a term without a scale or a scale without a term, named.
    """
    names = [f.name for f in dataclasses.fields(scales)]
    if set(names) != set(raw):
        raise KeyError(f"reward terms without a scale: {sorted(set(raw) - set(names))}; "
                       f"scales without a term: {sorted(set(names) - set(raw))}")
    s = dataclasses.asdict(scales)
    if cl is not None:
        s = curriculum_scales(s, cl)
    return {name: raw[name] * s[name] * dt for name in names}


def curriculum_scales(scales: dict[str, float], cl: jax.Array) -> dict[str, jax.Array]:
    """Negative scales multiplied by the curriculum factor ``cl``; positive unchanged."""
    return {k: (s * cl if s < 0 else jnp.asarray(s, float)) for k, s in scales.items()}


def update_reward_curriculum(cl: jax.Array, step: jax.Array, done: jax.Array,
                             returns: jax.Array, *, every: int = 200, threshold: float = 0.2,
                             cl_step: float = 0.2) -> jax.Array:
    """The reference reward curriculum on a batch (``done``, ``returns`` ``[B]``).

    Every ``every`` global steps, if some env ended and the mean return of those that
    ended exceeds ``threshold``, the factor grows by ``cl_step`` (capped at 1).
    """
    n = jnp.sum(done)
    mean_ret = jnp.sum(done * returns) / jnp.maximum(n, 1)
    grow = (step % every == 0) & (n > 0) & (mean_ret > threshold)
    return jnp.where(grow, jnp.minimum(cl + cl_step, 1.0), cl)
