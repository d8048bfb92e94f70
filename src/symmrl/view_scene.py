"""What `symmrl.view` records and draws: the `Recording`, and the posed geoms of a frame.

A frame is posed on the CPU with MuJoCo's forward kinematics (`Poser`): the recorded
qpos, the mocap bodies' poses (the door's root) and the geom poses of the env's own
model, where a task writes them per env (slope's incline, `LeggedEnv.model`). The drawn
geoms (`drawable`) are those MuJoCo renders with every geom group on (`SCENE_OPTION`;
MuJoCo's default hides group 3, the robots' collision geoms, which are most of them):
the visible (alpha > 0) planes, boxes, spheres, capsules, cylinders and ellipsoids. A
geom's colour is MuJoCo's: its rgba, or its material's (times the mean colour of the
material's texture, e.g. the checkered floor) where the geom keeps the default rgba.
"""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np

__all__ = ["ARROW_COLORS", "SCENE_OPTION", "SHAPES", "Poser", "Recording", "drawable", "geom_colors",
           "geom_poses", "plane_reach", "root_qpos", "scene_option", "undrawn"]

SHAPES = {
    mujoco.mjtGeom.mjGEOM_PLANE: "planes",
    mujoco.mjtGeom.mjGEOM_BOX: "boxes",
    mujoco.mjtGeom.mjGEOM_SPHERE: "spheres",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsules",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinders",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoids",
}
"""Geom type -> the name of its entity in the .rrd (``world/<env|twin>/<name>``)."""
GEOM_GROUPS = 4
"""Geom groups 0..3 are drawn: the scenes' (0), the door's (1), the robots' visual (2)
and collision (3) geoms."""
PLANE_MARGIN = 3.0
"""An infinite plane is drawn this far (m) beyond the farthest recorded base."""
ARROW_COLORS = ((230, 60, 60), (60, 120, 230), (60, 200, 90), (220, 180, 40))
"""RGB of a task's command arrows (.rrd and video), in the order it names them."""
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], np.float32)  # MuJoCo's geom rgba default


def scene_option() -> mujoco.MjvOption:
    """MuJoCo's visualisation options for the video: geom groups 0..3 on, sites off
    (the .rrd draws no sites), so that it shows what the .rrd shows."""
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[:GEOM_GROUPS] = 1
    opt.sitegroup[:] = 0
    return opt


SCENE_OPTION = scene_option()


@dataclasses.dataclass
class Recording:
    """A recorded rollout of E envs (1, or 2 with the twin) over T steps.

    Attributes:
      qpos: ``[T, E, nq]``; reward, done: ``[T, E]``; mirror_error: ``[T]`` (zeros
        without the twin); dt: the policy step, s.
      mocap_pos, mocap_quat: ``[T, E, nmocap, 3 | 4]`` mocap body poses (the door's
        root), or None.
      geom_pos, geom_quat: ``[T, E, ngeom, 3 | 4]`` the geom poses of each env's own
        model (slope's incline differs per env), or None: the model's.
      arrows: ``{name: [T, E, 3]}`` world-frame vectors drawn from the base, the task's
        ``command_arrows(info)`` (dribble's velocity command, stand_turn's heading).
      names: the E envs' names in the drawings (``world/<name>/...`` in the .rrd, the
        plot's legend): ``("env", "twin")``, or the sides of a task with two (door:
        ``("right", "left")``).
    """

    qpos: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    mirror_error: np.ndarray
    dt: float
    mocap_pos: np.ndarray | None = None
    mocap_quat: np.ndarray | None = None
    geom_pos: np.ndarray | None = None
    geom_quat: np.ndarray | None = None
    arrows: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    names: tuple[str, ...] = ("env", "twin")

    def first_episode(self) -> int:
        """Steps recorded before the env's first episode end (at least 1). The end step
        itself is excluded: it already shows the reset, which is not mirrored."""
        ends = np.flatnonzero(self.done[:, 0] > 0)
        return max(int(ends[0]), 1) if len(ends) else len(self.done)


def root_qpos(model: mujoco.MjModel) -> slice | None:
    """qpos slice of the base position (the first joint, if free), else None."""
    if model.njnt and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE:
        a = int(model.jnt_qposadr[0])
        return slice(a, a + 3)
    return None


class Poser:
    """Poses the frames of a recording on a private copy of the model (the recorded
    per-env geom poses are written into it, the caller's model is not changed)."""

    def __init__(self, model: mujoco.MjModel, rec: Recording):
        self.model = copy.copy(model)  # MjModel's copy owns its arrays
        self.data = mujoco.MjData(self.model)
        self.rec = rec

    def __call__(self, t: int, e: int, forward: bool = False) -> mujoco.MjData:
        """The data at step ``t`` of env ``e``: kinematics only, or (``forward``) the full
        `mj_forward` a renderer needs (cameras, lights)."""
        rec, m, d = self.rec, self.model, self.data
        if rec.geom_pos is not None:
            m.geom_pos[:], m.geom_quat[:] = rec.geom_pos[t, e], rec.geom_quat[t, e]
        d.qpos[:] = rec.qpos[t, e]
        if rec.mocap_pos is not None:
            d.mocap_pos[:], d.mocap_quat[:] = rec.mocap_pos[t, e], rec.mocap_quat[t, e]
        (mujoco.mj_forward if forward else mujoco.mj_kinematics)(m, d)
        return d


def geom_poses(model: mujoco.MjModel, qpos: np.ndarray, data: mujoco.MjData | None = None,
               mocap_pos: np.ndarray | None = None,
               mocap_quat: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World positions ``[G, 3]`` and rotation matrices ``[G, 3, 3]`` of every geom at
    ``qpos`` and the mocap poses (MuJoCo forward kinematics on the CPU; ``data``:
    scratch to reuse)."""
    data = mujoco.MjData(model) if data is None else data
    data.qpos[:] = qpos
    if mocap_pos is not None:
        data.mocap_pos[:], data.mocap_quat[:] = mocap_pos, mocap_quat
    mujoco.mj_kinematics(model, data)
    return data.geom_xpos.copy(), data.geom_xmat.reshape(-1, 3, 3).copy()


def _visible(model: mujoco.MjModel) -> np.ndarray:
    return (model.geom_group < GEOM_GROUPS) & (geom_colors(model)[:, 3] > 0)


def drawable(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """``{shape name: geom ids}`` of the visible geoms of each drawn type (`SHAPES`)."""
    vis = _visible(model)
    groups = {name: np.flatnonzero((model.geom_type == gtype) & vis)
              for gtype, name in SHAPES.items()}
    return {name: ids for name, ids in groups.items() if len(ids)}


def undrawn(model: mujoco.MjModel) -> dict[str, int]:
    """``{geom type name: count}`` of visible geoms the .rrd cannot draw (meshes,
    heightfields; the video shows them)."""
    other = _visible(model) & ~np.isin(model.geom_type, list(SHAPES))
    names = [mujoco.mjtGeom(t).name.removeprefix("mjGEOM_").lower()
             for t in model.geom_type[other]]
    return {n: names.count(n) for n in sorted(set(names))}


def _texture_mean(model: mujoco.MjModel, tex: int) -> np.ndarray:
    w, h, c = model.tex_width[tex], model.tex_height[tex], model.tex_nchannel[tex]
    a = model.tex_adr[tex]
    pixels = model.tex_data[a:a + w * h * c].reshape(-1, c)[:, :3]
    return pixels.mean(0) / 255.0


def geom_colors(model: mujoco.MjModel) -> np.ndarray:
    """``[G, 4]`` RGBA in [0, 1] as MuJoCo colours each geom: the geom's rgba unless it
    is the default and the geom has a material; then the material's rgba, its RGB
    times the mean colour of the material's texture, if any."""
    rgba = np.array(model.geom_rgba, np.float64)
    rgb_role = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    for g in np.flatnonzero(model.geom_matid >= 0):
        if not np.allclose(model.geom_rgba[g], _DEFAULT_RGBA):
            continue
        mat = model.geom_matid[g]
        rgba[g] = model.mat_rgba[mat]
        tex = model.mat_texid[mat, rgb_role]
        if tex >= 0:
            rgba[g, :3] *= _texture_mean(model, tex)
    return np.clip(rgba, 0.0, 1.0)


def plane_reach(model: mujoco.MjModel, rec: Recording) -> float:
    """Half-size (m) an infinite plane (size 0) is drawn with: `PLANE_MARGIN` beyond
    the farthest recorded base from the origin (the model's extent without a free base)."""
    root = root_qpos(model)
    far = (float(np.abs(rec.qpos[..., root][..., :2]).max()) if root is not None
           else float(model.stat.extent))
    return far + PLANE_MARGIN
