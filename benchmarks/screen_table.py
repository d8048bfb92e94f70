"""Prints one line per run directory under RUNS: the last logged row of its metrics.csv,
plus when the robot first rose (env/eval/upright > 0.02), the best upright fraction and
the commonest way its episodes ended in that row (the largest
``episode/terminated_by/<cause>``, e.g. "contact 0.56"; "-" for a task without them).
The columns are training metrics and, for the tasks of the runs, the evaluation's
headline (`EvalProtocol.headline`, e.g. stand_turn's heading errors, door's success
rates), each its latest logged value.

  python benchmarks/screen_table.py /tmp/runs_screen [--metrics episode/length ...]

Used by benchmarks/gpu_screen.sh while the runs train (a run without rows yet prints
'compiling'); also works on runs brought back to this machine.
"""

from __future__ import annotations

import argparse
import csv
import glob
import math
import os

TRAINING = ("episode/length", "episode/return", "env/eval/upright", "curriculum/cl",
            "policy/std", "loss/approx_kl", "opt/learning_rate", "obs/clip_fraction_max",
            "sps")
"""The training columns; the evaluation's come from each run's task (`headline`)."""


def headline(run: str) -> list[str]:
    """``eval/<name>`` of the run's task's `EvalProtocol.headline` (none if the task or
    symmrl cannot be read)."""
    try:
        import yaml

        from symmrl.envs import registry

        with open(os.path.join(run, "config.yaml")) as f:
            task = yaml.safe_load(f)["task"]
        return [f"eval/{h}" for h in registry.protocol(task).headline]
    except Exception:  # noqa: BLE001 - a table without those columns, not an error
        return []


def _f(x: str) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def ended_by(row: dict) -> str:
    """The largest ``episode/terminated_by/<cause>`` of a row (causes, not bodies), as
    "cause fraction"; "-" where there is none."""
    prefix = "episode/terminated_by/"
    causes = {k[len(prefix):]: _f(v) for k, v in row.items()
              if k.startswith(prefix) and not k.startswith(prefix + "contact_")
              and not math.isnan(_f(v))}
    if not causes:
        return "-"
    top = max(causes, key=causes.get)
    return f"{top} {causes[top]:.2f}"


def summary(run: str, metrics) -> list[str]:
    path = os.path.join(run, "metrics.csv")
    rows = []
    if os.path.exists(path):
        with open(path) as f:
            rows = [r for r in csv.DictReader(f) if r.get("seed", "0") in ("0", "")]
    name = os.path.basename(run.rstrip("/"))
    if not rows:
        return [name, "compiling"]
    last = rows[-1]
    rose = next((_f(r["env_steps"]) for r in rows
                 if _f(r.get("env/eval/upright")) > 0.02), math.nan)
    best = max((_f(r.get("env/eval/upright")) for r in rows), default=math.nan)
    out = [name, f"{_f(last['env_steps']) / 1e6:.1f}M", f"{rose / 1e6:.1f}M", f"{best:.3f}",
           ended_by(last)]
    # a metric logged only on some rows (the evaluation): its latest logged value
    latest = lambda m: next((_f(r.get(m)) for r in reversed(rows)
                             if not math.isnan(_f(r.get(m)))), math.nan)
    out += [f"{latest(m):.4g}" for m in metrics]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs")
    p.add_argument("--metrics", nargs="+", default=None,
                   help="columns (default: training metrics and each task's eval headline)")
    a = p.parse_args()
    runs = [r for r in sorted(glob.glob(os.path.join(a.runs, "*"))) if os.path.isdir(r)]
    metrics = a.metrics
    if metrics is None:
        metrics = list(TRAINING)
        for r in runs:
            metrics += [m for m in headline(r) if m not in metrics]
    head = ["run", "steps", "rose at", "best upright", "ended by", *metrics]
    lines = [summary(r, metrics) for r in runs]
    print("| " + " | ".join(head) + " |")
    for ln in lines:
        print("| " + " | ".join(ln) + " |")


if __name__ == "__main__":
    main()
