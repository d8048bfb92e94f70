"""The Rerun recording (.rrd) of `symmrl.view`: geoms, command arrows and time series.

Entities, ``<who>`` the recording's names (``env`` and ``twin``; door: ``right`` and
``left``): ``world/<who>/<shape>`` (`symmrl.view_scene.SHAPES`: planes, boxes, spheres,
capsules, cylinders, ellipsoids; the twin shifted by the offset), ``world/<who>/arrows``
(the task's command arrows from the base), ``reward/<who>``, ``done/<who>``,
``trace/<series>/<who>`` (the task's traces, door's hinge angle and base x, if given)
and ``mirror_error``, on the ``step`` and ``time`` timelines. Both scenes are entity
trees of one 3D view, the twin's shifted beside the env's: one camera shows both, and
either tree can be hidden or selected in the viewer. A plane is drawn as a thin solid
box whose top face is the plane.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np

from symmrl.view_scene import (
    ARROW_COLORS,
    Poser,
    Recording,
    drawable,
    geom_colors,
    plane_reach,
    root_qpos,
)

__all__ = ["arrow_archetype", "geom_archetypes", "plane_boxes", "series_path", "write_rrd"]

PLANE_THICKNESS = 0.002
"""m: the thin box a plane is drawn as (below the plane)."""


def _rerun():
    """The rerun module (pip install 'symmrl[viz]')."""
    from symmrl._extras import require

    return require("rerun", "viz")


def _quat_xyzw(mats: np.ndarray) -> np.ndarray:
    out = np.zeros((len(mats), 4))
    for i, m in enumerate(mats):
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, m.reshape(-1))
        out[i] = [q[1], q[2], q[3], q[0]]  # MuJoCo wxyz -> Rerun xyzw
    return out


def plane_boxes(size: np.ndarray, pos: np.ndarray, mats: np.ndarray,
                reach: float) -> tuple[np.ndarray, np.ndarray]:
    """``(half_sizes [P, 3], centres [P, 3])`` of the boxes that draw planes of MuJoCo
    ``size [P, 3]`` at ``pos [P, 3]``, ``mats [P, 3, 3]``: the plane's half-sizes (``reach``
    for an infinite one, size 0), `PLANE_THICKNESS` thick below the plane (its normal is
    the frame's z axis)."""
    half = np.where(size[:, :2] > 0, size[:, :2], reach)
    half = np.concatenate([half, np.full((len(size), 1), PLANE_THICKNESS / 2)], axis=1)
    return half, pos - mats[:, :, 2] * (PLANE_THICKNESS / 2)


def geom_archetypes(model: mujoco.MjModel, groups: dict[str, np.ndarray], pos: np.ndarray,
                    mats: np.ndarray, colors: np.ndarray | None = None, reach: float = 10.0):
    """``{shape name: rerun archetype}`` of the ``groups`` (`view_scene.drawable`) at the
    geom poses ``pos [G, 3]``, ``mats [G, 3, 3]``; ``colors [G, 4]`` in [0, 1] (default:
    `view_scene.geom_colors`); infinite planes drawn ``reach`` m wide each way."""
    rr = _rerun()
    colors = geom_colors(model) if colors is None else colors
    out = {}
    for name, ids in groups.items():
        size, p, r = model.geom_size[ids], pos[ids], mats[ids]
        quats = [rr.Quaternion(xyzw=q) for q in _quat_xyzw(r)]
        rgba = (colors[ids] * 255).round().astype(np.uint8)
        if name == "planes":
            half, centres = plane_boxes(size, p, r, reach)
            arch = rr.Boxes3D(half_sizes=half, centers=centres, quaternions=quats, colors=rgba,
                              fill_mode="solid")
        elif name == "boxes":
            arch = rr.Boxes3D(half_sizes=size, centers=p, quaternions=quats, colors=rgba,
                              fill_mode="solid")
        elif name in ("spheres", "ellipsoids"):
            half = np.repeat(size[:, :1], 3, 1) if name == "spheres" else size
            arch = rr.Ellipsoids3D(half_sizes=half, centers=p, quaternions=quats, colors=rgba,
                                   fill_mode="solid")
        elif name == "capsules":  # Rerun: from the translation along +z; MuJoCo: centred
            start = p - r[:, :, 2] * size[:, 1:2]
            arch = rr.Capsules3D(lengths=2 * size[:, 1], radii=size[:, 0], translations=start,
                                 quaternions=quats, colors=rgba)
        else:
            arch = rr.Cylinders3D(lengths=2 * size[:, 1], radii=size[:, 0], centers=p,
                                  quaternions=quats, colors=rgba, fill_mode="solid")
        out[name] = arch
    return out


def arrow_archetype(origin: np.ndarray, vectors: dict[str, np.ndarray]):
    """Rerun ``Arrows3D`` of the named world-frame ``vectors`` (each ``[3]``) from
    ``origin [3]``, labelled, coloured by `ARROW_COLORS` in order."""
    rr = _rerun()
    names = list(vectors)
    vec = np.stack([np.asarray(vectors[n], np.float64) for n in names])
    colors = [ARROW_COLORS[i % len(ARROW_COLORS)] for i in range(len(names))]
    return rr.Arrows3D(origins=np.broadcast_to(origin, vec.shape), vectors=vec, labels=names,
                       colors=colors, radii=0.01)


def series_path(name: str) -> str:
    """The entity path part of a trace name: ``"hinge angle, rad"`` → ``hinge_angle_rad``."""
    return re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_")


def write_rrd(model: mujoco.MjModel, rec: Recording, path: str,
              twin_offset: np.ndarray | float = 1.0, progress: bool = True,
              traces: dict[str, np.ndarray] | None = None) -> None:
    """Writes the recording to ``path`` (the entities of the module docstring); the twin
    is drawn shifted by ``twin_offset`` (``[3]`` m, or a float: along x); ``traces``
    ``{name: [T, E]}`` (`view_plot.traces`) are logged as time series."""
    from tqdm import tqdm

    rr = _rerun()
    stream = rr.RecordingStream("symmrl_view")
    stream.save(path)
    T, E = rec.reward.shape
    names, traces = list(rec.names[:E]), traces or {}
    offset = (np.array([twin_offset, 0.0, 0.0]) if np.ndim(twin_offset) == 0
              else np.asarray(twin_offset, np.float64))
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    groups, colors, pose = drawable(model), geom_colors(model), Poser(model, rec)
    reach, root = plane_reach(model, rec), root_qpos(model)
    for t in tqdm(range(T), desc="rerun", disable=not progress):
        stream.set_time("step", sequence=t)
        stream.set_time("time", duration=t * rec.dt)
        for e, who in enumerate(names):
            d = pose(t, e)
            shift = offset if e == 1 else np.zeros(3)
            pos, mats = d.geom_xpos + shift, d.geom_xmat.reshape(-1, 3, 3)
            archs = geom_archetypes(pose.model, groups, pos, mats, colors, reach)
            for shape, arch in archs.items():
                stream.log(f"world/{who}/{shape}", arch)
            if rec.arrows and root is not None:
                vectors = {k: v[t, e] for k, v in rec.arrows.items()}
                stream.log(f"world/{who}/arrows",
                           arrow_archetype(rec.qpos[t, e, root] + shift, vectors))
            stream.log(f"reward/{who}", rr.Scalars(float(rec.reward[t, e])))
            stream.log(f"done/{who}", rr.Scalars(float(rec.done[t, e])))
            for name, v in traces.items():
                stream.log(f"trace/{series_path(name)}/{who}", rr.Scalars(float(v[t, e])))
        if E == 2:
            stream.log("mirror_error", rr.Scalars(float(rec.mirror_error[t])))
    stream.flush()
