"""``python -m symmrl.eval --run RUN_DIR``: evaluate a trained policy by its task's protocol.

The task's `symmrl.envs.protocol.EvalProtocol` (from the registry) names the conditions
the policy is evaluated in, each a set of task overrides on top of the run's own and
``--env``; the policy acts deterministically (the mean) in ``make(task, num_envs=N,
**overrides)`` for ``--episodes`` episode lengths per condition and seed. The protocol
reduces each rollout to metrics (averaged over complete episodes), and may compare the
conditions (stand_turn: the symmetry index RSI of left and right turns,
`symmrl.envs.stand_turn_eval`); a task without a protocol gets its mean episode
return. With several seeds each is evaluated and mean ± std reported. The protocol's
settings are flags of this command (``--help`` with ``--run`` lists them). Results are
printed as a table and written to ``RUN_DIR/eval.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from typing import Annotated, Any

import jax
import jax.numpy as jnp
import numpy as np
import tyro

from symmrl import cli, compile_cache
from symmrl.config import merge_overrides


@dataclasses.dataclass(frozen=True)
class EvalCLI:
    """Evaluate the final policy of a training run."""

    run: str
    """Run directory (holds policy/ and config.yaml)."""
    num_envs: int = 256
    """Parallel evaluation envs per condition (the reference uses 2000)."""
    episodes: int = 2
    """Episode lengths of simulation per env; only complete episodes count."""
    env: tuple[str, ...] = ()
    """Task overrides KEY=VALUE (values read as YAML) on top of the run's own, e.g.
    ``--env physics=reference`` evaluates a policy trained with ``physics=fast`` in the
    reference physics."""
    seed: int = 0
    """Evaluation seed."""
    out: str = "eval.json"
    """File name in the run directory."""
    compile_cache: str = compile_cache.DEFAULT
    """JAX persistent compilation cache directory ('' = off)."""

    def __post_init__(self):
        for name in ("num_envs", "episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


def parse_args(argv: list[str] | None = None) -> tuple[EvalCLI, Any]:
    """``(common settings, protocol settings)``; the run's task (``--run``, read first)
    decides which protocol settings are flags."""
    from symmrl.envs import protocol
    from symmrl.envs.protocol import NoSettings
    from symmrl.ppo.policy_io import read_meta

    argv = list(sys.argv[1:] if argv is None else argv)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--run", default=None)
    known, _ = pre.parse_known_args(argv)
    meta = read_meta(known.run) if known.run else None
    settings = protocol(meta["task"]).settings if meta else NoSettings
    args_cls = dataclasses.make_dataclass("EvalArgs", [
        ("common", Annotated[EvalCLI, tyro.conf.OmitArgPrefixes]),
        ("protocol", Annotated[settings, tyro.conf.OmitArgPrefixes],
         dataclasses.field(default_factory=settings)),
    ], frozen=True)
    note = "" if meta else "\n\nWith --run, --help also lists the task's evaluation settings."
    args = tyro.cli(args_cls, args=argv, description=f"{EvalCLI.__doc__}{note}")
    return args.common, args.protocol


def _rollout_fn(env, apply, steps: int):
    from symmrl.ppo.rollout import rollout

    def go(tree, key):
        value = lambda p, c: jnp.zeros(c.shape[:-1])
        k_reset, k_roll = jax.random.split(key)
        s0 = env.reset(k_reset)
        _, tr = rollout(env, apply, value, tree, s0, k_roll, steps, deterministic=True)
        return tr

    return jax.jit(go)


def evaluate(args: EvalCLI, settings: Any = None) -> dict[str, Any]:
    """Runs the evaluation (``settings``: the protocol's, default its defaults); returns
    the JSON-able results."""
    from symmrl.envs import make, protocol
    from symmrl.envs.protocol import Rollout
    from symmrl.ppo.policy_io import load

    policy = load(args.run)
    task, seeds = policy.task, policy.seeds
    proto = protocol(task)
    settings = proto.settings() if settings is None else settings
    overrides = merge_overrides(policy.env_overrides, cli.parse_overrides(args.env))
    results: dict[str, Any] = {
        "task": task, "variant": policy.meta["variant"], "seeds": seeds,
        "settings": {**dataclasses.asdict(args), **dataclasses.asdict(settings)},
        "env": overrides, "per_seed": []}
    per: dict[str, list[dict]] = {}
    for name, cond in proto.conditions(settings, overrides).items():
        env = make(task, num_envs=args.num_envs, **merge_overrides(overrides, cond))
        go = _rollout_fn(env, policy.apply_fn(env.symmetry), args.episodes * env.episode_length)
        dt = float(getattr(env.unwrapped, "dt", 1.0))
        per[name] = []
        for s in range(seeds):
            tr = jax.device_get(go(policy.seed_params(s), jax.random.PRNGKey(args.seed + s)))
            ro = Rollout(tr.metrics, tr.episode_length, np.maximum(tr.terminated, tr.truncated),
                         tr.terminated, tr.episode_return, dt)
            per[name].append(proto.episode_metrics(settings, ro))
    summary = {name: {k: _mean_std([m[k] for m in ms]) for k in ms[0]}
               for name, ms in per.items()}
    if proto.compare is not None:
        for row, values in proto.compare(settings, per).items():
            summary[row] = {k: _mean_std(v) for k, v in values.items()}
    results["summary"] = summary
    results["per_seed"] = per
    return results


def _mean_std(xs: list[float]) -> dict[str, float]:
    a = np.asarray(xs, np.float64)
    return {"mean": float(np.mean(a)), "std": float(np.std(a)), "n": len(xs)}


def format_table(results: dict[str, Any]) -> str:
    """A plain-text table: one row per condition (and comparison), one column per metric."""
    rows = []
    for side, ms in results["summary"].items():
        cells = [f"{k} {v['mean']:.4g}" + (f" ± {v['std']:.2g}" if v["n"] > 1 else "")
                 for k, v in ms.items()]
        rows.append(f"{side:>6} | " + " | ".join(cells))
    head = f"{results['task']} / {results['variant']} ({results['seeds']} seed(s))"
    return "\n".join([head, *rows])


def _evaluate(argv):
    args, settings = parse_args(argv)
    compile_cache.enable(args.compile_cache)
    return args, evaluate(args, settings)


def main(argv: list[str] | None = None) -> int:
    out, code = cli.call(_evaluate, argv)
    if code is not None:
        return code
    args, results = out
    print(format_table(results))
    path = os.path.join(args.run, args.out)
    with open(path, "w") as f:
        json.dump(results, f, indent=2)
    print(f"saved {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
