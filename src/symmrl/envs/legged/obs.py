"""Observation pieces every legged task shares: the terms its actor frame starts from
(projected gravity and forward vector, the joint angles about the default pose), each
with its mirror representation, their values, and a frame's obs-noise vector.

A task's ``<task>_obs.py`` puts these terms into its own `ObsSpec`, in its own order,
beside its own terms, and states its noise per term (`noise_vector`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs.legged.geometry import quat_rotate_inv
from symmrl.symmetry import ObsSpec, Term, polar_vector, quadruped_joints

GRAVITY = Term("gravity", polar_vector(), "projected gravity Rᵀ(0, 0, −1)")
FORWARD = Term("forward", polar_vector(), "projected forward vector Rᵀe_x")
JOINT_POS = Term("joint_pos", quadruped_joints(), "q − q0, rad")


def common_frame(env, data) -> dict[str, jax.Array]:
    """The values of `GRAVITY`, `FORWARD` and `JOINT_POS` from a `LeggedEnv`'s ``data``
    (qpos only; R is the base orientation ``qpos[3:7]``, q0 the robot's default pose)."""
    quat = data.qpos[3:7]
    return {
        "gravity": quat_rotate_inv(quat, jnp.array([0.0, 0.0, -1.0])),
        "forward": quat_rotate_inv(quat, jnp.array([1.0, 0.0, 0.0])),
        "joint_pos": data.qpos[env.ids.qadr] - jnp.asarray(env.robot.default_pose),
    }


def noise_vector(spec: ObsSpec, scales: dict[str, float]) -> np.ndarray:
    """``[spec.size]`` float32: every entry of term ``name`` is ``scales[name]``, the other
    entries 0 (the half-widths of a task's uniform obs noise, `LeggedEnv.obs_noise`)."""
    out = np.zeros(spec.size, np.float32)
    for name, s in scales.items():
        out[spec.slice(name)] = s
    return out
