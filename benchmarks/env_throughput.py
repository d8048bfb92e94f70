"""stand_turn throughput: the full VecEnv vs bare MJX physics of the same model.

For each batch size: a jitted ``lax.scan`` of ``--steps`` policy steps with random
actions through ``make("stand_turn", num_envs=N)`` (all wrappers), and, in the same run,
vmapped bare physics (4 ``mjx.step`` substeps per policy step, constant ctrl, no obs,
reward or reset work). Prints compile times, policy steps/s and the ratio env/bare.

  python benchmarks/env_throughput.py --num-envs 4096 8192 16384 --steps 100
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
from mujoco import mjx

import symmrl.envs as E
from symmrl.envs.robots import cyberdog2 as cd2


def _time(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    jax.block_until_ready(out)
    return time.perf_counter() - t0, out


def bench_env(n: int, steps: int):
    env = E.make("stand_turn", num_envs=n)

    @jax.jit
    def run(state, key):
        def body(s, k):
            return env.step(s, jax.random.uniform(k, (n, 12), minval=-1, maxval=1)), ()
        s, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
        return s

    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    t_compile = time.perf_counter()
    run = run.lower(state, jax.random.PRNGKey(1)).compile()
    t_compile = time.perf_counter() - t_compile
    _, state = _time(run, state, jax.random.PRNGKey(1))  # warm
    dt, _ = _time(run, state, jax.random.PRNGKey(2))
    return t_compile, n * steps / dt, env


def bench_bare(n: int, steps: int, pure):
    model = pure._nominal_model
    d0 = pure.reset(jax.random.PRNGKey(0)).data

    @jax.jit
    def run(d, key):
        def body(d, k):
            ctrl = jax.random.uniform(k, (n, 12), minval=-1, maxval=1)

            def sub(d, _):
                return jax.vmap(mjx.step, in_axes=(None, 0))(model, d.replace(ctrl=ctrl)), ()
            d, _ = jax.lax.scan(sub, d, None, length=cd2.N_SUBSTEPS)
            return d, ()
        d, _ = jax.lax.scan(body, d, jax.random.split(key, steps))
        return d

    d = jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), d0)
    t_compile = time.perf_counter()
    run = run.lower(d, jax.random.PRNGKey(1)).compile()
    t_compile = time.perf_counter() - t_compile
    _, d = _time(run, d, jax.random.PRNGKey(1))
    dt, _ = _time(run, d, jax.random.PRNGKey(2))
    return t_compile, n * steps / dt


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, nargs="+", default=[4096, 8192, 16384])
    p.add_argument("--steps", type=int, default=100, help="policy steps per timed scan")
    args = p.parse_args(argv)
    pure = E.make("stand_turn", randomize=False)
    print(f"device: {jax.devices()[0]}")
    print(f"{'envs':>7} {'env compile s':>14} {'bare compile s':>15} {'env steps/s':>13} "
          f"{'bare steps/s':>13} {'env/bare':>9}")
    for n in args.num_envs:
        ce, se, _ = bench_env(n, args.steps)
        cb, sb = bench_bare(n, args.steps, pure)
        print(f"{n:>7} {ce:>14.1f} {cb:>15.1f} {se:>13.0f} {sb:>13.0f} {se / sb:>9.3f}",
              flush=True)


if __name__ == "__main__":
    main()
