"""Training throughput of ppo / aug / eqic (or mirror) next to the raw env, in one process.

For each variant: one jitted call of ``--updates`` PPO updates (rollout of T steps over
N envs + 5 epochs x 4 minibatches), timed after compiling; env steps/s = N*T*updates /
seconds. The program is the one ``python -m symmrl.train`` runs with
``--updates-per-call`` equal to ``--updates`` (`parallel.sharded_runner` on a one-device
mesh), and the persistent compile cache is on (``--compile-cache``), so a training run
that follows on the same machine loads these programs instead of compiling them. The
raw env is a jitted ``lax.scan`` of the same VecEnv with random actions, the same number
of steps. Ratios are taken within the run (machines are noisy).

  python benchmarks/train_throughput.py --task stand_turn --num-envs 8192 --updates 10
"""

from __future__ import annotations

import argparse
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from symmrl import compile_cache
from symmrl.cli import parse_overrides
from symmrl.envs import make
from symmrl.ppo import parallel
from symmrl.ppo.config import VARIANTS, PPOConfig
from symmrl.ppo.rollout import rollout
from symmrl.ppo.train import Trainer


def bench_env(env, steps: int, reps: int = 1) -> float:
    """Raw env steps/s: `time_updates` of a jitted scan of ``steps`` random-action steps."""
    n, a = env.num_envs, env.action_size

    @jax.jit
    def run(carry):  # (state, key) -> ((state, next key), no metrics)
        state, key = carry
        key, k = jax.random.split(key)

        def body(s, k):
            return env.step(s, jax.random.uniform(k, (n, a), minval=-1, maxval=1)), ()
        return (jax.lax.scan(body, state, jax.random.split(k, steps))[0], key), ()

    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    return time_updates(run, (state, jax.random.PRNGKey(1)), n * steps, reps)[0]


def time_updates(run, state, steps_per_call: int, reps: int = 1) -> tuple[float, float]:
    """``(env steps/s, compile s)`` of a jitted ``state -> (state, metrics)`` runner.

    The first call compiles and warms up; the next ``reps`` calls are timed (median),
    each until its state and metrics are ready.
    """
    t0 = time.perf_counter()
    state, _ = run(state)
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        state, m = run(state)
        jax.block_until_ready((state, m))
        times.append(time.perf_counter() - t0)
    return steps_per_call / float(np.median(times)), compile_s


def bench_variant(env, cfg: PPOConfig, variant: str, updates: int,
                  reps: int = 1) -> tuple[float, float]:
    trainer = Trainer(env, cfg, variant)
    mesh = parallel.make_mesh(1)
    state = parallel.shard_state(trainer.init_seeds(0, 1), mesh)
    run = parallel.sharded_runner(trainer, updates, mesh, state)
    return time_updates(run, state, cfg.batch_size * updates, reps)


def bench_rollout(env, cfg: PPOConfig, variant: str, updates: int, reps: int = 1) -> float:
    """Steps/s of the variant's rollouts alone (env + actor sampling + critic values, as in
    the update, without GAE or SGD): ``updates`` rollouts of T steps in one jitted scan."""
    trainer = Trainer(env, cfg, variant)
    st = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    policy, value = trainer.policy_fn(st.obs_stats), trainer.value_fn(st.critic_stats)

    @jax.jit
    def run(carry):
        env_state, key = carry

        def body(c, _):
            s, k = c
            k, sub = jax.random.split(k)
            s, tr = rollout(env, policy, value, st.params, s, sub, cfg.num_steps)
            return (s, k), tr.reward.mean()
        return jax.lax.scan(body, (env_state, key), None, length=updates)

    return time_updates(run, (st.env_state, jax.random.PRNGKey(2)), cfg.batch_size * updates,
                        reps)[0]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="stand_turn")
    p.add_argument("--num-envs", type=int, default=8192)
    p.add_argument("--updates", type=int, default=10,
                   help="PPO updates per timed call (train's --updates-per-call, default 10)")
    p.add_argument("--variants", nargs="+", default=["ppo", "aug", "eqic"],
                   choices=list(VARIANTS))
    p.add_argument("--reps", type=int, default=1, help="timed calls per variant (median)")
    p.add_argument("--override", nargs="+", default=[], metavar="KEY=VALUE",
                   help="task config overrides, as train's --env (e.g. solver_contacts=support)")
    p.add_argument("--breakdown", action="store_true",
                   help="also time each variant's rollouts alone: the update's cost split "
                        "into acting (policy + values in the rollout) and learning "
                        "(GAE, normaliser, SGD), in µs per env step")
    p.add_argument("--compile-cache", default=compile_cache.DEFAULT,
                   help="persistent compile cache directory ('' = off), as in train")
    args = p.parse_args()
    cache = compile_cache.enable(args.compile_cache)
    warnings.filterwarnings("ignore", message="Some donated buffers were not usable")
    cfg = PPOConfig(num_envs=args.num_envs)
    try:
        overrides = parse_overrides(args.override)
    except ValueError as e:
        p.error(str(e))
    env = make(args.task, num_envs=args.num_envs, **overrides)
    print(f"backend {jax.default_backend()} {jax.devices()[0].device_kind}; task {args.task}, "
          f"{args.num_envs} envs, T={cfg.num_steps}, {args.updates} updates/call, median of "
          f"{args.reps} timed call(s), matmul precision "
          f"{jax.config.jax_default_matmul_precision or 'default'}; compile cache {cache}"
          + (f"; env overrides {overrides}" if overrides else ""),
          flush=True)
    raw = bench_env(env, cfg.num_steps * args.updates, args.reps)
    print(f"raw env: {raw:,.0f} steps/s", flush=True)
    rows = []
    for v in args.variants:
        sps, comp = bench_variant(env, cfg, v, args.updates, args.reps)
        roll = bench_rollout(env, cfg, v, args.updates, args.reps) if args.breakdown else None
        rows.append((v, sps, comp, roll))
        print(f"{v}: {sps:,.0f} steps/s (compile {comp:.1f} s)"
              + (f"; rollouts alone {roll:,.0f} steps/s" if roll else ""), flush=True)
    base = {r[0]: r[1] for r in rows}.get("ppo", rows[0][1])
    us = lambda fast, slow: 1e6 * (1 / slow - 1 / fast)
    extra = " update µs / env step | acting µs | learning µs |" if args.breakdown else ""
    print("\n| variant | train steps/s | train / raw env | time / ppo time | compile s |" + extra)
    print("|---|---|---|---|---|" + ("---|---|---|" if args.breakdown else ""))
    print(f"| raw env | {raw:,.0f} | 1.00 | | |" + (" | | |" if args.breakdown else ""))
    for v, s, c, roll in rows:
        line = f"| {v} | {s:,.0f} | {s / raw:.2f} | {base / s:.2f} | {c:.1f} |"
        if roll:
            line += f" {us(raw, s):.3f} | {us(raw, roll):.3f} | {us(roll, s):.3f} |"
        print(line)


if __name__ == "__main__":
    jnp.zeros(())  # initialise the backend before printing
    main()
