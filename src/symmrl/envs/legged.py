"""CyberDog2 machinery shared by the stand_turn, slope and door tasks (spec §2).

Owns: quaternion helpers (wxyz, MuJoCo order), the per-substep PD loop with the
reference action delay, contact-force and height queries on MJX data, domain
randomization (sampling and writing the per-env parameters into the model), pushes.
The reward terms and the reward curriculum are in `symmrl.envs.rewards`.

Everything here acts on one unbatched env; `VecEnv` vmaps it. Per-env DR parameters
live in ``info["dr"]`` (kept across auto-resets), motor gain factors in
``info["motor"]`` (resampled every reset).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco.mjx._src import support as mjx_support

from symmrl.envs.robots import cyberdog2 as cd2
from symmrl.envs.wrappers import with_params

DELAY_DEPTH = 7
"""Action buffer length in substeps (lags 0..6)."""
LAG_SWING, LAG_STANCE = 6, 1

# --------------------------------------------------------------------------- math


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


# --------------------------------------------------------------------------- model ids


@dataclasses.dataclass(frozen=True)
class RobotIds:
    """Ids looked up by name once, when the env is built.

    Attributes:
      qadr, dadr: ``[12]`` qpos / qvel addresses of the joints (FL, FR, RL, RR order).
      feet: ``[4]`` foot body ids. trunk: trunk body id. floor: floor geom id.
      links: ``[4, 4]`` body ids of (hip, thigh, calf, foot) × legs.
      tracked: body ids whose contact forces are read (trunk, then per leg thigh, calf,
        foot; `TRACKED_NAMES`).
    """

    qadr: np.ndarray
    dadr: np.ndarray
    feet: np.ndarray
    trunk: int
    floor: int
    links: np.ndarray
    tracked: np.ndarray


TRACKED_NAMES = (cd2.TRUNK_BODY,) + tuple(
    f"{leg}_{k}" for leg in cd2.LEGS for k in ("thigh", "calf", "foot")
)
"""Bodies with contact forces: trunk, FL_thigh, FL_calf, FL_foot, FR_thigh, ... RR_foot."""


def robot_ids(m: mujoco.MjModel, floor_geom: str = "floor") -> RobotIds:
    """Looks up every id the CyberDog2 tasks need, by name."""
    body = lambda n: m.body(n).id
    links = np.array([[body(f"{leg}_{k}") for leg in cd2.LEGS]
                      for k in ("hip", "thigh", "calf", "foot")])
    return RobotIds(
        qadr=cd2.joint_qpos_adr(m), dadr=cd2.joint_dof_adr(m),
        feet=np.array([body(n) for n in cd2.FOOT_NAMES]), trunk=body(cd2.TRUNK_BODY),
        floor=m.geom(floor_geom).id, links=links,
        tracked=np.array([body(n) for n in TRACKED_NAMES]),
    )


def tracked_index(names: Sequence[str]) -> np.ndarray:
    """Rows of `TRACKED_NAMES` for body names like ``"base"``/``"trunk"``, ``"FR_calf"``."""
    alias = {"base": cd2.TRUNK_BODY}
    return np.array([TRACKED_NAMES.index(alias.get(n, n)) for n in names])


# --------------------------------------------------------------------------- contacts


def contact_forces(m: mjx.Model, d: mjx.Data, ids: RobotIds) -> jax.Array:
    """``[len(TRACKED_NAMES), 3]`` world-frame contact force on each tracked body, N.

    Reads MJX-JAX's contact list (``d._impl.contact``: one entry per candidate geom
    pair, static size) and decodes the pyramidal ``efc_force`` of the last solve, i.e.
    the last substep. Isaac's ``net_contact_forces`` is the same sum per body.
    """
    c = d._impl.contact
    if c.geom.shape[0] == 0:
        return jnp.zeros((len(ids.tracked), 3))
    f, idx = mjx_support.contact_force_dim(m, d, 3)
    if len(idx) != c.geom.shape[0]:
        raise ValueError("contact_forces expects condim 3 for every robot-floor contact")
    world = jnp.einsum("ci,cij->cj", f[:, :3], c.frame[idx].reshape(-1, 3, 3))
    bodies = jnp.asarray(m.geom_bodyid)[c.geom[idx]]  # [n, 2]
    # The normal points from geom1 to geom2: force on geom2 is +world, on geom1 −world.
    on = (bodies[:, 1:2] == ids.tracked[None]).astype(world.dtype)
    on = on - (bodies[:, 0:1] == ids.tracked[None]).astype(world.dtype)
    return on.T @ world


def floor_distance(m: mujoco.MjModel, geoms: np.ndarray, xpos: jax.Array,
                   xmat: jax.Array, floor_z: float = 0.0) -> jax.Array:
    """``[len(geoms)]`` signed distance of each geom (sphere, capsule or box) to the
    horizontal floor plane ``z = floor_z``, from the geom poses ``xpos [G, 3]``, ``xmat
    [G, 3, 3]`` (``d.geom_xpos``, ``d.geom_xmat`` of a step). Negative = penetrating, the
    ``dist`` MuJoCo's own plane collision gives the deepest point of the geom."""
    geoms = np.asarray(geoms, int)
    types = m.geom_type[geoms].astype(int)
    kind = mujoco.mjtGeom
    sph, cap, box_ = int(kind.mjGEOM_SPHERE), int(kind.mjGEOM_CAPSULE), int(kind.mjGEOM_BOX)
    bad = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
           for g, t in zip(geoms, types, strict=True) if t not in (sph, cap, box_)]
    if bad:
        raise ValueError(f"floor_distance handles sphere, capsule and box geoms; not {bad}")
    size = jnp.asarray(m.geom_size[geoms])
    z = xpos[geoms, 2] - floor_z
    rz = xmat[geoms, 2, :]  # world z of each local axis
    sphere = z - size[:, 0]
    capsule = z - jnp.abs(rz[:, 2]) * size[:, 1] - size[:, 0]
    box = z - jnp.sum(jnp.abs(rz) * size, axis=-1)
    return jnp.where(jnp.asarray(types == sph), sphere,
                     jnp.where(jnp.asarray(types == cap), capsule, box))


# --------------------------------------------------------------------------- DR


@dataclasses.dataclass(frozen=True)
class DRConfig:
    """Domain-randomization ranges (spec §2); defaults are the reference values."""

    friction: tuple[float, float] = (1.0, 3.0)
    restitution: tuple[float, float] = (0.0, 0.4)
    base_mass: tuple[float, float] = (-0.5, 0.5)
    com_xz: tuple[float, float] = (-0.01, 0.01)
    hip_mass: tuple[float, float] = (0.0, 0.1)
    thigh_mass: tuple[float, float] = (-0.05, 0.05)
    calf_mass: tuple[float, float] = (-0.05, 0.05)
    foot_mass: tuple[float, float] = (-0.01, 0.01)
    joint_damping: tuple[float, float] = (0.02, 0.06)
    joint_friction: tuple[float, float] = (0.03, 0.08)
    kp_factor: tuple[float, float] = (0.8, 1.2)
    kd_factor: tuple[float, float] = (0.8, 1.2)
    floor_friction: float = cd2.FLOOR_FRICTION


_DR_LAYOUT = (("friction", ()), ("restitution", ()), ("base_mass", ()), ("com_x", ()),
              ("com_z", ()), ("hip_mass", ()), ("thigh_mass", ()), ("calf_mass", ()),
              ("foot_mass", ()), ("damping", (12,)), ("frictionloss", (12,)))
_DR_RANGE = {"com_x": "com_xz", "com_z": "com_xz", "damping": "joint_damping",
             "frictionloss": "joint_friction"}


def default_float() -> np.dtype:
    """JAX's default float dtype now (float32; float64 under x64), for strong-typed
    constants: a weak-typed leaf that a step makes strong recompiles the step."""
    return jax.dtypes.canonicalize_dtype(jnp.float64)


def sample_dr(key: jax.Array, cfg: DRConfig, randomize: bool) -> dict[str, jax.Array]:
    """Per-env "at creation" parameters; range midpoints when ``randomize`` is False.

    Returns a dict: friction [], restitution [], base_mass [] (kg offset), com [3] (m,
    y = 0), link_mass [4] (hip, thigh, calf, foot offsets, shared by legs), damping [12],
    frictionloss [12]. One uniform draw for all of them.
    """
    n = sum(int(np.prod(shape)) for _, shape in _DR_LAYOUT)
    u = (jax.random.uniform(key, (n,)) if randomize  # strong dtype, as uniform's (x64 too)
         else jnp.full((n,), 0.5, default_float()))
    out, i = {}, 0
    for name, shape in _DR_LAYOUT:
        k = int(np.prod(shape))
        lo, hi = getattr(cfg, _DR_RANGE.get(name, name))
        out[name] = (lo + (hi - lo) * u[i:i + k]).reshape(shape)
        i += k
    com = jnp.stack([out.pop("com_x"), jnp.zeros_like(out["friction"]), out.pop("com_z")])
    link = jnp.stack([out.pop(k) for k in ("hip_mass", "thigh_mass", "calf_mass", "foot_mass")])
    return {**out, "com": com, "link_mass": link}


MOTOR_UNIFORMS = 24
"""Uniforms `motor_from_uniform` consumes."""


def sample_motor(key: jax.Array, cfg: DRConfig, randomize: bool) -> dict[str, jax.Array]:
    """PD gain factors ``kp_f``, ``kd_f`` ``[12]`` (resampled at every reset)."""
    return motor_from_uniform(jax.random.uniform(key, (MOTOR_UNIFORMS,)), cfg, randomize)


def motor_from_uniform(u: jax.Array, cfg: DRConfig, randomize: bool) -> dict[str, jax.Array]:
    """`sample_motor` from ``u[24]`` ~ U(0, 1) (lets a task draw all its uniforms at once)."""
    if not randomize:
        return {"kp_f": jnp.ones(12, u.dtype), "kd_f": jnp.ones(12, u.dtype)}
    (a, b), (c, d) = cfg.kp_factor, cfg.kd_factor
    return {"kp_f": a + (b - a) * u[:12], "kd_f": c + (d - c) * u[12:24]}


def apply_dr(model: mjx.Model, ids: RobotIds, dr: dict, floor_friction: float) -> mjx.Model:
    """The model of one env: DR parameters written into the randomized fields.

    Friction: MuJoCo takes the higher-priority geom's friction (the floor, priority 1),
    so the floor gets PhysX's average ``(μ_robot + μ_floor)/2``. Link masses: offsets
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
    dof = np.zeros(model.dof_damping.shape[0], bool)
    dof[ids.dadr] = True
    dof_idx = np.zeros(model.dof_damping.shape[0], np.int32)
    dof_idx[ids.dadr] = np.arange(len(ids.dadr))
    return with_params(model, {
        "body_mass": mass,
        "body_inertia": model.body_inertia * ratio[:, None],
        "body_ipos": model.body_ipos + jnp.where(trunk, dr["com"][None], 0.0),
        "geom_friction": jnp.where(floor, cd2.physx_friction(dr["friction"], floor_friction),
                                   model.geom_friction),
        "dof_damping": jnp.where(dof, dr["damping"][dof_idx], model.dof_damping),
        "dof_frictionloss": jnp.where(dof, dr["frictionloss"][dof_idx],
                                      model.dof_frictionloss),
    })


# --------------------------------------------------------------------------- control


def init_delay(q: jax.Array) -> dict[str, jax.Array]:
    """Delay state at reset: the buffer filled with (q − q0)/0.25 and stance lags."""
    a = cd2.action_for_targets(q)
    return {"buf": jnp.tile(a[None], (DELAY_DEPTH, 1)), "lag": jnp.full((12,), LAG_STANCE,
                                                                          jnp.int32)}


def delay_push(delay: dict, action: jax.Array, feet_z: jax.Array,
               terrain_z: jax.Array | float = 0.0) -> tuple[dict, jax.Array]:
    """One substep of the reference delay; returns the new state and the applied action.

    The action enters a 7-deep buffer (newest last). Each leg's lag is 6 substeps if its
    foot centre is above terrain + foot radius (swing), else 1; the lag may grow by at
    most 1 per substep. ``feet_z`` ``[4]``; the joint lag repeats per leg.
    """
    buf = jnp.concatenate([delay["buf"][1:], action[None]], axis=0)
    swing = feet_z > terrain_z + cd2.FOOT_RADIUS
    target = jnp.repeat(jnp.where(swing, LAG_SWING, LAG_STANCE), 3).astype(jnp.int32)
    lag = jnp.minimum(target, delay["lag"] + 1)
    applied = jnp.take_along_axis(buf, (DELAY_DEPTH - 1 - lag)[None], axis=0)[0]
    return {"buf": buf, "lag": lag}, applied


def physics_step(model: mjx.Model, data: mjx.Data, action: jax.Array, delay: dict,
                 motor: dict, feet_z: jax.Array, ids: RobotIds, n_substeps: int):
    """Runs the substeps of one policy step with the delayed PD law.

    The CyberDog2 actuators are MuJoCo ``<position>`` servos (kp 30, kv 3, forcerange
    ±12; `cyberdog2.set_pd_gains` writes Kp·kp_f, Kd·kd_f), so ``ctrl`` is the joint
    *target* ``q0 + 0.25·a_delayed`` and each ``mjx.step`` evaluates
    ``τ = clip(Kp kp_f (target − q) − Kd kd_f q̇, ±12)`` with that substep's q, q̇
    (``actuator_force``); ``implicitfast`` integrates the kv term implicitly.

    Args:
      model: this env's (randomized) model; the gains of ``motor`` are written here.
      data: physics state.
      action: ``[12]`` policy action. delay: `init_delay` state. motor: gain factors.
      feet_z: ``[4]`` foot heights known before the first substep (MJX computes body
        positions at the start of each ``mjx.step``, so they lag the state by one substep).

    Returns:
      (data, delay, feet_z, aux) with aux = {"tau": last substep torques [12],
      "pos_power": Σ_substeps Σ_joints relu(τ·q̇) [], "applied": last applied action}.
    """
    model = cd2.set_pd_gains(model, motor["kp_f"], motor["kd_f"])

    def sub(carry, _):
        d, dl, fz = carry
        dl, applied = delay_push(dl, action, fz)
        qd = d.qvel[ids.dadr]
        d = mjx.step(model, d.replace(ctrl=cd2.joint_targets(applied)))
        tau = d.actuator_force  # the PD law at this substep's (q, q̇), clipped
        fz = d.xpos[ids.feet, 2]
        return (d, dl, fz), (tau, jnp.sum(jax.nn.relu(tau * qd)), applied)

    (data, delay, feet_z), (tau, power, applied) = jax.lax.scan(
        sub, (data, delay, feet_z), None, length=n_substeps)
    return data, delay, feet_z, {"tau": tau[-1], "pos_power": jnp.sum(power),
                                 "applied": applied[-1]}


def push(u: jax.Array, qvel: jax.Array, max_v: float) -> jax.Array:
    """Root-velocity kick: v_xy += U(±max_v) from ``u[2]`` ~ U(0, 1) (PhysX pushes set
    the root velocity)."""
    kick = max_v * (2.0 * u[:2] - 1.0)
    return qvel + jnp.concatenate([kick, jnp.zeros(qvel.shape[0] - 2, qvel.dtype)])

