"""The MP4 video of `symmrl.view` (``--mp4``): MuJoCo's offscreen renderer, panels side
by side.

Each frame holds one panel per env, W x H each (``--video-size``): the env, and right of
it its twin. Each panel's camera tracks its own base, at MuJoCo's default free camera
(the model's ``<visual><global azimuth elevation>`` and 1.5 x its extent away, or
``--camera-distance``); the twin's camera is the mirror image of the env's (azimuth
negated), so for an exactly mirrored rollout the twin's panel is the env's panel flipped
left to right (tested with segmentation images). The same geoms as the .rrd are drawn
(`view_scene.SCENE_OPTION`), and the task's command arrows from the base.

MuJoCo renders offscreen through an OpenGL backend chosen by ``MUJOCO_GL`` when mujoco
is imported. `gl_backend` picks one that works: ``MUJOCO_GL`` if set, else (Linux) EGL
and then OSMesa, each tried in a subprocess (a failed backend cannot be undone in-process,
PyOpenGL keeps its platform); the one found is then activated in this process. Frames go
to ffmpeg through imageio-ffmpeg (the ``video`` extra, which ships an ffmpeg binary),
H.264 in yuv420p at the policy rate (1/dt frames per second).
"""

from __future__ import annotations

import contextlib
import importlib
import itertools
import os
import platform
import subprocess
import sys
import warnings
from collections.abc import Iterable, Iterator

import mujoco
import numpy as np

from symmrl.view_scene import ARROW_COLORS, SCENE_OPTION, Poser, Recording, root_qpos

__all__ = ["BACKENDS", "NoGLBackend", "gl_backend", "render_frames", "write_mp4"]

BACKENDS = ("egl", "osmesa") if platform.system() == "Linux" else ("",)
"""``MUJOCO_GL`` values tried in order when it is unset ('' = MuJoCo's own default, which
is cgl on macOS and wgl on Windows)."""
HOW_TO_GET_ONE = ("EGL (a GPU driver's libEGL, or Mesa's: apt-get install libegl1 "
                  "libegl-mesa0 libgl1-mesa-dri) or OSMesa (apt-get install libosmesa6); "
                  "or set MUJOCO_GL to a backend that works here")
_PROBE = ("import mujoco\n"
          "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"0.1\"/>"
          "</worldbody></mujoco>')\n"
          "d = mujoco.MjData(m)\nmujoco.mj_forward(m, d)\n"
          "r = mujoco.Renderer(m, 16, 16)\nr.update_scene(d)\nr.render()\nr.close()\n")


@contextlib.contextmanager
def _fork_quietly():
    """JAX warns on every fork once it runs threads; a subprocess (fork + exec) is safe."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called")
        yield


class NoGLBackend(RuntimeError):
    """No OpenGL backend for MuJoCo's offscreen renderer works on this machine."""


def _probe(backend: str) -> str | None:
    """None if MuJoCo renders a frame with ``MUJOCO_GL=backend`` (in a subprocess), else
    the last line of its error."""
    env = {**os.environ, "MUJOCO_GL": backend} if backend else dict(os.environ)
    try:
        with _fork_quietly():
            out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                                 text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return "timed out"
    if out.returncode == 0:
        return None
    lines = [ln for ln in out.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit code {out.returncode}"


def _activate(backend: str) -> None:
    """Makes MuJoCo's `Renderer` in this process use ``backend`` (its GL context class is
    read from ``MUJOCO_GL`` when ``mujoco.rendering.classic.gl_context`` is imported)."""
    from mujoco.rendering.classic import gl_context

    if not backend or getattr(gl_context, "_MUJOCO_GL", None) == backend:
        return
    os.environ["MUJOCO_GL"] = backend
    try:
        importlib.reload(gl_context)
    except ImportError as e:  # e.g. PyOpenGL already imported for another platform
        raise NoGLBackend(f"MUJOCO_GL={backend} works in a fresh process but not in this "
                          f"one ({e}); set MUJOCO_GL={backend} before starting it") from e


def gl_backend() -> str:
    """The ``MUJOCO_GL`` backend the video renders with, activated in this process:
    ``MUJOCO_GL`` if set, else the first of `BACKENDS` that renders a frame.

    Raises:
      NoGLBackend: none works; the message names each backend tried with its error, and
        how to get one.
    """
    asked = os.environ.get("MUJOCO_GL", "").strip().lower()
    tried = (asked,) if asked else BACKENDS
    errors = {}
    for backend in tried:
        err = _probe(backend)
        if err is None:
            _activate(backend)
            return backend
        errors[backend] = err
    said = "; ".join(f"MUJOCO_GL={b or '(unset)'}: {e}" for b, e in errors.items())
    raise NoGLBackend(f"--mp4 needs an OpenGL backend for MuJoCo's offscreen renderer and "
                      f"none works here (tried {said}). Install {HOW_TO_GET_ONE}. The .rrd "
                      f"needs none.")


def render_frames(model: mujoco.MjModel, rec: Recording, width: int = 640, height: int = 360,
                  *, shadows: bool = True, distance: float | None = None,
                  segmentation: bool = False) -> Iterator[np.ndarray]:
    """Yields the video's frames, ``[H, E * W, 3]`` uint8 (module docstring).

    Args:
      model: the task's MjModel (not changed: a copy is posed).
      rec: the recording; E = ``rec.qpos.shape[1]`` panels.
      width, height: one panel's size, pixels.
      shadows: MuJoCo's shadows (with software OpenGL, Mesa's llvmpipe, they take about
        4/5 of the render time: 0.10 s against 0.02 s for a 640 x 360 panel on one core).
      distance: the camera's distance from the base, m (None: MuJoCo's default free
        camera's, 1.5 x the model's extent).
      segmentation: yield ``[H, E * W]`` int32 geom ids instead (-1: no geom), from
        MuJoCo's segmentation rendering (used to check the twin's panel).
    """
    pose = Poser(model, rec)
    g = pose.model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    root = root_qpos(model)
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(pose.model, cam)
    if distance is not None:
        cam.distance = distance
    azimuth = float(cam.azimuth)
    T, E = rec.qpos.shape[:2]
    renderer = mujoco.Renderer(pose.model, height, width)
    try:
        if segmentation:
            renderer.enable_segmentation_rendering()
        for t in range(T):
            panels = []
            for e in range(E):
                d = pose(t, e, forward=True)
                if root is not None:
                    cam.lookat[:] = rec.qpos[t, e, root]
                cam.azimuth = azimuth if e == 0 else -azimuth  # the twin: the mirror camera
                renderer.update_scene(d, cam, SCENE_OPTION)
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
                if root is not None:
                    _add_arrows(renderer.scene, rec.qpos[t, e, root],
                                [v[t, e] for v in rec.arrows.values()])
                img = renderer.render()
                if segmentation:
                    img = np.where(img[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, img[..., 0], -1)
                panels.append(np.array(img))
            yield np.concatenate(panels, axis=1)
    finally:
        renderer.close()


ARROW_WIDTH = 0.02
"""m: the shaft width of the command arrows drawn into the video."""


def _add_arrows(scene: mujoco.MjvScene, origin: np.ndarray, vectors: list[np.ndarray]) -> None:
    """Adds the command arrows from ``origin`` to the scene (as the .rrd draws them)."""
    for i, v in enumerate(vectors):
        if scene.ngeom >= scene.maxgeom or not np.any(v):
            continue
        g = scene.geoms[scene.ngeom]
        rgba = np.array([*ARROW_COLORS[i % len(ARROW_COLORS)], 255], np.float32) / 255
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH,
                             np.asarray(origin, np.float64), np.asarray(origin + v, np.float64))
        g.segid = -1  # a decoration, no object: left out of segmentation images (mjv_initGeom
        # leaves segid as it was, which made the Renderer index out of bounds)
        scene.ngeom += 1


def write_mp4(path: str, frames: Iterable[np.ndarray], fps: float) -> int:
    """Writes ``[H, W, 3]`` uint8 ``frames`` (W and H even) to an H.264 MP4 at ``path``;
    returns the number of frames."""
    from symmrl._extras import require

    ffmpeg = require("imageio_ffmpeg", "video")
    it = iter(frames)
    first = next(it)
    h, w = first.shape[:2]
    writer = ffmpeg.write_frames(path, (w, h), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                 pix_fmt_out="yuv420p", macro_block_size=2,
                                 ffmpeg_log_level="error")
    with _fork_quietly():
        writer.send(None)  # start ffmpeg
    n = 0
    try:
        for frame in itertools.chain([first], it):
            writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
            n += 1
    finally:
        writer.close()
    return n
