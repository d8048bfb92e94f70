"""The door of the door task: its numbers, placement, frozen corner and normal
observations, per-env DR and the mirror of its pose.

Numbers are SymmLoco's ``door.urdf`` and ``c2_pushdoor_env.py`` (``_reset_root_states_rand``,
``reset_idx``); the model is ``assets/mjcf/cyberdog2/door.xml`` (+ ``scene_door.xml``). The
door's root is a mocap body, so its pose is state (``data.mocap_pos``, ``mocap_quat``),
written at reset. The right door (hinge on the robot's +y side) sits at
``(dx, 0.45 + dy, 1.42)`` rotated −90° about z; the left door at ``(dx, −0.45 + dy, 1.42)``
rotated 180° about (1, 1, 0)/√2, which maps x ↔ y and z → −z. The left door is the
mirror image (y → −y) of the right door with −dy: its rotation is ``M R Z`` (``M =
diag(1, −1, 1)``, ``Z = diag(1, 1, −1)``, which leaves the z-symmetric boxes unchanged), so
the mirror of a door pose is `mirror_pose`. Its hinge axis is world −z, so a hinge
angle θ of one door is the angle θ of the mirrored door (the hinge qpos is invariant).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from symmrl.envs.base import with_params
from symmrl.envs.info_spec import InfoSpec, InfoTerm

PANEL_SIZE = (0.9, 0.05, 2.8)
"""Panel box, m (door.urdf)."""
PANEL_VOLUME = PANEL_SIZE[0] * PANEL_SIZE[1] * PANEL_SIZE[2]
NOMINAL_DENSITY = 225.0
"""The density of the MJCF's panel inertial, kg/m³ (the middle of the DR range)."""
HINGE_POS = (0.025, 0.03, 0.0)
"""Hinge in the root (hinge-side frame) frame, m."""
PANEL_CENTRE = (0.45, -0.025, 0.0)
"""Panel centre in the hinge frame, m."""
FRAME_SPACING = 0.97
"""Latch-side frame at +x in the root frame, m."""
ROOT_Z = 1.42
HINGE_SIDE_Y = 0.45
"""The root's y offset from the robot: +this (right door) or −this (left), m."""
_C = float(np.sqrt(0.5))
QUAT_RIGHT = (_C, 0.0, 0.0, -_C)
"""wxyz: −90° about z (the reference's xyzw (0, 0, −0.7071, 0.7071))."""
QUAT_LEFT = (0.0, _C, _C, 0.0)
"""wxyz: 180° about (1, 1, 0)/√2 (the reference's xyzw (0.7071, 0.7071, 0, 0))."""
CORNER_OFFSET = (0.03, 0.025)
"""The corner observation: root_xy + (0.03, ∓0.025) + 0.05 (−cos θ0, ∓sin θ0), i.e. the
hinge plus 0.05 m along the panel's robot-side normal (upper sign: right door)."""
CORNER_NORMAL_NOISE = 0.02
"""U(±this) on the corner position and on the normal (before renormalising)."""


@dataclasses.dataclass(frozen=True)
class DoorIds:
    """Model ids of the door, looked up by name."""

    hinge_qadr: int
    hinge_dadr: int
    panel: int
    """the panel body"""
    mocap: int
    """door_root's mocap index"""
    pair_geom1: np.ndarray
    """[P] the robot geom of each robot-panel pair (names for errors and tests)"""


def door_ids(m: mujoco.MjModel) -> DoorIds:
    j = m.joint("door_hinge")
    return DoorIds(hinge_qadr=int(m.jnt_qposadr[j.id]), hinge_dadr=int(m.jnt_dofadr[j.id]),
                   panel=m.body("door_panel").id, mocap=int(m.body_mocapid[m.body("door_root").id]),
                   pair_geom1=np.asarray(m.pair_geom1))


def door_info_spec() -> InfoSpec:
    """The per-env door parameters (`sample_door_dr`): scalars the mirror keeps."""
    return InfoSpec((
        InfoTerm("density", None, "panel density, kg/m³"),
        InfoTerm("damping", None, "hinge damping, N m s/rad"),
        InfoTerm("frictionloss", None, "hinge friction, N m"),
    ))


def sample_door_dr(key: jax.Array, cfg, randomize: bool) -> dict[str, jax.Array]:
    """Density, hinge damping and friction ~ U(cfg's ranges); midpoints without DR."""
    u = jax.random.uniform(key, (3,)) if randomize else jnp.full((3,), 0.5)
    out = {}
    for i, (name, rng) in enumerate((("density", cfg.door_density),
                                     ("damping", cfg.door_damping),
                                     ("frictionloss", cfg.door_friction))):
        out[name] = rng[0] + (rng[1] - rng[0]) * u[i]
    return out


def apply_door_dr(model: mjx.Model, ids: DoorIds, door: dict, mu: jax.Array) -> mjx.Model:
    """The door parameters written into ``model``: panel mass and inertia ∝ density,
    hinge damping and frictionloss, and the robot-panel pairs' sliding friction ``mu``
    (PhysX averages the robot's μ with the door's, which the reference sets to the same
    per-env μ)."""
    nbody = model.body_mass.shape[0]
    panel = np.zeros(nbody, bool)
    panel[ids.panel] = True
    ratio = jnp.where(panel, door["density"] / NOMINAL_DENSITY, 1.0)
    ndof = model.dof_damping.shape[0]
    hinge = np.zeros(ndof, bool)
    hinge[ids.hinge_dadr] = True
    slide = np.zeros(model.pair_friction.shape, bool)
    slide[:, :2] = True
    return with_params(model, {
        "body_mass": model.body_mass * ratio,
        "body_inertia": model.body_inertia * ratio[:, None],
        "dof_damping": jnp.where(hinge, door["damping"], model.dof_damping),
        "dof_frictionloss": jnp.where(hinge, door["frictionloss"], model.dof_frictionloss),
        "pair_friction": jnp.where(slide, mu, model.pair_friction),
    })


def placement(left: jax.Array, dx: jax.Array, dy: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The door root's world pose ``(pos [3], quat [4] wxyz)`` for a robot at the origin
    facing +x; ``left`` is 1.0 for a left door, 0.0 for a right one."""
    y = (1.0 - 2.0 * left) * HINGE_SIDE_Y + dy
    pos = jnp.stack([dx, y, jnp.full_like(dx, ROOT_Z)])
    quat = jnp.where(left > 0.5, jnp.asarray(QUAT_LEFT), jnp.asarray(QUAT_RIGHT))
    return pos, quat


def corner_normal(root_xy: jax.Array, left: jax.Array, theta0: jax.Array,
                  u: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The noisy initial door corner and normal ``([3], [3])``, z = 0, frozen at reset.

    ``u[4]`` ~ U(0, 1) gives the U(±0.02) noise of the corner's xy and the normal's xy."""
    s = 2.0 * left - 1.0  # −1 right, +1 left
    c, sn = jnp.cos(theta0), jnp.sin(theta0)
    noise = CORNER_NORMAL_NOISE * (2.0 * u - 1.0)
    corner = (root_xy + jnp.stack([CORNER_OFFSET[0], s * CORNER_OFFSET[1]])
              + 0.05 * jnp.stack([-c, s * sn]) + noise[:2])
    normal = jnp.stack([-c, s * sn]) + noise[2:]
    normal = normal / jnp.linalg.norm(normal)
    z = jnp.zeros((1,), corner.dtype)
    return jnp.concatenate([corner, z]), jnp.concatenate([normal, z])


def mirror_pose(pos: jax.Array, quat: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The mirror image (y → −y) of a door pose: ``p → M p`` and ``R → M R Z``.

    ``M R Z = (M R M)(M Z)``: the quaternion mirror ``(w, x, y, z) → (w, −x, y, −z)``
    followed by a half turn about the door's own x-axis, which gives
    ``(w, x, y, z) → (x, w, −z, −y)``. It maps `QUAT_RIGHT` to `QUAT_LEFT` and back."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return pos * jnp.array([1.0, -1.0, 1.0]), jnp.stack([x, w, -z, -y], axis=-1)
