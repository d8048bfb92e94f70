"""Do faster physics settings keep the dynamics a policy was trained on? (CPU or GPU)

Run: ``python benchmarks/physics_transfer.py --run RUN_DIR --compare "armature=0.005"
"solver=CG solver_iterations=2"`` (each config is a set of stand_turn overrides; the
first row is the run's own physics). Per config, two measurements:

- **rest**: zero actions from the sit start, ``randomize=False``, ``--rest-envs`` envs
  (different reset draws): the peak joint speed max |q̇| over policy steps 40-100, as
  median and worst env. A solver that does not converge keeps the standing robot
  chattering (one Newton iteration without armature: 6-9 rad/s; docs/deviations.md §25).
- **policy**: the run's final policy, deterministic, in the evaluation setting of
  ``symmrl.eval`` (a π/2 left turn, no noise or pushes), ``--envs`` envs for
  ``--steps`` steps: the upright fraction of all steps and the terminations by cause.
  A policy trained on one physics that falls far more often on another has learned
  dynamics the other does not have.

Prints a markdown table. Compile time is excluded from nothing (it is not timed).
"""

from __future__ import annotations

import argparse
import math

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.cli import parse_overrides
from symmrl.envs import make
from symmrl.ppo.policy_io import SavedPolicy, load
from symmrl.ppo.rollout import rollout


def rest_speeds(kw: dict, envs: int, steps: int = 100, settle: int = 40) -> np.ndarray:
    """Per-env peak max |q̇| over steps settle..steps of zero actions."""
    pure = make("stand_turn", randomize=False, **kw)  # no auto-reset: one episode each
    step = jax.vmap(pure.step)

    def go(key):
        def body(s, _):
            s = step(s, jnp.zeros((envs, pure.action_size)))
            return s, jnp.max(jnp.abs(s.data.qvel[:, 6:]), axis=-1)

        s0 = jax.vmap(pure.reset)(jax.random.split(key, envs))
        _, speed = jax.lax.scan(body, s0, None, length=steps)
        return jnp.max(speed[settle:], axis=0)

    return np.asarray(jax.jit(go)(jax.random.PRNGKey(0)))


def policy_rollout(policy: SavedPolicy, kw: dict, envs: int, steps: int) -> dict[str, float]:
    """Upright fraction and terminations by cause of the run's policy in physics ``kw``.
    (Not eval's rollout: that splits the key, and the tables in docs/ used this one.)"""
    env = make("stand_turn", num_envs=envs, eval_turn=math.pi / 2, **kw)
    act, tree = policy.apply_fn(env.symmetry), policy.seed_params(0)
    no_value = lambda p, c: jnp.zeros(c.shape[:-1])

    def go(key):
        _, tr = rollout(env, act, no_value, tree, env.reset(key), key, steps, deterministic=True)
        term = tr.terminated > 0
        causes = {k: jnp.sum(v * term) for k, v in tr.metrics.items() if k.startswith("term/")}
        return jnp.mean(tr.metrics["eval/upright"]), jnp.sum(term), causes

    upright, n, causes = jax.device_get(jax.jit(go)(jax.random.PRNGKey(0)))
    return {"upright": float(upright), "terminations": int(n),
            **{k[5:]: int(v) for k, v in causes.items()}}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="a stand_turn run directory (policy/)")
    p.add_argument("--compare", nargs="*", default=[],
                   help='configs to compare, each "KEY=VALUE ..." on top of the run\'s physics')
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=150)
    p.add_argument("--rest-envs", type=int, default=16)
    args = p.parse_args(argv)
    policy = load(args.run)
    if policy.task != "stand_turn":
        raise SystemExit(f"--run must be a stand_turn run, got task {policy.task!r}")
    own = policy.env_overrides
    configs = [("run's own", own)] + [(c, {**own, **parse_overrides(c.split())})
                                       for c in args.compare]
    print(f"run {args.run} ({policy.meta['variant']}); policy: {args.envs} envs x {args.steps} steps; "
          f"rest: {args.rest_envs} envs\n")
    print("| physics | rest median rad/s | rest worst rad/s | upright frac | terminations "
          "| contact | joint_limit | stand_air | abrupt |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, kw in configs:
        rest = rest_speeds(kw, args.rest_envs)
        r = policy_rollout(policy, kw, args.envs, args.steps)
        print(f"| {name} | {np.median(rest):.3f} | {rest.max():.3f} | {r['upright']:.3f} | "
              f"{r['terminations']} | {r.get('contact', 0)} | {r.get('joint_limit', 0)} | "
              f"{r.get('stand_air', 0)} | {r.get('abrupt', 0)} |", flush=True)


if __name__ == "__main__":
    main()
