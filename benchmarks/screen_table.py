"""Prints one line per run directory under RUNS: the last logged row of its metrics.csv,
plus when the robot first rose (env/eval/upright > 0.02) and the best upright fraction.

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

DEFAULT = ("episode/length", "episode/return", "env/eval/upright", "env/eval/heading_error",
           "eval/left/heading_error", "eval/right/heading_error", "eval/left/upright_frac",
           "policy/std", "loss/approx_kl", "opt/learning_rate", "obs/clip_fraction_max", "sps")


def _f(x: str) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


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
    out = [name, f"{_f(last['env_steps']) / 1e6:.1f}M", f"{rose / 1e6:.1f}M", f"{best:.3f}"]
    # a metric logged only on some rows (the evaluation): its latest logged value
    latest = lambda m: next((_f(r.get(m)) for r in reversed(rows)
                             if not math.isnan(_f(r.get(m)))), math.nan)
    out += [f"{latest(m):.4g}" for m in metrics]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs")
    p.add_argument("--metrics", nargs="+", default=list(DEFAULT))
    a = p.parse_args()
    head = ["run", "steps", "rose at", "best upright", *a.metrics]
    lines = [summary(r, a.metrics) for r in sorted(glob.glob(os.path.join(a.runs, "*")))
             if os.path.isdir(r)]
    print("| " + " | ".join(head) + " |")
    for ln in lines:
        print("| " + " | ".join(ln) + " |")


if __name__ == "__main__":
    main()
