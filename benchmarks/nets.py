"""EquivariantMLP vs a dense MLP of the same widths: training step cost and exported cost.

Times (jit, warm-up, ``block_until_ready``, median of ``--repeats``) on whatever JAX
backend is present:

- ``fwd+bwd``: value and gradient w.r.t. the parameters of ``mean(f(x)**2)`` for a batch
  of ``--batch`` inputs (default 49,152, the reference PPO minibatch);
- ``fwd``: the forward pass alone; for the equivariant row, of the net *exported* to
  dense weights (`symmrl.nets.export_dense`), i.e. what inference costs.

Net: widths [512, 256, 128], input 141 (3 frames of a stand-turn-like observation:
gravity and forward polar vectors, a (−, +, −) command, q, q̇, last action as quadruped
joints, a swapped clock pair), output 12 quadruped joints.

  python benchmarks/nets.py --batch 49152 --repeats 20
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from symmrl import symmetry as S
from symmrl.nets import MLP, EquivariantMLP, export_dense, param_counts

HIDDEN = (512, 256, 128)


def stand_turn_like_rep() -> S.SignedPerm:
    frame = S.SignedPerm.concat([
        S.polar_vector(),  # gravity in the base frame
        S.polar_vector(),  # forward direction
        S.SignedPerm([0, 1, 2], [-1, 1, -1]),  # command
        S.quadruped_joints(),  # q
        S.quadruped_joints(),  # q̇
        S.quadruped_joints(),  # last action
        S.swap_pair(),  # clock
    ])
    return frame.tile(3)


def timed_interleaved(calls: dict, warmup: int, repeats: int) -> dict[str, tuple[float, float]]:
    """``{name: (compile+first-call s, median ms)}``; one call of each per round, so a
    fluctuating machine load hits every variant alike."""
    first = {}
    for name, (fn, args) in calls.items():
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        first[name] = time.perf_counter() - t0
    for _ in range(warmup):
        for fn, args in calls.values():
            jax.block_until_ready(fn(*args))
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, (fn, args) in calls.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*args))
            times[name].append((time.perf_counter() - t0) * 1e3)
    return {name: (first[name], statistics.median(t)) for name, t in times.items()}


def train_step(module):
    def loss(variables, x):
        return jnp.mean(module.apply(variables, x) ** 2)

    return jax.jit(jax.value_and_grad(loss))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=49_152, help="inputs per call")
    parser.add_argument("--repeats", type=int, default=20, help="timed calls (median taken)")
    parser.add_argument("--warmup", type=int, default=3, help="untimed calls after compiling")
    args = parser.parse_args()

    rep, act = stand_turn_like_rep(), S.quadruped_joints()
    assert rep.size == 141
    dense = MLP(HIDDEN, act.size)
    equi = EquivariantMLP(rep, act, HIDDEN)
    x = jnp.asarray(np.random.default_rng(0).standard_normal((args.batch, 141)), jnp.float32)
    key = jax.random.PRNGKey(0)
    v_dense = jax.jit(dense.init)(key, x[:1])
    v_equi = jax.jit(equi.init)(key, x[:1])
    exported, v_exported = export_dense(equi, v_equi)

    r = timed_interleaved(
        {
            "dense_train": (train_step(dense), (v_dense, x)),
            "equi_train": (train_step(equi), (v_equi, x)),
            "dense_fwd": (jax.jit(dense.apply), (v_dense, x)),
            "exported_fwd": (jax.jit(exported.apply), (v_exported, x)),
            "tied_fwd": (jax.jit(equi.apply), (v_equi, x)),
        },
        args.warmup,
        args.repeats,
    )

    y_e = jax.jit(equi.apply)(v_equi, x[:1024])
    y_x = jax.jit(exported.apply)(v_exported, x[:1024])
    y_m = jax.jit(equi.apply)(v_equi, rep(x[:1024]))
    scale = float(jnp.abs(y_e).max())

    dev = jax.devices()[0]
    print(f"backend {jax.default_backend()} ({dev.device_kind}), batch {args.batch}, "
          f"median of {args.repeats}, widths {list(HIDDEN)}, 141 -> 12")
    free, n_dense = param_counts(equi)
    print(f"params: equivariant {free:,} free / {n_dense:,} dense")
    base_t, base_f = r["dense_train"][1], r["dense_fwd"][1]
    print(f"{'variant':<14}{'fwd+bwd ms':>12}{'ratio':>8}{'fwd ms':>10}{'ratio':>8}  note")
    for name, train, fwd, note in [
        ("dense MLP", "dense_train", "dense_fwd", ""),
        ("equivariant", "equi_train", "exported_fwd", "fwd: exported dense weights"),
    ]:
        t, f = r[train][1], r[fwd][1]
        print(f"{name:<14}{t:>12.2f}{t / base_t:>8.3f}{f:>10.2f}{f / base_f:>8.3f}  {note}")
    f = r["tied_fwd"][1]
    print(f"{'(tied fwd)':<14}{'':>12}{'':>8}{f:>10.2f}{f / base_f:>8.3f}"
          "  equivariant forward with tied weights (gather inside)")
    print(f"compile+first call s: dense train {r['dense_train'][0]:.1f}, "
          f"equivariant train {r['equi_train'][0]:.1f}")
    print(f"checks: |exported - tied| / |f| = {float(jnp.abs(y_x - y_e).max()) / scale:.1e}, "
          f"equivariance error = {float(jnp.abs(y_m - act(y_e)).max()) / scale:.1e}")


if __name__ == "__main__":
    main()
