"""Domain randomization: per-env parameters (sampled into ``info``) and the model of
one env (written with `with_params`: "vmap over the model").

Per env "at creation" (``info["dr"]``, kept across auto-resets): robot friction,
restitution, trunk mass and COM, link masses, joint damping and friction; at every
reset (``info["motor"]``): the PD gain factors (and the motor strength and offsets,
where the robot's ranges set them). The ranges are a `DRConfig` (the
robot's by default, `Robot.dr`); the scheme is the reference's (SymmLoco, legged_gym's
``_process_rigid_shape_props`` / ``_process_rigid_body_props`` / ``_process_dof_props``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from symmrl.envs.base import with_params
from symmrl.envs.info_spec import InfoSpec, InfoTerm
from symmrl.envs.legged.ids import RobotIds
from symmrl.envs.robots.base import DRConfig, Robot
from symmrl.symmetry import polar_vector

_LINKS = ("hip_mass", "thigh_mass", "calf_mass", "foot_mass")
_DR_RANGE = {"com_x": "com_xz", "com_z": "com_xz", "damping": "joint_damping",
             "frictionloss": "joint_friction"}


def _layout(n_joints: int) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """The order of one env's uniforms: scalars, then the per-joint values."""
    return (("friction", ()), ("restitution", ()), ("base_mass", ()), ("com_x", ()),
            ("com_z", ()), *((k, ()) for k in _LINKS), ("damping", (n_joints,)),
            ("frictionloss", (n_joints,)))


def default_float() -> np.dtype:
    """JAX's default float dtype now (float32; float64 under x64), for strong-typed
    constants: a weak-typed leaf that a step makes strong recompiles the step."""
    return jax.dtypes.canonicalize_dtype(jnp.float64)


def dr_info_spec(robot: Robot) -> InfoSpec:
    """The mirror on `sample_dr`'s dict: per-joint values swap legs; the COM is a point."""
    joints = robot.joint_perm_rep
    return InfoSpec((
        InfoTerm("friction", None, "robot friction μ"),
        InfoTerm("restitution", None, "restitution (observed only)"),
        InfoTerm("base_mass", None, "trunk mass offset, kg"),
        InfoTerm("com", polar_vector(), "[3] trunk COM offset, m (y = 0)"),
        InfoTerm("link_mass", None, "[4] hip, thigh, calf, foot mass offsets, kg"),
        InfoTerm("damping", joints, "[J] joint damping"),
        InfoTerm("frictionloss", joints, "[J] joint friction"),
    ))


def sample_dr(key: jax.Array, cfg: DRConfig, n_joints: int,
              randomize: bool) -> dict[str, jax.Array]:
    """Per-env "at creation" parameters; range midpoints when ``randomize`` is False.

    Returns a dict: friction [], restitution [], base_mass [] (kg offset), com [3] (m,
    y = 0), link_mass [4] (hip, thigh, calf, foot offsets, shared by legs), damping [J],
    frictionloss [J]. One uniform draw for all of them.
    """
    layout = _layout(n_joints)
    n = sum(int(np.prod(shape)) for _, shape in layout)
    u = (jax.random.uniform(key, (n,)) if randomize  # strong dtype, as uniform's (x64 too)
         else jnp.full((n,), 0.5, default_float()))
    out, i = {}, 0
    for name, shape in layout:
        k = int(np.prod(shape))
        lo, hi = getattr(cfg, _DR_RANGE.get(name, name))
        out[name] = (lo + (hi - lo) * u[i:i + k]).reshape(shape)
        i += k
    com = jnp.stack([out.pop("com_x"), jnp.zeros_like(out["friction"]), out.pop("com_z")])
    link = jnp.stack([out.pop(k) for k in _LINKS])
    return {**out, "com": com, "link_mass": link}


def motor_info_spec(robot: Robot, cfg: DRConfig | None = None) -> InfoSpec:
    """The mirror on `motor_from_uniform`'s dict (``cfg``: which optional entries exist)."""
    joints = robot.joint_perm_rep
    terms = [InfoTerm("kp_f", joints, "[J] Kp factors"),
             InfoTerm("kd_f", joints, "[J] Kd factors")]
    if cfg is not None and cfg.motor_strength is not None:
        terms.append(InfoTerm("strength", None, "motor strength (scales Kp and Kd)"))
    if cfg is not None and cfg.motor_offset is not None:
        terms.append(InfoTerm("offset", robot.joint_rep, "[J] motor offsets, added to the "
                              "target (a joint angle: the hips' sign flips)"))
    return InfoSpec(tuple(terms))


def motor_uniforms(cfg: DRConfig, n_joints: int) -> int:
    """How many U(0, 1) draws `motor_from_uniform` consumes."""
    return (2 * n_joints + (cfg.motor_strength is not None)
            + n_joints * (cfg.motor_offset is not None))


def motor_from_uniform(u: jax.Array, cfg: DRConfig, randomize: bool,
                       n_joints: int | None = None) -> dict[str, jax.Array]:
    """Motor factors from ``u[motor_uniforms(cfg, J)]`` ~ U(0, 1); a task draws them with
    its other reset uniforms.

    Returns ``kp_f``, ``kd_f`` ``[J]`` (ones when ``randomize`` is False), and where the
    ranges are set, ``strength`` ``[]`` (1) and ``offset`` ``[J]`` (0). ``n_joints``
    defaults to ``len(u) // 2`` (no strength or offset).
    """
    n = u.shape[0] // 2 if n_joints is None else n_joints
    if not randomize:
        out = {"kp_f": jnp.ones(n, u.dtype), "kd_f": jnp.ones(n, u.dtype)}
    else:
        (a, b), (c, d) = cfg.kp_factor, cfg.kd_factor
        out = {"kp_f": a + (b - a) * u[:n], "kd_f": c + (d - c) * u[n:2 * n]}
    i = 2 * n
    if cfg.motor_strength is not None:
        lo, hi = cfg.motor_strength
        out["strength"] = (lo + (hi - lo) * u[i]) if randomize else jnp.ones((), u.dtype)
        i += 1
    if cfg.motor_offset is not None:
        lo, hi = cfg.motor_offset
        out["offset"] = (lo + (hi - lo) * u[i:i + n]) if randomize else jnp.zeros(n, u.dtype)
    return out


def physx_friction(mu_robot, mu_floor):
    """PhysX's default combine mode (average) of two friction coefficients.

    MuJoCo uses the higher-priority geom's friction; the floor has priority 1, so a task
    reproduces PhysX by writing this value into the floor's ``geom_friction[:, 0]``.
    """
    return 0.5 * (mu_robot + mu_floor)


def apply_dr(model: mjx.Model, ids: RobotIds, dr: dict, floor_friction: float,
             terrain_geoms=()) -> mjx.Model:
    """The model of one env: DR parameters written into the randomized fields.

    Friction: MuJoCo takes the higher-priority geom's friction (the floor, priority 1),
    so the floor (and each of ``terrain_geoms``, further ground geoms of priority 1 such
    as the slope's incline) gets PhysX's average ``(μ_robot + μ_floor)/2``. Link masses: offsets
    added, inertia scaled by the mass ratio. Restitution has no MuJoCo counterpart and
    only enters the critic observation (docs/deviations.md). Written with static masks
    and index maps (elementwise ops that fuse) rather than scatters.
    """
    nbody = model.body_mass.shape[0]
    # body → which offset it gets: 0 none, 1 base, 2..5 hip, thigh, calf, foot
    which = np.zeros(nbody, np.int32)
    which[ids.trunk] = 1
    for k in range(4):
        which[ids.links[k]] = 2 + k
    offsets = jnp.concatenate([jnp.zeros(1, dr["link_mass"].dtype), dr["base_mass"][None],
                               dr["link_mass"]])
    mass0 = model.body_mass
    mass = mass0 + offsets[which]
    ratio = jnp.where(jnp.asarray(which > 0), mass / jnp.where(mass0 > 0, mass0, 1.0), 1.0)
    trunk = np.zeros((nbody, 1), bool)
    trunk[ids.trunk] = True
    floor = np.zeros(model.geom_friction.shape, bool)
    floor[ids.floor, 0] = True
    floor[np.asarray(terrain_geoms, int), 0] = True
    dof = np.zeros(model.dof_damping.shape[0], bool)
    dof[ids.dadr] = True
    dof_idx = np.zeros(model.dof_damping.shape[0], np.int32)
    dof_idx[ids.dadr] = np.arange(len(ids.dadr))
    return with_params(model, {
        "body_mass": mass,
        "body_inertia": model.body_inertia * ratio[:, None],
        "body_ipos": model.body_ipos + jnp.where(trunk, dr["com"][None], 0.0),
        "geom_friction": jnp.where(floor, physx_friction(dr["friction"], floor_friction),
                                   model.geom_friction),
        "dof_damping": jnp.where(dof, dr["damping"][dof_idx], model.dof_damping),
        "dof_frictionloss": jnp.where(dof, dr["frictionloss"][dof_idx],
                                      model.dof_frictionloss),
    })
