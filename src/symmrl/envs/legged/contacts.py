"""Contacts on MJX data: the force on each tracked body, and geometric floor contacts.

`contact_forces` decodes the solver's contact forces per body (the reference reads
Isaac Gym's ``net_contact_forces``). With ``solver_contacts="support"`` only the
robot's support bodies keep solver contacts; the other collision geoms are taken out
of the solver (`geometric_contacts`) and their floor contacts found geometrically
(`floor_distance` < 0, or `plane_distance` < 0 for further terrain planes such as the
slope's incline), standing for a force of `GEOMETRIC_FORCE`.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco.mjx._src import support as mjx_support

from symmrl.envs.legged.ids import RobotIds

GEOMETRIC_FORCE = 10.0
"""The contact-force norm (N) a geometrically detected contact stands for: above the
0.1 N penalty and 1 N termination thresholds."""


def contact_forces(m: mjx.Model, d: mjx.Data, ids: RobotIds) -> jax.Array:
    """``[len(ids.tracked), 3]`` world-frame contact force on each tracked body, N.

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


def plane_distance(m: mujoco.MjModel, geoms: np.ndarray, xpos: jax.Array, xmat: jax.Array,
                   plane_pos: jax.Array, plane_mat: jax.Array) -> jax.Array:
    """``[len(geoms)]`` signed distance of each geom (sphere, capsule or box) to the
    half-space below a plane geom of any pose (``plane_pos [3]``, ``plane_mat [3, 3]``:
    its ``d.geom_xpos``, ``d.geom_xmat``; the normal is the plane's local z). Negative =
    penetrating. `floor_distance` is the case of the horizontal plane."""
    geoms = np.asarray(geoms, int)
    types = m.geom_type[geoms].astype(int)
    kind = mujoco.mjtGeom
    sph, cap = int(kind.mjGEOM_SPHERE), int(kind.mjGEOM_CAPSULE)
    size = jnp.asarray(m.geom_size[geoms])
    n = plane_mat[:, 2]
    z = (xpos[geoms] - plane_pos) @ n
    rn = jnp.einsum("j,gjk->gk", n, xmat[geoms])  # the normal component of each local axis
    sphere = z - size[:, 0]
    capsule = z - jnp.abs(rn[:, 2]) * size[:, 1] - size[:, 0]
    box = z - jnp.sum(jnp.abs(rn) * size, axis=-1)
    return jnp.where(jnp.asarray(types == sph), sphere,
                     jnp.where(jnp.asarray(types == cap), capsule, box))


def terrain_planes(mj: mujoco.MjModel, ids: RobotIds) -> np.ndarray:
    """The scene's collidable world plane geoms other than the floor (e.g. the slope's
    incline): `LeggedEnv`'s geometric contacts test the union of their half-spaces."""
    plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
    return np.array([g for g in range(mj.ngeom)
                     if mj.geom_bodyid[g] == 0 and mj.geom_type[g] == plane
                     and mj.geom_contype[g] > 0 and g != int(ids.floor)], int)


def geometric_contacts(mj: mujoco.MjModel, ids: RobotIds,
                       support_bodies: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Robot collision geoms outside ``support_bodies`` and their ``ids.tracked`` rows."""
    floor = mj.geom(int(ids.floor))
    if floor.pos[2] != 0 or not np.allclose(floor.quat, [1, 0, 0, 0]):
        raise ValueError("solver_contacts='support' needs a horizontal floor plane at z = 0")
    support = {mj.body(n).id for n in support_bodies}
    geoms = [g for g in range(mj.ngeom)
             if mj.geom_conaffinity[g] > 0 and mj.geom_bodyid[g] > 0
             and mj.geom_bodyid[g] not in support]
    rows = [int(np.flatnonzero(ids.tracked == mj.geom_bodyid[g])[0]) for g in geoms]
    return np.array(geoms), np.array(rows)
