"""Data-parallel scaling: training steps/s on 1..N devices with the same per-device batch.

For each device count n (powers of two up to all devices): num_envs = n × --envs-per-device,
one jitted call of --updates PPO updates on a mesh of n devices (env batch sharded,
gradients reduced by XLA), timed after compiling. Efficiency = sps(n) / (n · sps(1)).

  python benchmarks/scaling.py --task stand_turn --envs-per-device 8192 --updates 3
  # CPU check with simulated devices:
  XLA_FLAGS=--xla_force_host_platform_device_count=4 JAX_PLATFORMS=cpu \
    python benchmarks/scaling.py --task probe --envs-per-device 64 --updates 2
"""

from __future__ import annotations

import argparse
import warnings

import jax
from train_throughput import time_updates  # benchmarks/ is on sys.path when run as a script

from symmrl.envs import make
from symmrl.ppo import parallel
from symmrl.ppo.config import PPOConfig
from symmrl.ppo.train import Trainer


def bench(task: str, variant: str, n: int, per_device: int, updates: int) -> tuple[float, float]:
    """(train steps/s, compile s) on a mesh of ``n`` devices."""
    cfg = PPOConfig(num_envs=n * per_device)
    trainer = Trainer(make(task, num_envs=cfg.num_envs), cfg, variant)
    mesh = parallel.make_mesh(n)
    state = parallel.shard_state(trainer.init_seeds(0, 1), mesh)
    run = parallel.sharded_runner(trainer, updates, mesh, state)
    return time_updates(run, state, cfg.batch_size * updates)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="stand_turn")
    p.add_argument("--variant", default="eqic")
    p.add_argument("--envs-per-device", type=int, default=8192)
    p.add_argument("--updates", type=int, default=3)
    args = p.parse_args()
    warnings.filterwarnings("ignore", message="Some donated buffers were not usable")
    total = len(jax.devices())
    counts = [n for n in (1, 2, 4, 8, 16, 32) if n <= total]
    print(f"{total} {jax.devices()[0].device_kind} device(s); {args.task}/{args.variant}, "
          f"{args.envs_per_device} envs per device", flush=True)
    rows = []
    for n in counts:
        sps, comp = bench(args.task, args.variant, n, args.envs_per_device, args.updates)
        rows.append((n, sps, comp))
        print(f"{n} device(s): {sps:,.0f} steps/s (compile {comp:.1f} s)", flush=True)
    print("\n| devices | envs | train steps/s | speed-up | efficiency | compile s |")
    print("|---|---|---|---|---|---|")
    for n, sps, comp in rows:
        up = sps / rows[0][1]
        print(f"| {n} | {n * args.envs_per_device} | {sps:,.0f} | {up:.2f} | {up / n:.2f} "
              f"| {comp:.1f} |")


if __name__ == "__main__":
    main()
