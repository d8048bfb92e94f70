"""``python -m symmrl.view``: record a rollout and its mirror image; draw it for the Rerun
viewer (.rrd), as an MP4 video and as a PNG of traces and paths.

One env acts (a trained policy's mean with ``--run RUN_DIR``, else zero or random
actions); beside it, a twin starts from ``env.mirror_state`` of the same state and gets
the mirrored actions ρ_a(a) (or, with ``--twin-policy``, the policy's own action on its
observation: then the error also tests the policy's equivariance). The mirror error
``max |obs(twin) − ρ obs(env)|`` is recorded per step. For an exactly symmetric env the
twin moves as the mirror image and the error stays at float32 rounding (about 1e-6)
until an episode ends (resets draw fresh keys, so from the first episode end on the two
are no longer mirror images).

  python -m symmrl.view --task stand_turn --steps 250 --out stand_turn.rrd
  python -m symmrl.view --run runs/stand_turn-eqic-s0-... --out eqic.rrd
  rerun stand_turn.rrd          # open the recording
  python -m symmrl.view --task dribble --mp4 dribble.mp4 --plot dribble.png --out ''

* ``--out`` (.rrd, `symmrl.view_rrd`): every geom MuJoCo renders (`symmrl.view_scene`:
  planes such as the floor and slope's incline, the robots, door, ball), the twin
  shifted by ``--twin-offset`` (along x, or y on slope's terrain, which varies along
  x, and beside door's); the task's command arrows from the base
  (``command_arrows(info)``: dribble's commanded ball velocity, stand_turn's and
  slope's heading); reward, done, the task's traces and the mirror error as time
  series.
* ``--mp4`` (`symmrl.view_video`): MuJoCo's offscreen renderer, the env's and the twin's
  panels side by side, the twin's seen by the mirror-image camera.
* ``--plot`` (`symmrl.view_plot`): the task's ``trace(qpos)`` series against time (door:
  hinge angle and base x) and a top view of the base's and the task's ``paths(qpos)``
  (dribble: the ball), the twin's mirrored back onto the env's.

A task with two mirror-image sides (``mirror_task``: door) rolls its twin out in an
env of the other side's config (`view_rollout.SidePair`): door's right-door env (the
default side) and a left-door env (``side=left``), started from ``mirror_state`` of the
right-door reset, named ``right`` and ``left`` in the drawings, the left scene drawn
2.5 m to the side (−y). With ``--twin-policy`` the policy drives the left door on its
own observation, a real left-door episode (equal to the mirrored right one only for an
equivariant policy):

  python -m symmrl.view --run RUN_DIR --twin-policy --out door.rrd --plot door.png

``--plot`` then draws the hinge angle and base x of both sides against time with the
success rule's thresholds (the task's ``trace_marks``).

Noise and domain randomization are off unless ``--randomize``.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any, Literal

import jax
import numpy as np
import tyro

from symmrl import cli, compile_cache
from symmrl._extras import require
from symmrl.config import merge_overrides
from symmrl.view_plot import paths, traces, write_plot
from symmrl.view_rollout import SidePair, make_actions, recording, rollout, scene_of, start
from symmrl.view_rrd import write_rrd
from symmrl.view_scene import Recording, geom_poses, undrawn

__all__ = ["Recording", "ViewCLI", "geom_poses", "main", "make_envs", "paths", "record",
           "scene_of", "traces", "twin_shift", "write_plot", "write_rrd"]


@dataclasses.dataclass(frozen=True)
class ViewCLI:
    """Record a rollout and its mirror-image twin: a Rerun recording (.rrd), and
    optionally an MP4 video and a PNG."""

    task: str = "stand_turn"
    """Task (ignored with --run: the run's task is used)."""
    run: str | None = None
    """Run directory whose final policy acts (deterministic mean)."""
    actions: Literal["zero", "random"] = "zero"
    """Without --run: zero actions (hold the nominal pose) or 0.5·N(0, 1)."""
    steps: int = 250
    """Policy steps to record."""
    seed: int = 0
    """Reset / action seed."""
    seed_index: int = 0
    """Which seed of a multi-seed run acts."""
    randomize: bool = False
    """Keep observation noise, domain randomization and pushes on."""
    env: tuple[str, ...] = ()
    """Task overrides KEY=VALUE (values read as YAML; on top of the run's own), e.g.
    ``--env eval_level=5`` puts slope's envs on its steepest incline."""
    twin: bool = True
    """Also roll out the mirror-image twin (door: the left-door env beside the right)."""
    twin_offset: float | None = None
    """Offset (m) of the twin drawn in the .rrd, so the two do not overlap (default: the
    task's, door's 2.5 m, else 1 m)."""
    twin_axis: Literal["auto", "x", "y"] = "auto"
    """Axis of --twin-offset; auto: the task's (door: −y, beside the env's door, as the
    robot walks through along x), y on terrain that varies along x (slope, where an x
    offset would lift the twin's incline off the env's), else x."""
    twin_policy: bool = False
    """With --run: the twin acts with the policy on its own observation instead of
    getting ρ_a(a). The mirror error then also measures the policy's equivariance in
    closed loop: it stays at rounding for eqic and grows for ppo/aug. Door: the policy
    drives the left door itself."""
    out: str = "rollout.rrd"
    """Output .rrd file ('' = none, e.g. with --mp4 alone; then rerun is not needed)."""
    mp4: str | None = None
    """Also write an MP4 video here: env and twin side by side (MuJoCo's offscreen
    renderer; needs an OpenGL backend, EGL or OSMesa, and the video extra)."""
    video_size: tuple[int, int] = (640, 360)
    """Width and height of one panel of the video, pixels (even numbers); the video is
    2 W x H with the twin."""
    shadows: bool = True
    """Video: MuJoCo's shadows (--no-shadows renders about 2.7x faster with software
    OpenGL, e.g. Mesa's llvmpipe)."""
    camera_distance: float | None = None
    """Video: the camera's distance from the base, m (default: MuJoCo's free camera, 1.5 x
    the scene's extent: 1.2 m for stand_turn, 1.5 dribble, 3.75 door, 4.5 slope)."""
    plot: str | None = None
    """Also write a PNG: the task's traces against time for the env and its twin
    (door: hinge angle and base x of the right and left sides, with the success
    thresholds; the task's ``trace(qpos)``, else the base height) and a top view of
    the base's and the task's paths (dribble: the ball's), the twin's mirrored back;
    needs the plot extra."""
    compile_cache: str = compile_cache.DEFAULT
    """JAX persistent compilation cache directory ('' = off)."""

    def __post_init__(self):
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")
        if self.twin_policy and (self.run is None or not self.twin):
            raise ValueError("--twin-policy needs --run (a policy) and the twin")
        w, h = self.video_size
        if min(w, h) < 16 or w % 2 or h % 2:
            raise ValueError(f"--video-size must be two even numbers >= 16 (W H), got {w} {h}")
        if self.camera_distance is not None and not self.camera_distance > 0:
            raise ValueError(f"--camera-distance must be > 0, got {self.camera_distance}")
        if self.mp4 is not None and not self.mp4.lower().endswith(".mp4"):
            raise ValueError(f"--mp4 must name a .mp4 file, got {self.mp4!r}")
        if not self.out and not self.mp4 and not self.plot:
            raise ValueError("nothing to write: --out '' needs --mp4 or --plot")


def twin_shift(pure: Any, args: ViewCLI) -> np.ndarray:
    """``[3]`` the offset (m) the twin is drawn with in the .rrd: ``--twin-offset`` m
    (default: the norm of the task's ``view_twin_shift`` if it has one, door's 2.5 m,
    else 1 m) along ``--twin-axis`` (auto: the direction of ``view_twin_shift``, door's
    −y; y on terrain that varies along x, slope's; else x)."""
    hook = getattr(pure, "view_twin_shift", None)
    hook = None if hook is None else np.asarray(hook, np.float64)
    size = args.twin_offset
    if size is None:
        size = float(np.linalg.norm(hook)) if hook is not None else 1.0
    if args.twin_axis == "auto" and hook is not None:
        return hook / np.linalg.norm(hook) * size
    axis = args.twin_axis
    if axis == "auto":
        axis = "y" if getattr(pure, "flat_terrain", True) is False else "x"
    out = np.zeros(3)
    out["xy".index(axis)] = size
    return out


def make_envs(task: str, overrides: dict, args: ViewCLI) -> tuple[Any, tuple[str, str]]:
    """``(env, names)``: a batch of 2 (1 without the twin), or for a task with two
    mirror-image sides (``mirror_task``, door) a `SidePair` of this side's env and the
    other side's; the names of the env and the twin in the drawings."""
    from symmrl.envs import make
    from symmrl.envs.wrappers import wrap

    pure = make(task, randomize=args.randomize, **overrides)
    if not hasattr(pure, "mj_model"):
        raise ValueError(f"task {task!r} has no MuJoCo model to draw (view needs an MJX task)")
    sides = pure.mirror_task() if args.twin and hasattr(pure, "mirror_task") else None
    if sides is None:
        return wrap(pure, 2 if args.twin else 1), ("env", "twin")
    names, other = sides
    twin = make(task, randomize=args.randomize, **merge_overrides(overrides, other))
    return SidePair(wrap(pure, 1), wrap(twin, 1)), names


def record(args: ViewCLI) -> tuple[Any, Recording]:
    """Runs the rollout (`view_rollout.rollout`, a jitted scan); returns ``(pure env,
    Recording)``."""
    policy_fn, task, overrides = None, args.task, {}
    if args.run is not None:
        from symmrl.ppo.policy_io import load

        policy = load(args.run)
        task, overrides = policy.task, policy.env_overrides
        tree = policy.seed_params(args.seed_index)
    overrides = merge_overrides(overrides, cli.parse_overrides(args.env))
    env, names = make_envs(task, overrides, args)
    if args.run is not None:
        act = policy.apply_fn(env.symmetry)
        policy_fn = lambda obs: act(tree, obs)[0]
    actions = make_actions(env.symmetry, env.action_size, policy_fn, args.actions, args.twin,
                           args.twin_policy)

    def go(key):
        k_reset, k_act = jax.random.split(key)
        s = start(env, k_reset, args.twin)
        return rollout(env, s, actions, jax.random.split(k_act, args.steps), args.twin)

    out = jax.jit(go)(jax.random.PRNGKey(args.seed))
    return env.unwrapped, recording(env.unwrapped, out, names)


def _record(argv):
    args = tyro.cli(ViewCLI, args=argv)
    backend = None
    if args.out:
        require("rerun", "viz")  # before the rollout: a missing extra or backend is said at once
    if args.mp4:
        from symmrl import view_video

        require("imageio_ffmpeg", "video")
        backend = view_video.gl_backend()
    compile_cache.enable(args.compile_cache)
    return (args, backend, *record(args))


def _write_mp4(pure, rec: Recording, args: ViewCLI, backend: str) -> None:
    from tqdm import tqdm

    from symmrl import view_video

    w, h = args.video_size
    frames = tqdm(view_video.render_frames(
        pure.mj_model, rec, w, h, shadows=args.shadows, distance=args.camera_distance), total=len(rec.qpos),
                  desc="mp4")
    n = view_video.write_mp4(args.mp4, frames, fps=1.0 / rec.dt)
    print(f"wrote {args.mp4} ({n} frames, {w * rec.qpos.shape[1]}x{h} at {1 / rec.dt:g} "
          f"fps; MUJOCO_GL={backend or '(default)'})")


def main(argv: list[str] | None = None) -> int:
    from symmrl.view_video import NoGLBackend

    try:
        out, code = cli.call(_record, argv)
    except (ImportError, NoGLBackend) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if code is not None:
        return code
    args, backend, pure, rec = out
    if args.out:
        write_rrd(pure.mj_model, rec, args.out, twin_shift(pure, args),
                  traces=traces(pure, rec) if hasattr(pure, "trace") else None)
        if skipped := undrawn(pure.mj_model):
            print(f"not drawn in the .rrd (the video shows them): {skipped}")
    if args.mp4:
        _write_mp4(pure, rec, args, backend)
    if args.plot:
        write_plot(pure, rec, args.plot)
        print(f"wrote {args.plot}")
    upto = rec.first_episode()
    if args.twin:
        print(f"mirror error (max |obs(twin) - rho obs(env)|) over the first episode "
              f"({upto} steps): {float(np.max(rec.mirror_error[:upto])):.2e}")
    wrote = f"; wrote {args.out} (open with: rerun {args.out})" if args.out else ""
    print(f"mean reward {float(rec.reward[:, 0].mean()):.4f}{wrote}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
