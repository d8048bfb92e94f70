"""How to model the slope terrain in MJX: bare physics steps/s of four terrains.

Every variant is CyberDog2 (reference physics: Newton, 2 iterations, all robot contacts
in the solver) standing at the sit pose on the level-5 incline (rise/run 0.2) at
x = 4 m, vmapped over ``--num-envs`` envs, ``--steps`` policy steps of 4 ``mjx.step``
substeps with zero-action PD targets:

  flat:   the floor plane only (stand_turn's scene), for reference;
  planes: the floor and an inclined plane (scene_slope.xml, what the task uses);
  box:    the floor and a rotated box whose top face is the incline (5.9 m × 8 m);
  hfield: one 8 × 8 m tile as an MJX height field, 0.1 m cells (81 × 81), the
          reference's resolution.

Prints the candidate contacts, constraint rows, compile time and median steps/s.

  python benchmarks/slope_terrain.py --num-envs 16 --steps 25
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

import symmrl  # noqa: F401  (XLA flag, quiet MJX import)
from symmrl.envs.robots import cyberdog2 as cd2

S = 0.2
X0 = 4.0


def _spec(scene: str) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(cd2.CYBERDOG2.scene_path(scene))


def _terrain_geom(spec, **kw):
    return spec.worldbody.add_geom(contype=1, conaffinity=0, priority=1, condim=3,
                                   friction=[1.2, 0.005, 0.0001], **kw)


def build(variant: str) -> mujoco.MjModel:
    """The MjModel of one terrain variant (see the module docstring)."""
    if variant in ("flat", "planes"):
        return cd2.CYBERDOG2.load_model("flat" if variant == "flat" else "slope")
    spec = _spec("flat")
    th = math.atan(S)
    quat = [math.cos(th / 2), 0.0, -math.sin(th / 2), 0.0]
    if variant == "box":
        half = [0.5 * 5.9 / math.cos(th), 4.0, 0.5]
        mid = np.array([(2.0 + 7.9) / 2, 0.0, S * 5.9 / 2])
        normal = np.array([-math.sin(th), 0.0, math.cos(th)])
        _terrain_geom(spec, name="incline", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                      pos=(mid - half[2] * normal).tolist(), quat=quat)
    elif variant == "hfield":
        n = 81
        x = np.linspace(0.0, 8.0, n)
        h = np.maximum(0.0, S * (x - 2.0))
        top = float(h.max())
        data = np.tile(h / top, (n, 1))  # rows = y, columns = x
        spec.add_hfield(name="tile", nrow=n, ncol=n, size=[4.0, 4.0, top, 0.1],
                        userdata=data.ravel().tolist())
        _terrain_geom(spec, name="incline", type=mujoco.mjtGeom.mjGEOM_HFIELD,
                      hfieldname="tile", pos=[4.0, 0.0, 0.0])
    else:
        raise ValueError(f"unknown variant {variant!r}; choose one of: flat, planes, box, "
                         "hfield")
    return spec.compile()


def bench(variant: str, n: int, steps: int, reps: int) -> dict:
    mj = build(variant)
    m = mjx.put_model(mj)
    d0 = mjx.make_data(m)
    qpos = np.zeros(mj.nq)
    qpos[0], qpos[3] = X0, 1.0
    surface = 0.0 if variant == "flat" else S * (X0 - 2.0)
    qpos[2] = surface + 0.16
    qpos[7:19] = cd2.SIT_ANGLES
    d0 = d0.replace(qpos=jnp.asarray(qpos))
    batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *x.shape)), d0)
    ctrl = jnp.asarray(cd2.CYBERDOG2.joint_targets(jnp.zeros(12)))
    step = jax.vmap(mjx.step, in_axes=(None, 0))

    def run(d):
        def sub(d, _):
            return step(m, d.replace(ctrl=jnp.broadcast_to(ctrl, (n, 12)))), ()
        return jax.lax.scan(sub, d, None, length=steps * cd2.N_SUBSTEPS)[0]

    t0 = time.perf_counter()
    fn = jax.jit(run).lower(batch).compile()
    compile_s = time.perf_counter() - t0
    d = jax.block_until_ready(fn(batch))
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        d = jax.block_until_ready(fn(d))
        times.append(time.perf_counter() - t0)
    one = mjx.forward(m, d0)
    return {"variant": variant, "contacts": int(one._impl.contact.geom.shape[0]),
            "efc": int(one._impl.efc_J.shape[0]), "compile_s": compile_s,
            "sps": n * steps / float(np.median(times)),
            "z": float(jnp.mean(d.qpos[:, 2]) - surface)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=25, help="policy steps per timed call")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--variants", nargs="+", default=["flat", "planes", "box", "hfield"])
    args = p.parse_args(argv)
    print(f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}); "
          f"{args.num_envs} envs, {args.steps} policy steps per call, median of {args.reps}")
    head = (f"{'terrain':<7} | {'contacts':>8} | {'efc rows':>8} | {'compile s':>9} | "
            f"{'steps/s':>9} | {'vs flat':>7} | {'base z above surface':>20}")
    print(head)
    print("-" * len(head))
    first = None
    for v in args.variants:
        r = bench(v, args.num_envs, args.steps, args.reps)
        first = first or r["sps"]
        print(f"{v:<7} | {r['contacts']:>8} | {r['efc']:>8} | {r['compile_s']:>9.1f} | "
              f"{r['sps']:>9,.0f} | {r['sps'] / first:>7.2f} | {r['z']:>20.3f}", flush=True)


if __name__ == "__main__":
    main()
