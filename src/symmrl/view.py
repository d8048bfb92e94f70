"""``python -m symmrl.view``: record a rollout, and its mirror image, for the Rerun viewer.

One env acts (a trained policy's mean with ``--run RUN_DIR``, else zero or random
actions); beside it, a twin starts from ``env.mirror_state`` of the same state and gets
the mirrored actions ρ_a(a) (or, with ``--twin-policy``, the policy's own action on its
observation: then the error also tests the policy's equivariance). Both are drawn from the task's own MJCF geoms (boxes,
spheres, capsules, cylinders; the twin shifted by ``--twin-offset`` metres in x), with
the reward and the mirror error ``max |obs(twin) − ρ obs(env)|`` as time series. For
an exactly symmetric env the twin moves as the mirror image and the error stays at
float32 rounding (about 1e-6) until an episode ends (resets draw fresh keys, so from the
first episode end on the two are no longer mirror images).

  python -m symmrl.view --task stand_turn --steps 250 --out stand_turn.rrd
  python -m symmrl.view --run runs/stand_turn-eqic-s0-... --out eqic.rrd
  rerun stand_turn.rrd          # open the recording

For door the env (side=right, the default) pushes a right door and its twin the mirror
image, a left door: ``--twin-offset 3 --plot door.png`` draws the two apart and plots
the hinge angle and base x of both against time (``--twin-policy``: the policy drives
the left door itself).

Noise and domain randomization are off unless ``--randomize``.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any, Literal

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import tyro

from symmrl import cli, compile_cache


@dataclasses.dataclass(frozen=True)
class ViewCLI:
    """Record a rollout and its mirror-image twin as a Rerun recording (.rrd)."""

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
    twin: bool = True
    """Also roll out the mirror-image twin."""
    twin_offset: float = 1.0
    """x offset (m) of the drawn twin, so the two do not overlap."""
    twin_policy: bool = False
    """With --run: the twin acts with the policy on its own observation instead of
    getting ρ_a(a). The mirror error then also measures the policy's equivariance in
    closed loop: it stays at rounding for eqic and grows for ppo/aug."""
    out: str = "rollout.rrd"
    """Output .rrd file."""
    plot: str | None = None
    """Also write a PNG of the task's traces against time for the env and its twin
    (door: hinge angle and base x; needs the plot extra). The task's ``trace(qpos)``
    names them; without one, the base height."""
    compile_cache: str = compile_cache.DEFAULT
    """JAX persistent compilation cache directory ('' = off)."""

    def __post_init__(self):
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")
        if self.twin_policy and (self.run is None or not self.twin):
            raise ValueError("--twin-policy needs --run (a policy) and the twin")


@dataclasses.dataclass
class Recording:
    """A recorded rollout: ``qpos [T, E, nq]`` (E = 1, or 2 with the twin), ``reward
    [T, E]``, ``done [T, E]`` and ``mirror_error [T]`` (zeros without the twin)."""

    qpos: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    mirror_error: np.ndarray
    dt: float
    mocap_pos: np.ndarray | None = None
    """``[T, E, nmocap, 3]`` mocap body positions (e.g. the door's root), if any"""
    mocap_quat: np.ndarray | None = None

    def first_episode(self) -> int:
        """Steps recorded before the env's first episode end (at least 1). The end step
        itself is excluded: it already shows the reset, which is not mirrored."""
        ends = np.flatnonzero(self.done[:, 0] > 0)
        return max(int(ends[0]), 1) if len(ends) else len(self.done)


def record(args: ViewCLI) -> tuple[Any, Recording]:
    """Runs the rollout (jitted scan); returns ``(pure env, Recording)``."""
    from symmrl.envs import make

    policy = tree = None
    task, overrides = args.task, {}
    if args.run is not None:
        from symmrl.ppo.policy_io import load

        policy = load(args.run)
        task, overrides = policy.task, policy.env_overrides
        tree = policy.seed_params(args.seed_index)
    n = 2 if args.twin else 1
    env = make(task, num_envs=n, randomize=args.randomize, **overrides)
    pure = env.unwrapped
    if not hasattr(pure, "mj_model"):
        raise ValueError(f"task {task!r} has no MuJoCo model to draw (view needs an MJX task)")
    sym = env.symmetry
    if policy is not None:
        act = policy.apply_fn(env.symmetry)
        first = lambda s, k: act(tree, s.obs[:1])[0]
    elif args.actions == "zero":
        first = lambda s, k: jnp.zeros((1, env.action_size))
    else:
        first = lambda s, k: 0.5 * jax.random.normal(k, (1, env.action_size))

    def actions(s, k):  # [n, A]: the env's action and, for the twin, its mirror image
        if args.twin_policy:  # each acts with the policy on its own observation
            return act(tree, s.obs)[0]
        a = first(s, k)
        return jnp.concatenate([a, sym.action(a)]) if args.twin else a

    def go(key):
        k_reset, k_act = jax.random.split(key)
        s = env.reset(k_reset)
        if args.twin:
            m = env.mirror_state(s)
            s = jax.tree.map(lambda x, y: x.at[1].set(y[0]), s, m)

        def step(s, k):
            s = env.step(s, actions(s, k))
            err = (jnp.max(jnp.abs(s.obs[1] - sym.obs(s.obs[0]))) if args.twin
                   else jnp.zeros(()))
            done = jnp.maximum(s.terminated, s.truncated)
            return s, (s.data.qpos, s.reward, done, err, s.data.mocap_pos, s.data.mocap_quat)

        _, out = jax.lax.scan(step, s, jax.random.split(k_act, args.steps))
        return out

    qpos, reward, done, err, mpos, mquat = jax.device_get(
        jax.jit(go)(jax.random.PRNGKey(args.seed)))
    mocap = pure.mj_model.nmocap > 0
    rec = Recording(np.asarray(qpos), np.asarray(reward), np.asarray(done),
                    np.asarray(err), float(getattr(pure, "dt", 0.02)),
                    np.asarray(mpos) if mocap else None, np.asarray(mquat) if mocap else None)
    return pure, rec


_SHAPES = {
    mujoco.mjtGeom.mjGEOM_BOX: "boxes",
    mujoco.mjtGeom.mjGEOM_SPHERE: "spheres",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsules",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinders",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoids",
}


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


def _quat_xyzw(mats: np.ndarray) -> np.ndarray:
    out = np.zeros((len(mats), 4))
    for i, m in enumerate(mats):
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, m.reshape(-1))
        out[i] = [q[1], q[2], q[3], q[0]]  # MuJoCo wxyz -> Rerun xyzw
    return out


def _drawable(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """``{shape name: geom ids}`` of the model's visible geoms of each drawn type."""
    groups = {name: np.flatnonzero((model.geom_type == gtype) & (model.geom_rgba[:, 3] > 0))
              for gtype, name in _SHAPES.items()}
    return {name: ids for name, ids in groups.items() if len(ids)}


def _geom_archetypes(model: mujoco.MjModel, groups: dict[str, np.ndarray], pos: np.ndarray,
                     mats: np.ndarray):
    """``{name: rerun archetype}`` of the ``groups`` (`_drawable`) at the given poses."""
    rr = _rerun()
    out = {}
    for name, ids in groups.items():
        size, p, r = model.geom_size[ids], pos[ids], mats[ids]
        quats = [rr.Quaternion(xyzw=q) for q in _quat_xyzw(r)]
        colors = (np.clip(model.geom_rgba[ids], 0, 1) * 255).astype(np.uint8)
        if name == "boxes":
            arch = rr.Boxes3D(half_sizes=size, centers=p, quaternions=quats, colors=colors,
                              fill_mode="solid")
        elif name in ("spheres", "ellipsoids"):
            half = np.repeat(size[:, :1], 3, 1) if name == "spheres" else size
            arch = rr.Ellipsoids3D(half_sizes=half, centers=p, quaternions=quats, colors=colors,
                                   fill_mode="solid")
        elif name == "capsules":  # Rerun: from the translation along +z; MuJoCo: centred
            start = p - r[:, :, 2] * size[:, 1:2]
            arch = rr.Capsules3D(lengths=2 * size[:, 1], radii=size[:, 0], translations=start,
                                 quaternions=quats, colors=colors)
        else:
            arch = rr.Cylinders3D(lengths=2 * size[:, 1], radii=size[:, 0], centers=p,
                                  quaternions=quats, colors=colors, fill_mode="solid")
        out[name] = arch
    return out


def write_rrd(model: mujoco.MjModel, rec: Recording, path: str, twin_offset: float = 1.0,
              progress: bool = True) -> None:
    """Writes the recording to ``path``: ``world/env/<shape>``, ``world/twin/<shape>``,
    ``reward/<env|twin>`` and ``mirror_error`` on the ``step`` and ``time`` timelines."""
    from tqdm import tqdm

    rr = _rerun()

    stream = rr.RecordingStream("symmrl_view")
    stream.save(path)
    T, E = rec.reward.shape
    names = ["env", "twin"][:E]
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    groups, scratch = _drawable(model), mujoco.MjData(model)
    for t in tqdm(range(T), desc="rerun", disable=not progress):
        stream.set_time("step", sequence=t)
        stream.set_time("time", duration=t * rec.dt)
        for e, who in enumerate(names):
            mocap = ((rec.mocap_pos[t, e], rec.mocap_quat[t, e]) if rec.mocap_pos is not None
                     else (None, None))
            pos, mats = geom_poses(model, rec.qpos[t, e], scratch, *mocap)
            if who == "twin":
                pos = pos + np.array([twin_offset, 0.0, 0.0])
            for shape, arch in _geom_archetypes(model, groups, pos, mats).items():
                stream.log(f"world/{who}/{shape}", arch)
            stream.log(f"reward/{who}", rr.Scalars(float(rec.reward[t, e])))
            stream.log(f"done/{who}", rr.Scalars(float(rec.done[t, e])))
        if E == 2:
            stream.log("mirror_error", rr.Scalars(float(rec.mirror_error[t])))
    stream.flush()


def traces(pure: Any, rec: Recording) -> dict[str, np.ndarray]:
    """``{name: [T, E]}``: the task's ``trace(qpos)`` series, else the base height."""
    if hasattr(pure, "trace"):
        return {k: np.asarray(v) for k, v in pure.trace(rec.qpos).items()}
    return {"base height, m": rec.qpos[..., 2]}


def write_plot(pure: Any, rec: Recording, path: str, labels=("env", "twin")) -> None:
    """A PNG of `traces` against time, one panel per series, env and twin as lines."""
    from symmrl._extras import require

    matplotlib = require("matplotlib", "plot")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = traces(pure, rec)
    t = np.arange(rec.qpos.shape[0]) * rec.dt
    fig, axes = plt.subplots(len(series), 1, figsize=(7, 2.6 * len(series)), sharex=True,
                             squeeze=False)
    for ax, (name, v) in zip(axes[:, 0], series.items()):
        for e in range(v.shape[1]):
            ax.plot(t, v[:, e], label=labels[e], lw=1.5, ls="-" if e == 0 else "--")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0, 0].legend()
    axes[-1, 0].set_xlabel("time, s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _rerun():
    """The rerun module (pip install 'symmrl[viz]')."""
    from symmrl._extras import require

    return require("rerun", "viz")


def _record(argv):
    args = tyro.cli(ViewCLI, args=argv)
    _rerun()  # before the rollout: a missing extra is said at once
    compile_cache.enable(args.compile_cache)
    return (args, *record(args))


def main(argv: list[str] | None = None) -> int:
    try:
        out, code = cli.call(_record, argv)
    except ImportError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if code is not None:
        return code
    args, pure, rec = out
    write_rrd(pure.mj_model, rec, args.out, args.twin_offset)
    if args.plot:
        write_plot(pure, rec, args.plot)
        print(f"wrote {args.plot}")
    upto = rec.first_episode()
    if args.twin:
        print(f"mirror error (max |obs(twin) - rho obs(env)|) over the first episode "
              f"({upto} steps): {float(np.max(rec.mirror_error[:upto])):.2e}")
    print(f"mean reward {float(rec.reward[:, 0].mean()):.4f}; wrote {args.out} "
          f"(open with: rerun {args.out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
