"""dribble observation layout and gait clock: named terms with their mirror
representations, the obs noise scales, the gait's foot phases and desired contacts, and
the noise-free observation (SymmLoco ``dribbling``: the sensors of
``scripts/train_dribbling.py``, ``legged_robot.py``'s ``_step_contact_targets``; the mirror
as in its MorphoSymm field types).

Actor frame (78): ball position (body frame, z = 0, stale), gravity, forward, the 15
commands, q − q0, q̇·0.05, a_t, a_t−1, the four feet's clocks, the timing pair (gravity,
forward and q − q0 are the layer's terms, `symmrl.envs.legged.obs`).
Critic extras (6): base velocity (body frame), ball velocity (world frame).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs import legged as lg
from symmrl.envs.legged import obs as lobs
from symmrl.symmetry import (
    ObsSpec,
    SignedPerm,
    Term,
    axial_vector,
    invariant,
    polar_vector,
    quadruped_joints,
    quadruped_legs,
    swap_pair,
)

COMMAND_NAMES = ("vy", "vx", "yaw", "body_height", "frequency", "phase", "offset", "bound",
                 "duration", "footswing", "pitch", "roll", "stance_width", "stance_length",
                 "aux")
"""The 15 observed commands in order (x and y swapped, as the reference's RCSensor)."""
COMMAND_SCALE = np.array([2.0, 2.0, 0.25, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.15, 0.3, 0.3, 1.0,
                          1.0, 1.0], np.float32)

FRAME_SPEC = ObsSpec((
    Term("ball_pos", polar_vector(),
         "ball − base in the body frame, z = 0; updated with p = ball_obs_prob, else stale; "
         "noise ±0.05"),
    lobs.GRAVITY,
    lobs.FORWARD,
    # [vy, vx, yaw, ...]: the pseudo-vector signs (−1, +1, −1) mirror the first three
    Term("command", SignedPerm.concat([axial_vector(), invariant(12)]),
         "[vy·2, vx·2, yaw·0.25, body height·2, frequency, phase, offset, bound, duration, "
         "footswing·0.15, pitch·0.3, roll·0.3, stance width, stance length, aux]"),
    lobs.JOINT_POS,
    Term("joint_vel", quadruped_joints(), "q̇·0.05; noise ±0.075"),
    Term("action", quadruped_joints(), "a_t, the action of this step"),
    Term("last_action", quadruped_joints(), "a_t−1"),
    Term("clock", quadruped_legs(1), "sin 2π φ_i for FL, FR, RL, RR; mirror = gait + 0.5"),
    Term("timing", swap_pair(), "[g', −g'], g' = g for g < 0.5 else 0.5 − g"),
))
EXTRAS_SPEC = ObsSpec((
    Term("base_lin_vel", polar_vector(), "base velocity, body frame"),
    Term("ball_vel", polar_vector(), "ball velocity, world frame"),
))

NOISE_SCALE = lobs.noise_vector(FRAME_SPEC, {"ball_pos": 0.05, "gravity": 0.05,
                                             "forward": 0.05, "joint_pos": 0.01,
                                             "joint_vel": 0.075})
"""Uniform obs noise half-widths per frame entry (ball position, gravity, forward 0.05;
q 0.01; q̇ 0.075)."""


def foot_phases(gait: jax.Array, cfg) -> jax.Array:
    """``[4]`` foot phases in [0, 1) for FL, FR, RL, RR from the gait index ``g``.

    ``[g + phase + offset + bound, g + offset, g + bound, g + phase]``, each remapped so
    that the stance fraction ``duration`` takes half the cycle (identity at 0.5). With
    offset = bound = 0, the mirror ``g → g + 0.5`` swaps FL↔FR and RL↔RR.
    """
    idx = jnp.mod(gait + jnp.array([cfg.gait_phase + cfg.gait_offset + cfg.gait_bound,
                                    cfg.gait_offset, cfg.gait_bound, cfg.gait_phase]), 1.0)
    d = cfg.gait_duration
    return jnp.where(idx < d, idx * (0.5 / d), 0.5 + (idx - d) * (0.5 / (1.0 - d)))


def timing(gait: jax.Array) -> jax.Array:
    """``[g', −g']`` with ``g' = g`` for ``g < 0.5`` else ``0.5 − g``: odd under
    ``g → g + 0.5`` everywhere (the reference's ``g ≤ 0.5`` breaks that at g = 0.5)."""
    g = jnp.where(gait < 0.5, gait, 0.5 - gait)
    return jnp.stack([g, -g])


def desired_contacts(phases: jax.Array, kappa: float) -> jax.Array:
    """``[4]`` smoothed stance indicators C_i = Φ(φ)(1 − Φ(φ − ½)) + Φ(φ − 1)(1 − Φ(φ − 3/2)),
    Φ the normal CDF with std ``kappa`` (stance for φ in [0, ½))."""
    cdf = lambda x: jax.scipy.stats.norm.cdf(x, scale=kappa)
    p = jnp.mod(phases, 1.0)
    return cdf(p) * (1 - cdf(p - 0.5)) + cdf(p - 1) * (1 - cdf(p - 1.5))


def commands(cmd: dict, cfg) -> jax.Array:
    """``[15]`` the commands in `COMMAND_NAMES` order, unscaled."""
    z = jnp.zeros_like(cmd["vx"])
    c = lambda v: z + v
    return jnp.stack([cmd["vy"], cmd["vx"], z, cmd["body_height"], c(cfg.gait_frequency),
                      c(cfg.gait_phase), c(cfg.gait_offset), c(cfg.gait_bound),
                      c(cfg.gait_duration), c(cfg.footswing_height), z, z,
                      cmd["stance_width"], cmd["stance_length"], cmd["aux"]])


def ball_local(quat: jax.Array, base: jax.Array, ball: jax.Array) -> jax.Array:
    """The ball − base vector in the body frame, with z = 0 (the reference's ObjectSensor)."""
    return lg.quat_rotate_inv(quat, ball - base).at[2].set(0.0)


def observe(env, data, info: dict) -> tuple[jax.Array, jax.Array]:
    """Noise-free (frame [78], extras [6]) from qpos/qvel and info (no forward)."""
    cfg = env.config
    frame = FRAME_SPEC.build({
        **lobs.common_frame(env, data),
        "ball_pos": info["ball_obs"],
        "command": commands(info["cmd"], cfg) * jnp.asarray(COMMAND_SCALE),
        "joint_vel": data.qvel[env.ids.dadr] * 0.05,
        "action": info["action"],
        "last_action": info["prev_action"],
        "clock": jnp.sin(2 * jnp.pi * foot_phases(info["gait"], cfg)),
        "timing": timing(info["gait"]),
    }, xp=jnp)
    extras = EXTRAS_SPEC.build({
        "base_lin_vel": lg.quat_rotate_inv(data.qpos[3:7], data.qvel[0:3]),
        "ball_vel": data.qvel[env.ball_dof:env.ball_dof + 3],
    }, xp=jnp)
    return frame, extras
