"""Training steps/s of symmrl.train's host-call program against the fixed-length scan.

``symmrl.train`` compiles one program that runs a run-time number ``n <= k`` of updates
(`parallel.sharded_loop`: a `lax.fori_loop`, metrics ``[k]``), so host calls can be sized
by wall time without a compile per size. This prints its steps/s at ``n = k`` next to
the fixed-length `lax.scan` of ``k`` updates (`parallel.sharded_runner`) in the same
process, each timed after compiling and one warm-up call (median of ``--reps``).

  python benchmarks/loop_vs_scan.py --task stand_turn --num-envs 8192 --updates 10
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import numpy as np

from symmrl import compile_cache, train
from symmrl.ppo import parallel


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="stand_turn")
    p.add_argument("--variant", default="eqic")
    p.add_argument("--num-envs", type=int, default=8192)
    p.add_argument("--updates", type=int, default=10)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--order", nargs="+", default=["loop", "scan"], choices=["loop", "scan"],
                   help="programs to time, in this order (repeat one to see the noise)")
    p.add_argument("--compile-cache", default=compile_cache.DEFAULT)
    a = p.parse_args()
    compile_cache.enable(a.compile_cache)
    cfg, _ = train.parse_args(["--task", a.task, "--variant", a.variant, "--num-envs",
                               str(a.num_envs), "--total-steps", "1000000000000"])
    _, trainer = train.build(cfg)
    mesh = parallel.make_mesh(1)
    k, batch = a.updates, cfg.ppo.batch_size
    print(f"{a.task} / {a.variant}, {a.num_envs} envs, {k} updates per call, "
          f"{jax.devices()[0].device_kind}")
    for name in a.order:
        state = parallel.shard_state(trainer.init_seeds(13, 1), mesh)
        t0 = time.perf_counter()
        if name == "scan":
            fn = parallel.sharded_runner(trainer, k, mesh, state).lower(state).compile()
            call = fn
        else:
            fn = parallel.sharded_loop(trainer, k, mesh, state).lower(
                state, np.int32(1)).compile()
            call = lambda s, fn=fn: fn(s, np.int32(k))
        compile_s = time.perf_counter() - t0
        state, m = call(state)
        jax.block_until_ready(m)
        times = []
        for _ in range(a.reps):
            t0 = time.perf_counter()
            state, m = call(state)
            jax.block_until_ready(m)
            times.append(time.perf_counter() - t0)
        dt = statistics.median(times)
        print(f"{name:>4}: compile {compile_s:6.1f} s | {k} updates {dt:7.3f} s | "
              f"{k * batch / dt:12,.0f} steps/s")


if __name__ == "__main__":
    main()
