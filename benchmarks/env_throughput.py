"""Task throughput (stand_turn, door, dribble, slope, ...): the full VecEnv vs bare MJX
physics of the same model.

For each batch size, one compile of each of:
  env:  a jitted ``lax.scan`` of ``--steps`` policy steps with random actions through
        ``make(task, num_envs=N)`` (all wrappers, DR, auto-reset, curricula);
  bare: vmapped bare physics of the same (nominal) model, 4 ``mjx.step`` substeps per
        policy step, ctrl = joint targets of random actions; no obs, reward or reset work
        (door: the door placed as at the env's reset, nominal door parameters).
Both start from the same reset state. After one warm-up call each, ``--reps`` timed calls
alternate env and bare (so load changes hit both alike); medians are reported.
Steps/s counts policy steps (env transitions): N × steps / time.

  python benchmarks/env_throughput.py --num-envs 4096 8192 16384 --steps 100
  python benchmarks/env_throughput.py --task dribble --num-envs 3000 4096
  python benchmarks/env_throughput.py --task door --num-envs 8192
  python benchmarks/env_throughput.py --num-envs 8192 --compare solver_iterations=1 \
      solver_contacts=support 'solver_contacts=support solver_iterations=1'
  python benchmarks/env_throughput.py --num-envs 8192 --compare task=slope \
      'task=slope physics=fast'      # the slope's terrain against flat ground

``task=NAME`` in a configuration picks the task (default ``--task``); the slope's bare
physics is its scene with the level-5 incline (both terrain planes in the solver).

``vs base`` is each row's env steps/s over the first configuration's at the same size.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np
from mujoco import mjx

import symmrl.envs as E
from symmrl.cli import parse_overrides


def _compile(fn, *args):
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    return compiled, time.perf_counter() - t0


def bench(n: int, steps: int, reps: int, overrides: dict | None = None,
          task: str = "stand_turn") -> dict:
    env = E.make(task, num_envs=n, **(overrides or {}))
    model = env.unwrapped._nominal_model
    robot = env.unwrapped.robot
    na = robot.num_joints

    def env_run(state, key):
        def body(s, k):
            return env.step(s, jax.random.uniform(k, (n, na), minval=-1, maxval=1)), ()
        return jax.lax.scan(body, state, jax.random.split(key, steps))[0]

    def bare_run(d, key):
        step = jax.vmap(mjx.step, in_axes=(None, 0))

        def body(d, k):
            ctrl = robot.joint_targets(jax.random.uniform(k, (n, na), minval=-1, maxval=1))

            def sub(d, _):
                return step(model, d.replace(ctrl=ctrl)), ()
            return jax.lax.scan(sub, d, None, length=robot.n_substeps)[0], ()
        return jax.lax.scan(body, d, jax.random.split(key, steps))[0]

    key = jax.random.PRNGKey(1)
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    data = state.data
    env_c, env_compile = _compile(env_run, state, key)
    bare_c, bare_compile = _compile(bare_run, data, key)
    state = jax.block_until_ready(env_c(state, key))  # warm-up
    data = jax.block_until_ready(bare_c(data, key))
    t_env, t_bare = [], []
    for r in range(reps):
        k = jax.random.PRNGKey(10 + r)
        t0 = time.perf_counter()
        state = jax.block_until_ready(env_c(state, k))
        t_env.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        data = jax.block_until_ready(bare_c(data, k))
        t_bare.append(time.perf_counter() - t0)
    env_sps = n * steps / float(np.median(t_env))
    bare_sps = n * steps / float(np.median(t_bare))
    return {"envs": n, "env_sps": env_sps, "bare_sps": bare_sps, "ratio": env_sps / bare_sps,
            "env_compile": env_compile, "bare_compile": bare_compile}


def _parse_kv(items, error) -> dict:
    try:
        return parse_overrides(items)
    except ValueError as e:
        error(str(e))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="stand_turn", choices=E.names(),
                   help="the task of the base configuration (default: stand_turn)")
    p.add_argument("--num-envs", type=int, nargs="+", default=[4096, 8192, 16384])
    p.add_argument("--steps", type=int, default=100, help="policy steps per timed scan")
    p.add_argument("--reps", type=int, default=5, help="timed calls of each (median)")
    p.add_argument("--override", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="task config override (env and bare model), e.g. "
                        "solver_contacts=support; repeatable")
    p.add_argument("--compare", nargs="+", default=[], metavar="'KEY=VALUE ...'",
                   help="further configurations to run after the base one in the same "
                        "process, each a space-separated set of overrides on top of "
                        "--override, e.g. 'solver_iterations=1' 'solver_contacts=support'")
    args = p.parse_args(argv)
    base = _parse_kv(args.override, p.error)
    configs = [("base", base)] + [
        (c, {**base, **_parse_kv(c.split(), p.error)}) for c in args.compare]
    print(f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}); "
          f"task {args.task}; {args.steps} policy steps per call, median of {args.reps}"
          + (f"; base overrides {base}" if base else ""))
    width = max(len(name) for name, _ in configs)
    head = (f"{'config':<{width}} | {'envs':>7} | {'env steps/s':>12} | {'bare steps/s':>12} | "
            f"{'env/bare':>8} | {'vs base':>7} | {'env compile s':>13} | {'bare compile s':>14}")
    print(head)
    print("-" * len(head))
    first = {}
    for name, overrides in configs:
        overrides = dict(overrides)
        task = overrides.pop("task", args.task)
        for n in args.num_envs:
            r = bench(n, args.steps, args.reps, overrides, task)
            first.setdefault(n, r["env_sps"])
            print(f"{name:<{width}} | {r['envs']:>7} | {r['env_sps']:>12,.0f} | "
                  f"{r['bare_sps']:>12,.0f} | {r['ratio']:>8.3f} | "
                  f"{r['env_sps'] / first[n]:>7.2f} | {r['env_compile']:>13.1f} | "
                  f"{r['bare_compile']:>14.1f}", flush=True)


if __name__ == "__main__":
    main()
