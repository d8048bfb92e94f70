"""door observation layout: named terms with their mirror representations, the obs
noise scales, and the noise-free observation itself (SymmLoco's ``c2_pushdoor_env.py``
``_compute_common_obs`` / ``_compute_privileged_obs`` / ``_get_noise_scale_vec``; the
mirror as in its MorphoSymm field types).

Actor frame (43): gravity, forward, q − q0, last action, phase pair [2p, −2p] (p = φ if
φ ≤ 0.5 else 0.5 − φ), base position − env origin (world), the noisy initial door
corner and normal (frozen at reset, world frame, z = 0), the door side one-hot ([1, 0]
right, [0, 1] left). Critic extras (35): body-frame v ×2, ω ×0.25, μ, restitution, joint
frictions, COM, mass offset (the CyberDog2 tasks' shared terms,
`symmrl.envs.legged.rear_stand.PRIVILEGED_TERMS`), 9 contact flags, the hinge friction
and the hinge angular velocity (both raw). The frame's first terms are the layer's
(`symmrl.envs.legged.obs`). Used by `symmrl.envs.door`.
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
    invariant,
    polar_vector,
    quadruped_joints,
    swap_pair,
)

# Contact-flag bodies, in the reference's `penalize_contacts_on` order (its "head" is
# collapsed into the base, so it is no body of its own and is skipped).
CONTACT_BODIES = ("base", "FR_thigh", "FL_thigh", "FR_calf", "FL_calf", "RL_calf", "RR_calf",
                  "RL_thigh", "RR_thigh")
TERMINATE_BODIES = CONTACT_BODIES
"""`terminate_after_contacts_on`: base (head included), every thigh and calf."""
ALLOWED_INITIAL = ("FL_foot", "FR_foot", "RL_foot", "RR_foot", "RL_calf", "RR_calf")

FRAME_SPEC = ObsSpec((
    lobs.GRAVITY,
    lobs.FORWARD,
    lobs.JOINT_POS,
    Term("last_action", quadruped_joints(), "previous policy action"),
    # the mirror is φ → φ + 0.5, which maps [2p, −2p] to [−2p, 2p]
    Term("phase", swap_pair(), "[2p, −2p], p = φ if φ ≤ 0.5 else 0.5 − φ"),
    Term("base_pos", polar_vector(), "base position − env origin, world, m; noise ±0.05"),
    Term("door_corner", polar_vector(), "initial door corner − origin (z = 0), noisy, frozen"),
    Term("door_normal", polar_vector(), "initial door normal (z = 0), noisy, frozen"),
    Term("side", swap_pair(), "door side one-hot: [1, 0] right, [0, 1] left"),
))
EXTRAS_SPEC = ObsSpec((
    *rs.PRIVILEGED_TERMS,
    Term("contacts", SignedPerm.concat([invariant(1)] + [swap_pair()] * 4),
         "|F| > 0.1 N on " + ", ".join(CONTACT_BODIES)),
    Term("door_friction", invariant(1), "hinge friction, N m (raw)"),
    Term("door_ang_vel", invariant(1), "hinge angular velocity, rad/s (raw)"),
))

NOISE_SCALE = lobs.noise_vector(FRAME_SPEC, {"gravity": 0.05, "forward": 0.05,
                                             "joint_pos": 0.01, "base_pos": 0.05})
"""Uniform obs noise half-widths per frame entry (gravity, forward 0.05; q 0.01; base
position 0.05; none on actions, phase and the door terms, whose noise is drawn at reset)."""


def phase_pair(phi: jax.Array) -> jax.Array:
    """``[2p, −2p]`` with ``p = φ`` for ``φ ≤ 0.5``, else ``0.5 − φ``."""
    p = jnp.where(phi > 0.5, 0.5 - phi, phi)
    return jnp.stack([2.0 * p, -2.0 * p])


def observe(env: lg.LeggedEnv, data, info: dict) -> tuple[jax.Array, jax.Array]:
    """Noise-free (frame [43], extras [35]) from qpos/qvel and info (no forward)."""
    frame = FRAME_SPEC.build({
        **lobs.common_frame(env, data),
        "last_action": info["last_action"],
        "phase": phase_pair(info["phase"]),
        "base_pos": data.qpos[0:3],  # each env's origin is its world origin
        "door_corner": info["door_corner"],
        "door_normal": info["door_normal"],
        "side": info["side"],
    }, xp=jnp)
    extras = EXTRAS_SPEC.build({
        **rs.privileged(data, info["dr"]),
        "contacts": info["contacts"],
        "door_friction": info["door"]["frictionloss"][None],
        "door_ang_vel": data.qvel[env.door.hinge_dadr][None],
    }, xp=jnp)
    return frame, extras
