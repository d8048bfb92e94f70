"""stand_turn observation layout: named terms with their mirror representations, the
obs noise scales, and the noise-free observation itself (SymmLoco's
``cyber2_stand_dance`` config and ``compute_observations``; the mirror as in its
MorphoSymm field types).

Actor frame (47): gravity, forward, command [vy·2, vx·2, ω_cmd·0.25], q − q0, q̇·0, last
action, clock [sin 2π f_RL, sin 2π f_RR]. Critic extras (35): body-frame v ×2, ω ×0.25,
μ, restitution, joint frictions, COM, mass offset (the CyberDog2 tasks' shared terms,
`symmrl.envs.legged.rear_stand.PRIVILEGED_TERMS`), 11 contact flags. The frame's first
terms are the layer's (`symmrl.envs.legged.obs`). Used by `symmrl.envs.stand_turn`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from symmrl.envs import legged as lg
from symmrl.envs.legged import obs as lobs
from symmrl.envs.legged import rear_stand as rs
from symmrl.symmetry import (
    ObsSpec,
    SignedPerm,
    Term,
    axial_vector,
    invariant,
    quadruped_joints,
    swap_pair,
)

# Contact-flag bodies, in the reference's `penalize_contacts_on` order.
CONTACT_BODIES = ("base", "FR_thigh", "FL_thigh", "FR_calf", "FL_calf", "FR_foot", "FL_foot",
                  "RL_calf", "RR_calf", "RL_thigh", "RR_thigh")
TERMINATE_BODIES = CONTACT_BODIES[:7] + ("RL_thigh", "RR_thigh")
ALLOWED_INITIAL = ("FL_foot", "FR_foot", "RL_foot", "RR_foot", "RL_calf", "RR_calf")

FRAME_SPEC = ObsSpec((
    lobs.GRAVITY,
    lobs.FORWARD,
    # stored as [vy, vx, ω] so the pseudo-vector signs (−1, +1, −1) mirror it
    Term("command", axial_vector(), "[vy·2, vx·2, ω_cmd·0.25]"),
    lobs.JOINT_POS,
    Term("joint_vel", quadruped_joints(), "q̇·0 (always zero, as the reference)"),
    Term("last_action", quadruped_joints(), "previous policy action"),
    Term("clock", swap_pair(), "[sin 2π f_RL, sin 2π f_RR]; mirror = phase + 0.5"),
))
EXTRAS_SPEC = ObsSpec((
    *rs.PRIVILEGED_TERMS,
    Term("contacts", SignedPerm.concat([invariant(1)] + [swap_pair()] * 5),
         "|F| > 0.1 N on " + ", ".join(CONTACT_BODIES)),
))

NOISE_SCALE = lobs.noise_vector(FRAME_SPEC, {"gravity": 0.05, "forward": 0.05,
                                             "joint_pos": 0.01})
"""Uniform obs noise half-widths per frame entry (gravity, forward 0.05; q 0.01)."""


def omega_cmd(heading_cmd: jax.Array, h: jax.Array) -> jax.Array:
    """Heading-mode yaw-rate command: clip(0.5·wrap(h_cmd − h), ±π/4)·2."""
    return jnp.clip(0.5 * lg.wrap_angle(heading_cmd - h), -jnp.pi / 4, jnp.pi / 4) * 2


def observe(env: lg.LeggedEnv, data, info: dict) -> tuple[jax.Array, jax.Array]:
    """Noise-free (frame [47], extras [35]) from qpos/qvel and info (no forward)."""
    cmd = info["cmd"]
    w_cmd = omega_cmd(cmd["heading"], lg.heading(data.qpos[3:7]))
    g = info["clock"]
    frame = FRAME_SPEC.build({
        **lobs.common_frame(env, data),
        "command": jnp.stack([cmd["vy"] * 2.0, cmd["vx"] * 2.0, w_cmd * 0.25]),
        "joint_vel": data.qvel[env.ids.dadr] * 0.0,
        "last_action": info["last_action"],
        "clock": jnp.sin(2 * jnp.pi * jnp.stack([g, g + 0.5])),
    }, xp=jnp)
    extras = EXTRAS_SPEC.build({**rs.privileged(data, info["dr"]),
                                "contacts": info["contacts"]}, xp=jnp)
    return frame, extras
