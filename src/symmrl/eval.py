"""``python -m symmrl.eval --run RUN_DIR``: evaluate a trained policy with the paper's protocol.

The task's `symmrl.evaluation.EvalProtocol` (from `symmrl.envs.registry.protocol`) names
its conditions (for stand_turn: left and right π/2 turns, the right at the mirrored gait
phase; see `symmrl.envs.stand_turn_eval`), the per-step metrics to sum per episode and how
to reduce them; mirror-image condition pairs also get their symmetry index RSI =
2|X_b − X_a| / (X_a + X_b). Tasks without a protocol get the mean deterministic return.

The whole evaluation of one condition and seed is one jitted program
(`symmrl.evaluation.collect`): the policy's mean action, every env running until it has
finished ``discard + episodes`` episodes, per-episode sums kept on the device. The
defaults follow the device: on a GPU the paper's protocol, 2000 envs × 10 episodes per
condition with each env's first episode discarded (as the reference's ``test.py``); on a
CPU 64 envs × 1 episode, none discarded, with a line that says so. Results are printed as
a table and written to ``RUN_DIR/eval.json`` (NaN as ``null``, with the reason in
``notes``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from typing import Any

import jax
import tyro
import yaml

from symmrl import compile_cache
from symmrl.evaluation import rsi  # noqa: F401  (re-exported: symmrl.eval.rsi)
from symmrl.ppo.checkpoint import restore_portable

PAPER = {"num_envs": 2000, "episodes": 10, "discard": 1}
"""The paper's protocol (reference ``test.py``): envs, counted episodes, discarded first."""
CPU = {"num_envs": 64, "episodes": 1, "discard": 0}
"""The CPU defaults: a smaller protocol that finishes in minutes."""


@dataclasses.dataclass(frozen=True)
class EvalCLI:
    """Evaluate the final policy of a training run."""

    run: str
    """Run directory (holds policy/ and config.yaml)."""
    num_envs: int | None = None
    """Parallel evaluation envs per condition (default: 2000, the paper's, on a GPU; 64 on
    a CPU)."""
    episodes: int | None = None
    """Counted episodes per env (default: 10 on a GPU, as the paper; 1 on a CPU)."""
    discard: int | None = None
    """Leading episodes per env not counted (default: 1 on a GPU, as the reference's
    test.py; 0 on a CPU)."""
    settle_s: float | None = None
    """Settled metrics (stand_turn's heading_error) count steps at t >= settle_s seconds
    of each episode (default: the task protocol's, 5 s for stand_turn; 0: all steps)."""
    turn: float = math.pi / 2
    """Tasks with mirrored turn conditions (stand_turn): left = +turn, right = -turn, rad."""
    mirrored_start: bool = True
    """stand_turn: start the right turns at gait phase 0.5, the mirror image of the left
    turns' 0, so the two sides' start distributions are mirror images and RSI measures the
    policy (False: both at the reference's phase 0, which is not a mirror pair)."""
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
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"{name} must be >= 1, got {v}")
        if self.discard is not None and self.discard < 0:
            raise ValueError(f"discard must be >= 0, got {self.discard}")
        if self.settle_s is not None and self.settle_s < 0:
            raise ValueError(f"settle_s must be >= 0, got {self.settle_s}")


def protocol_size(args: EvalCLI, platform: str | None = None) -> tuple[dict[str, int], str]:
    """``({num_envs, episodes, discard}, note)``: the flags, else the device's defaults."""
    platform = platform or jax.default_backend()
    base = CPU if platform == "cpu" else PAPER
    size = {k: base[k] if getattr(args, k) is None else getattr(args, k) for k in base}
    note = ""
    if size != PAPER:
        note = (f"protocol: {size['num_envs']} envs x {size['episodes']} episode(s) per "
                f"condition, {size['discard']} discarded; the paper's is 2000 x 10 with 1 "
                f"discarded" + (" (the CPU defaults; pass --num-envs 2000 --episodes 10 "
                                "--discard 1 for the paper's)" if platform == "cpu" else ""))
    return size, note


def load_policy_dir(run_dir: str) -> tuple[dict, dict]:
    """``(meta, tree)`` of ``RUN_DIR/policy``; tree = {obs_stats, actor[, dense_actor]}."""
    pdir = os.path.join(os.path.abspath(run_dir), "policy")
    if not os.path.exists(os.path.join(pdir, "policy.yaml")):
        raise ValueError(f"no trained policy in {run_dir} (policy/policy.yaml missing)")
    with open(os.path.join(pdir, "policy.yaml")) as f:
        meta = yaml.safe_load(f)
    tree = restore_portable(os.path.join(pdir, "params"))
    return meta, tree


def make_policy(meta: dict, env) -> Any:
    """``policy(tree, obs) -> (mean, log_std)`` of a saved policy (`load_policy_dir`) in
    ``env``: observation normalisation with the saved statistics, then the actor."""
    from symmrl.nets import make_actor_critic
    from symmrl.normalize import RunningStats, normalize

    hidden = tuple(meta["actor_hidden"])
    ac = make_actor_critic(meta["nets"], env.symmetry, hidden, hidden, meta["activation"],
                           std_param=meta.get("std_param", "log"))

    def policy(tree, obs):
        if not meta.get("normalize_obs", True):
            return ac.actor_apply(tree["actor"], obs)
        stats = RunningStats(**tree["obs_stats"])
        return ac.actor_apply(tree["actor"], normalize(stats, obs, meta["obs_clip"]))

    return policy


def seed_slice(tree: Any, meta: dict, s: int) -> Any:
    """Seed ``s`` of a (possibly multi-seed) saved policy tree."""
    seeds = int(meta.get("seeds", 1))
    if not 0 <= s < seeds:
        raise ValueError(f"seed index {s} out of range: the policy has {seeds} seed(s)")
    return jax.tree.map(lambda x: x[s], tree) if seeds > 1 else tree


def task_protocol(task: str, args: EvalCLI, overrides: dict[str, Any]):
    """The task's protocol, given the CLI's options it accepts (e.g. ``turn``)."""
    from symmrl.envs.registry import protocol
    from symmrl.evaluation import build_protocol

    return build_protocol(protocol(task), turn=args.turn, mirrored_start=args.mirrored_start,
                          init_clock=float(overrides.get("init_clock", 0.0)))


def evaluate(args: EvalCLI, log=print) -> dict[str, Any]:
    """Runs the evaluation; returns the JSON-able results (NaN kept as float NaN)."""
    from symmrl.envs import make
    from symmrl.evaluation import evaluate_protocol
    from symmrl.train import parse_overrides

    meta, tree = load_policy_dir(args.run)
    task, seeds = meta["task"], int(meta.get("seeds", 1))
    overrides = {**(meta.get("env") or {}), **parse_overrides(args.env)}
    proto = task_protocol(task, args, overrides)
    size, note = protocol_size(args)
    if note:
        log(note)
    make_env = lambda cond: make(task, num_envs=size["num_envs"], **{**overrides, **cond})
    first = make_env(next(iter(proto.conditions.values())))
    act = make_policy(meta, first)
    t0 = time.monotonic()
    log(f"evaluating {task} / {meta['variant']}: {len(proto.conditions)} condition(s) x "
        f"{seeds} seed(s); the first compiles (tens of seconds), then each runs "
        f"{size['num_envs']} envs for up to {size['discard'] + size['episodes']} episode(s)")
    res = evaluate_protocol(
        proto, make_env, act, tree, seeds=seeds, episodes=size["episodes"],
        discard=size["discard"], settle_s=args.settle_s, seed=args.seed,
        progress=lambda line: log(f"  [{time.monotonic() - t0:.0f} s] {line}"))
    settle = proto.settle_s if args.settle_s is None else args.settle_s
    notes = nan_notes(res["summary"], proto.notes)
    return {"task": task, "variant": meta["variant"], "seeds": seeds,
            "settings": {**dataclasses.asdict(args), **size, "settle_s": settle},
            "protocol_note": note, "env": overrides, "summary": res["summary"],
            "per_seed": res["per_seed"], "notes": notes}


def nan_notes(summary: dict[str, Any], reasons: dict[str, str]) -> dict[str, str]:
    """``{"<row>/<metric>": why}`` for every NaN mean of the summary (``reasons``: the
    protocol's sentence per metric)."""
    return {f"{row}/{k}": reasons.get(k, "NaN: no valid value (no episode completed?)")
            for row, ms in summary.items() for k, v in ms.items()
            if isinstance(v["mean"], float) and math.isnan(v["mean"])}


def to_json(x: Any) -> Any:
    """NaN and infinities become None (JSON ``null``), recursively."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: to_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_json(v) for v in x]
    return x


def format_table(results: dict[str, Any]) -> str:
    """A plain-text table: one row per condition (and RSI), one column per metric."""
    rows = []
    for side, ms in results["summary"].items():
        cells = [f"{k} {v['mean']:.4g}" + (f" ± {v['std']:.2g}" if v["n"] > 1 else "")
                 for k, v in ms.items()]
        rows.append(f"{side:>6} | " + " | ".join(cells))
    head = f"{results['task']} / {results['variant']} ({results['seeds']} seed(s))"
    notes = [f"  {k}: {v}" for k, v in results.get("notes", {}).items()]
    return "\n".join([head, *rows, *notes])


def main(argv: list[str] | None = None) -> int:
    try:
        args = tyro.cli(EvalCLI, args=argv)
        compile_cache.enable(args.compile_cache)
        results = evaluate(args, log=lambda line: print(line, file=sys.stderr, flush=True))
    except SystemExit as e:
        return int(e.code or 0)
    except (ValueError, KeyError, NotImplementedError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_table(results))
    path = os.path.join(args.run, args.out)
    with open(path, "w") as f:
        json.dump(to_json(results), f, indent=2, allow_nan=False)
    print(f"saved {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
