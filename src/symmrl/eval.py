"""``python -m symmrl.eval --run RUN_DIR``: evaluate a trained policy by its task's protocol.

The task's `symmrl.envs.protocol.EvalProtocol` (from the registry) names the conditions
the policy is evaluated in, each a set of task overrides on top of the run's own and
``--env`` (stand_turn: left and right π/2 turns, the right at the mirrored gait phase;
see `symmrl.envs.stand_turn_eval`), the per-step metrics summed per episode, and how to
reduce them; mirror-image condition pairs also get their symmetry index RSI =
2|X_b − X_a| / (X_a + X_b). A task without a protocol gets its mean episode return. The
protocol's settings are flags of this command (``--help`` with ``--run`` lists them).

The whole evaluation of one condition and seed is one jitted program
(`symmrl.evaluation.collect`): the policy's mean action, every env running until it has
finished ``discard + episodes`` episodes, per-episode sums kept on the device. The
defaults follow the device: on a GPU the paper's protocol, 2000 envs × 10 episodes per
condition with each env's first episode discarded (as the reference's ``test.py``); on a
CPU 64 envs × 1 episode, none discarded, with a line that says so. With several seeds
each is evaluated and mean ± std reported. Each condition also reports how its episodes
ended: the fraction of them ended by each termination cause, terminating body, early or
late (the env's ``end/`` metrics; none for a task without them). Results are printed as a
table and written to ``RUN_DIR/eval.json`` (strict JSON: NaN as ``null``, with the reason
in ``notes``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from typing import Annotated, Any

import jax
import tyro

from symmrl import cli, compile_cache
from symmrl.config import merge_overrides
from symmrl.metrics import EPISODE_END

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
    env: tuple[str, ...] = ()
    """Task overrides KEY=VALUE (values read as YAML) on top of the run's own, e.g.
    ``--env physics=reference`` evaluates a policy trained with ``physics=fast`` in the
    reference physics."""
    seed: int = 0
    """Evaluation seed."""
    out: str = "eval.json"
    """Results file: a relative path is inside the run directory (it may not leave it
    with '..'); an absolute path is written where it says."""
    compile_cache: str = compile_cache.DEFAULT
    """JAX persistent compilation cache directory ('' = off)."""

    def __post_init__(self):
        for name in ("num_envs", "episodes"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"{name} must be >= 1, got {v}")
        if self.discard is not None and self.discard < 0:
            raise ValueError(f"discard must be >= 0, got {self.discard}")


def out_path(args: EvalCLI) -> str:
    """Where the results go (`EvalCLI.out`).

    Raises:
      ValueError: for a relative path that leaves the run directory, or a directory
        that does not exist.
    """
    if os.path.isabs(args.out):
        path = os.path.normpath(args.out)
    else:
        run = os.path.abspath(args.run)
        path = os.path.normpath(os.path.join(run, args.out))
        if os.path.commonpath([run, path]) != run or path == run:
            raise ValueError(f"--out {args.out!r} leaves the run directory {args.run}; give "
                             "a file name inside it, or an absolute path to write elsewhere")
    parent = os.path.dirname(path)
    if os.path.isdir(path) or not os.path.isdir(parent):
        raise ValueError(f"--out {args.out!r}: cannot write {path} ("
                         + ("it is a directory" if os.path.isdir(path) else
                            f"no directory {parent}") + ")")
    return path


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
    args = cli.tyro_cli(args_cls, args=argv, description=f"{EvalCLI.__doc__}{note}")
    return args.common, args.protocol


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


def evaluate(args: EvalCLI, settings: Any = None, log=print) -> dict[str, Any]:
    """Runs the evaluation (``settings``: the protocol's, default its defaults); returns
    the results (NaN kept as float NaN; `to_json` turns it into null)."""
    from symmrl.envs import make, protocol
    from symmrl.evaluation import (
        evaluate_protocol,
        precompile_eval,
        precompile_protocol,
        seed_params,
        settle_seconds,
    )
    from symmrl.ppo.policy_io import load

    policy = load(args.run)
    task, seeds = policy.task, policy.seeds
    proto = protocol(task)
    settings = proto.settings() if settings is None else settings
    overrides = merge_overrides(policy.env_overrides, cli.parse_overrides(args.env))
    size, note = protocol_size(args)
    if note:
        log(note)
    log(f"results go to {out_path(args)}")
    make_env = lambda cond: make(task, num_envs=size["num_envs"],
                                 **merge_overrides(overrides, cond))
    conditions = proto.conditions(settings, overrides)
    first = make_env(next(iter(conditions.values())))  # a bad override fails here
    act = policy.apply_fn(first.symmetry)
    t0 = time.monotonic()
    log(f"evaluating {task} / {policy.meta['variant']}: {len(conditions)} condition(s) x "
        f"{seeds} seed(s); the first compiles (tens of seconds), then each runs "
        f"{size['num_envs']} envs for up to {size['discard'] + size['episodes']} episode(s)")
    step_progress = lambda line: log(f"    [{time.monotonic() - t0:.0f} s] {line}")
    compiled: dict = {}
    if len(conditions) > 1 and precompile_eval(jax.default_backend()):
        precompile_protocol(proto, make_env, act, seed_params(policy.tree, seeds, 0),
                            settings=settings, run=overrides, episodes=size["episodes"],
                            discard=size["discard"], step_progress=step_progress,
                            compiled=compiled, ends=True)
        log(f"  [{time.monotonic() - t0:.0f} s] {len(conditions)} conditions compiled "
            f"side by side")
    res = evaluate_protocol(
        proto, make_env, act, policy.tree, settings=settings, run=overrides, seeds=seeds,
        episodes=size["episodes"], discard=size["discard"], seed=args.seed,
        progress=lambda line: log(f"  [{time.monotonic() - t0:.0f} s] {line}"),
        step_progress=step_progress, compiled=compiled, ends=True)
    return {"task": task, "variant": policy.meta["variant"], "seeds": seeds,
            "settings": {**dataclasses.asdict(args), **size, **dataclasses.asdict(settings),
                         "settle_s": settle_seconds(settings)},
            "protocol_note": note, "env": overrides, "summary": res["summary"],
            "per_seed": res["per_seed"], "notes": nan_notes(res["summary"], proto.notes)}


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
    """A plain-text table: one row per condition (and RSI), one column per metric; under a
    condition, how its episodes ended (its nonzero ``end/`` fractions)."""
    rows = []
    cell = lambda k, v: f"{k} {v['mean']:.4g}" + (f" ± {v['std']:.2g}" if v["n"] > 1 else "")
    for side, ms in results["summary"].items():
        rows.append(f"{side:>6} | " + " | ".join(
            cell(k, v) for k, v in ms.items() if not k.startswith(EPISODE_END)))
        ended = [cell(k.removeprefix(EPISODE_END), v) for k, v in ms.items()
                 if k.startswith(EPISODE_END) and v["mean"]]
        if ended:
            rows.append(f"{'':>6}   ended: " + ", ".join(ended))
    head = f"{results['task']} / {results['variant']} ({results['seeds']} seed(s))"
    notes = [f"  {k}: {v}" for k, v in results.get("notes", {}).items()]
    return "\n".join([head, *rows, *notes])


def _evaluate(argv):
    args, settings = parse_args(argv)
    if not os.path.isdir(args.run):
        raise ValueError(f"--run {args.run}: no such run directory")
    out_path(args)  # a bad --out fails now, not after the evaluation
    compile_cache.enable(args.compile_cache)
    log = lambda line: print(line, file=sys.stderr, flush=True)
    return args, evaluate(args, settings, log=log)


def main(argv: list[str] | None = None) -> int:
    out, code = cli.call(_evaluate, argv)
    if code is not None:
        return code
    args, results = out
    print(format_table(results))
    path = out_path(args)
    try:
        with open(path, "w") as f:
            json.dump(to_json(results), f, indent=2, allow_nan=False)
    except OSError as e:
        print(f"error: cannot write {path}: {e.strerror or e}", file=sys.stderr)
        return 2
    print(f"saved {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
