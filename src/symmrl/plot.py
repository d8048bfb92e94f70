"""``python -m symmrl.plot``: learning curves of several runs in one figure.

Reads each run directory's ``metrics.csv`` (one row per update and seed) and plots a
metric against environment steps, one line per run (mean over seeds, shaded min–max),
labelled by the run's variant from its ``config.yaml``; runs whose labels would be the
same (same variant, task and seeds) add their run directory.

  python -m symmrl.plot runs/stand_turn-* --metric episode/return --out docs/curves.png
  python -m symmrl.plot runs/stand_turn-* --metric episode/return episode/length --out c.png
  python -m symmrl.plot runs/a runs/b --labels "aug, weighted" "aug, unweighted" \
      --metric opt/grad_norm --log opt/grad_norm --out grad.png

With ``--pool``, runs that get the same label (e.g. one run per seed, given the same
``--labels``) are drawn as one line: the mean over the runs (each run's own mean over its
seeds) at the steps that all of them reached, shaded min–max over the runs:

  python -m symmrl.plot runs/eqic_s13 runs/eqic_s14 runs/ppo --labels eqic eqic ppo --pool \
      --metric eval/left/heading_error --out headline.png

With ``--stack``, each run gets its own panel and the metrics are drawn as stacked areas
(their means over seeds), e.g. the share of slope envs on each terrain level:

  python -m symmrl.plot runs/slope_eqic runs/slope_ppo --stack \
      --metric env/terrain/level_{0,1,2,3,4,5} --out docs/slope_levels.png
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
from collections import defaultdict
from collections.abc import Sequence

import yaml


def read_curve(run_dir: str, metric: str) -> tuple[list[float], list[float], list[float],
                                                      list[float]]:
    """``(steps, mean, lo, hi)`` of ``metric`` over seeds (NaN and empty cells, e.g. an
    evaluation column on the updates without one, are skipped).

    Raises:
      FileNotFoundError: if the run has no metrics.csv.
      KeyError: if the metric is not a column (the message lists the columns).
    """
    path = os.path.join(run_dir, "metrics.csv")
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if rows and metric not in rows[0]:
        cols = ", ".join(k for k in rows[0] if "/" in k)
        raise KeyError(f"{path} has no column {metric!r}; columns: {cols}")
    by_step: dict[float, list[float]] = defaultdict(list)
    for r in rows:
        cell = r[metric]
        v = float(cell) if cell not in ("", None) else math.nan  # "": logged on some rows only
        if math.isfinite(v):
            by_step[float(r["env_steps"])].append(v)
    steps = sorted(by_step)
    return (steps, [sum(by_step[s]) / len(by_step[s]) for s in steps],
            [min(by_step[s]) for s in steps], [max(by_step[s]) for s in steps])


def pool_curves(curves: Sequence[tuple[list[float], list[float], list[float], list[float]]]
                ) -> tuple[list[float], list[float], list[float], list[float]]:
    """One ``(steps, mean, lo, hi)`` from several runs' `read_curve` results: at the steps
    every run has, the mean of the runs' means and the min / max of their means (the
    spread over runs, e.g. over seeds trained as separate runs). A single run is returned
    unchanged, its own spread over seeds included."""
    if len(curves) == 1:
        return curves[0]
    means = [dict(zip(c[0], c[1], strict=True)) for c in curves]
    steps = sorted(set.intersection(*(set(m) for m in means)))
    vals = [[m[s] for m in means] for s in steps]
    return (steps, [sum(v) / len(v) for v in vals], [min(v) for v in vals],
            [max(v) for v in vals])


def stacked_curves(run_dir: str, metrics: Sequence[str]
                   ) -> tuple[list[float], list[list[float]]]:
    """``(steps, [mean of each metric])`` of one run at the steps where every metric was
    logged (`read_curve`'s means over seeds), for a stacked-area plot."""
    curves = [dict(zip(*read_curve(run_dir, m)[:2], strict=True)) for m in metrics]
    steps = sorted(set.intersection(*(set(c) for c in curves)))
    return steps, [[c[s] for s in steps] for c in curves]


def _short(metrics: Sequence[str]) -> tuple[str, list[str]]:
    """The metrics' common ``/``-prefix and what is left of each (the stack's legend)."""
    parts = [m.split("/") for m in metrics]
    k = 0
    while all(len(q) > k + 1 for q in parts) and len({q[k] for q in parts}) == 1:
        k += 1
    return "/".join(parts[0][:k]), ["/".join(q[k:]) for q in parts]


def label(run_dir: str) -> str:
    """The run's variant (and task) from its config, else the directory name."""
    try:
        with open(os.path.join(run_dir, "config.yaml")) as f:
            cfg = yaml.safe_load(f)
        return f"{cfg['variant']} ({cfg['task']}, {cfg['seeds']} seed(s))"
    except (OSError, KeyError, TypeError):
        return os.path.basename(os.path.normpath(run_dir))


def labels(run_dirs: Sequence[str]) -> list[str]:
    """`label` of each run; where two are the same, each of those adds its directory (the
    last path component, or the whole path where those are the same too)."""
    names = [label(r) for r in run_dirs]
    base = [os.path.basename(os.path.normpath(r)) for r in run_dirs]
    out = []
    for i, (name, r) in enumerate(zip(names, run_dirs, strict=True)):
        twins = [j for j, n in enumerate(names) if n == name]
        if len(twins) == 1 or name == base[i]:
            out.append(name)
            continue
        where = base[i] if sum(base[j] == base[i] for j in twins) == 1 else os.path.normpath(r)
        out.append(f"{name}: {where}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Plot learning curves of runs.")
    p.add_argument("runs", nargs="+", help="run directories")
    p.add_argument("--metric", nargs="+", default=["episode/return"],
                   help="metrics.csv column(s); several give one panel each")
    p.add_argument("--out", default="curves.png", help="output image (PNG/PDF/SVG)")
    p.add_argument("--labels", nargs="+", default=None,
                   help="one legend label per run (default: variant, task and seeds, plus "
                   "the run directory where those are the same)")
    p.add_argument("--log", nargs="+", default=[], metavar="METRIC",
                   help="metrics drawn on a log y axis")
    p.add_argument("--pool", action="store_true",
                   help="draw runs of the same label as one line: mean over the runs at the "
                   "steps all of them reached, shaded min-max over the runs")
    p.add_argument("--stack", action="store_true",
                   help="one panel per run, its metrics drawn as stacked areas (mean over "
                   "seeds), e.g. the env/terrain/level_k shares of a slope run")
    p.add_argument("--title", default="")
    args = p.parse_args(argv)
    if args.stack and (args.pool or args.log):
        p.error("--stack draws one panel per run: it takes neither --pool nor --log")
    if args.labels is not None and len(args.labels) != len(args.runs):
        p.error(f"--labels: got {len(args.labels)} labels for {len(args.runs)} runs")
    unknown = sorted(set(args.log) - set(args.metric))
    if unknown:
        p.error(f"--log names metrics not plotted: {', '.join(unknown)}; "
                f"plotted: {', '.join(args.metric)}")
    names = args.labels or labels(args.runs)

    from symmrl._extras import require

    try:
        matplotlib = require("matplotlib", "plot")
    except ImportError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if args.stack:
        return _plot_stacked(plt, args.runs, names, args.metric, args.out, args.title)
    n = len(args.metric)
    fig, axes = _panels(plt, n)
    groups: list[tuple[str, list[str]]] = []  # (label, its runs), in first-seen order
    for run, name in zip(args.runs, names, strict=True):
        same = [g for g in groups if g[0] == name] if args.pool else []
        if same:
            same[0][1].append(run)
        else:
            groups.append((name, [run]))
    for ax, metric in zip(axes.flat, args.metric, strict=False):
        for name, runs in groups:
            try:
                curves = [read_curve(run, metric) for run in runs]
            except (OSError, KeyError) as e:
                print(f"error: {e}", file=sys.stderr)
                return 2
            steps, mean, lo, hi = pool_curves(curves)
            if len(runs) > 1:
                name = f"{name} ({len(runs)} runs)"
            (line,) = ax.plot(steps, mean, label=name)
            ax.fill_between(steps, lo, hi, color=line.get_color(), alpha=0.2)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(metric)
        if metric in args.log:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend()
    return _save(fig, axes, n, args.title, args.out)


def _panels(plt, n: int):
    """``(figure, axes [rows, cols])`` of ``n`` panels, two per row."""
    cols = min(n, 2)
    rows = math.ceil(n / cols)
    return plt.subplots(rows, cols, figsize=(6.4 * cols, 4.0 * rows), dpi=120, squeeze=False)


def _save(fig, axes, n: int, title: str, out: str) -> int:
    """Hides the grid's unused panels (past the first ``n``), writes ``out``; returns 0."""
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out)
    print(f"wrote {out}")
    return 0


def _plot_stacked(plt, runs: Sequence[str], names: Sequence[str], metrics: Sequence[str],
                  out: str, title: str) -> int:
    n = len(runs)
    fig, axes = _panels(plt, n)
    prefix, legend = _short(metrics)
    for ax, run, name in zip(axes.flat, runs, names, strict=False):
        try:
            steps, ys = stacked_curves(run, metrics)
        except (OSError, KeyError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        ax.stackplot(steps, ys, labels=legend)
        ax.set_title(name)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(prefix or "stacked")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize="small")
    return _save(fig, axes, n, title, out)


if __name__ == "__main__":
    sys.exit(main())
