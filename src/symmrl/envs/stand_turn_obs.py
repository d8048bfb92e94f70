"""stand_turn observation layout: named terms with their mirror representations, the
obs noise scales, and the noise-free observation itself (SymmLoco's
``cyber2_stand_dance`` config and ``compute_observations``; the mirror as in its
MorphoSymm field types).

Actor frame (47): gravity, forward, command [vy·2, vx·2, ω_cmd·0.25], q − q0, q̇·0, last
action, clock [sin 2π f_RL, sin 2π f_RR]. Critic extras (35): body-frame v ×2, ω ×0.25,
μ, restitution, joint frictions, COM, mass offset, 11 contact flags. Used by
`symmrl.envs.stand_turn`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs import legged as lg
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

# Contact-flag bodies, in the reference's `penalize_contacts_on` order.
CONTACT_BODIES = ("base", "FR_thigh", "FL_thigh", "FR_calf", "FL_calf", "FR_foot", "FL_foot",
                  "RL_calf", "RR_calf", "RL_thigh", "RR_thigh")
TERMINATE_BODIES = CONTACT_BODIES[:7] + ("RL_thigh", "RR_thigh")
ALLOWED_INITIAL = ("FL_foot", "FR_foot", "RL_foot", "RR_foot", "RL_calf", "RR_calf")

FRAME_SPEC = ObsSpec((
    Term("gravity", polar_vector(), "projected gravity Rᵀ(0, 0, −1); noise ±0.05"),
    Term("forward", polar_vector(), "projected forward Rᵀe_x; noise ±0.05"),
    # stored as [vy, vx, ω] so the pseudo-vector signs (−1, +1, −1) mirror it
    Term("command", axial_vector(), "[vy·2, vx·2, ω_cmd·0.25]"),
    Term("joint_pos", quadruped_joints(), "q − q0, rad; noise ±0.01"),
    Term("joint_vel", quadruped_joints(), "q̇·0 (always zero, as the reference)"),
    Term("last_action", quadruped_joints(), "previous policy action"),
    Term("clock", swap_pair(), "[sin 2π f_RL, sin 2π f_RR]; mirror = phase + 0.5"),
))
EXTRAS_SPEC = ObsSpec((
    Term("base_lin_vel", polar_vector(), "base velocity, body frame, ×2"),
    Term("base_ang_vel", axial_vector(), "base angular velocity, body frame, ×0.25"),
    Term("friction", invariant(1), "robot friction μ − 2"),
    Term("restitution", invariant(1), "(e − 0.2)/0.2 (observed only)"),
    Term("joint_friction", quadruped_legs(3), "(frictionloss − 0.055)/0.025"),
    Term("com", polar_vector(), "base COM offset / (0.01, 1e-5, 0.01)"),
    Term("mass", invariant(1), "base mass offset / 0.5"),
    Term("contacts", SignedPerm.concat([invariant(1)] + [swap_pair()] * 5),
         "|F| > 0.1 N on " + ", ".join(CONTACT_BODIES)),
))

NOISE_SCALE = np.zeros(FRAME_SPEC.size, np.float32)
"""Uniform obs noise half-widths per frame entry (gravity, forward 0.05; q 0.01)."""
for _name, _s in (("gravity", 0.05), ("forward", 0.05), ("joint_pos", 0.01)):
    NOISE_SCALE[FRAME_SPEC.slice(_name)] = _s


def omega_cmd(heading_cmd: jax.Array, h: jax.Array) -> jax.Array:
    """Heading-mode yaw-rate command: clip(0.5·wrap(h_cmd − h), ±π/4)·2."""
    return jnp.clip(0.5 * lg.wrap_angle(heading_cmd - h), -jnp.pi / 4, jnp.pi / 4) * 2


def observe(env: lg.LeggedEnv, data, info: dict) -> tuple[jax.Array, jax.Array]:
    """Noise-free (frame [47], extras [35]) from qpos/qvel and info (no forward)."""
    ids = env.ids
    quat = data.qpos[3:7]
    h = lg.heading(quat)
    cmd = info["cmd"]
    w_cmd = omega_cmd(cmd["heading"], h)
    g = info["clock"]
    frame = FRAME_SPEC.build({
        "gravity": lg.quat_rotate_inv(quat, jnp.array([0.0, 0.0, -1.0])),
        "forward": lg.quat_rotate_inv(quat, jnp.array([1.0, 0.0, 0.0])),
        "command": jnp.stack([cmd["vy"] * 2.0, cmd["vx"] * 2.0, w_cmd * 0.25]),
        "joint_pos": data.qpos[ids.qadr] - jnp.asarray(env.robot.default_pose),
        "joint_vel": data.qvel[ids.dadr] * 0.0,
        "last_action": info["last_action"],
        "clock": jnp.sin(2 * jnp.pi * jnp.stack([g, g + 0.5])),
    }, xp=jnp)
    dr = info["dr"]
    extras = EXTRAS_SPEC.build({
        "base_lin_vel": lg.quat_rotate_inv(quat, data.qvel[0:3]) * 2.0,
        "base_ang_vel": data.qvel[3:6] * 0.25,
        "friction": (dr["friction"] - 2.0)[None],
        "restitution": ((dr["restitution"] - 0.2) / 0.2)[None],
        "joint_friction": (dr["frictionloss"] - 0.055) / 0.025,
        "com": dr["com"] / jnp.array([0.01, 1e-5, 0.01]),
        "mass": (dr["base_mass"] / 0.5)[None],
        "contacts": info["contacts"],
    }, xp=jnp)
    return frame, extras
