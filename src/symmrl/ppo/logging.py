"""Run-time reporting: a progress bar, stdout lines, a CSV and TensorBoard.

Python-side only; the jitted update returns scalar metrics ``[k]`` (or ``[S, k]`` for
several seeds) per host call and `RunLogger.log_updates` writes one CSV row per update
and seed (``metrics.csv``), TensorBoard scalars (``tb/``; tag prefix ``seed<i>/`` when
several seeds), and advances the bar (steps, SPS, ETA, latest mean episode return).

``sps`` is the rate of the latest host call: its env steps over the wall time since the
previous call returned, or since `RunLogger.restart_clock` (``symmrl.train`` calls it
after compiling, so the first rate leaves the compile out). ``wall_time`` is the
time since the logger started, so overall rates come from the CSV.
"""

from __future__ import annotations

import csv
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

_PRINT_KEYS = ("episode/return", "episode/length", "loss/value", "loss/approx_kl",
               "policy/std")


class RunLogger:
    """Writes metrics of a run directory; ``start_update`` > 0 when resuming."""

    def __init__(self, run_dir: str, total_updates: int, steps_per_update: int, seeds: int,
                 start_update: int = 0, progress: bool = True, print_every: int = 1,
                 clock: Callable[[], float] = time.monotonic, extra_fields: tuple = (),
                 extra_shown: tuple | None = None):
        self.run_dir, self.seeds = run_dir, seeds
        self.extra_fields = tuple(extra_fields)
        self.extra_shown = None if extra_shown is None else tuple(extra_shown)
        self._clock = clock
        self.total, self.steps_per_update = total_updates, steps_per_update
        self.print_every = print_every
        self.csv_path = os.path.join(run_dir, "metrics.csv")
        _truncate_csv(self.csv_path, start_update)
        self._csv_file = None
        self._writer = None
        self._fields: list[str] | None = None
        from tensorboardX import SummaryWriter
        self.tb = SummaryWriter(os.path.join(run_dir, "tb"))
        self.last_return = [math.nan] * seeds
        self.t0, self.start = clock(), start_update
        self._t_last = self.t0
        self.calls = 0
        self.bar = None
        if progress:
            from tqdm import tqdm
            self.bar = tqdm(total=total_updates * steps_per_update,
                            initial=start_update * steps_per_update, unit="step",
                            unit_scale=True, dynamic_ncols=True, file=sys.stderr)

    def restart_clock(self) -> None:
        """The next call's ``sps`` counts from now (e.g. after compiling, so the first
        logged rate leaves the compile out)."""
        self._t_last = self._clock()

    def _open_csv(self, fields: list[str]) -> None:
        """Appends to ``metrics.csv``; a resumed run's file keeps its columns in their
        order, and columns this code logs that the file lacks (a run resumed by newer
        code) are added at its end, empty in the earlier rows (`_widen_csv`)."""
        exists = os.path.exists(self.csv_path) and os.path.getsize(self.csv_path) > 0
        if exists:
            self._fields = _widen_csv(self.csv_path, fields)
        else:
            self._fields = fields
        self._csv_file = open(self.csv_path, "a", newline="")
        self._writer = csv.DictWriter(self._csv_file, self._fields, extrasaction="ignore")
        if not exists:
            self._writer.writeheader()

    def log_updates(self, first_update: int, metrics: dict[str, Any],
                    last_extra: dict[str, Any] | None = None,
                    extra_seconds: float = 0.0) -> dict[str, float]:
        """Logs ``k`` updates numbered ``first_update + 1 .. first_update + k``.

        ``last_extra``: ``{name: [seeds]}`` values of the last update only (e.g. an
        evaluation; its names should be in ``extra_fields``, so that the CSV has their
        columns from the first row). ``extra_seconds``: wall time since the last call that
        was not training (the evaluation): left out of ``sps`` and shown on the eval line.
        Returns the last update's metrics averaged over seeds.
        """
        m = {k: np.asarray(v, dtype=np.float64) for k, v in metrics.items()}
        extra = {k: np.asarray(v, np.float64).reshape(-1) for k, v in (last_extra or {}).items()}
        if self.seeds == 1:
            m = {k: v[None] for k, v in m.items()}
        k = next(iter(m.values())).shape[1]
        now = self._clock()
        sps = k * self.steps_per_update / max(now - self._t_last - extra_seconds, 1e-9)
        self._t_last = now
        if self._writer is None:
            self._open_csv(["update", "env_steps", "seed", "wall_time", "sps", *sorted(m),
                            *sorted(set(self.extra_fields) - set(m))])
        for j in range(k):
            u = first_update + j + 1
            steps = u * self.steps_per_update
            for s in range(self.seeds):
                row = {key: float(v[s, j]) for key, v in m.items()}
                if j == k - 1:
                    row.update({key: float(v[s]) for key, v in extra.items()})
                ret = row.get("episode/return", math.nan)
                if not math.isnan(ret):
                    self.last_return[s] = ret
                self._writer.writerow({"update": u, "env_steps": steps, "seed": s,
                                       "wall_time": round(now - self.t0, 3), "sps": sps, **row})
                prefix = f"seed{s}/" if self.seeds > 1 else ""
                for key, val in row.items():
                    if not math.isnan(val):
                        self.tb.add_scalar(prefix + key, val, steps)
        self._csv_file.flush()
        last = {key: float(np.nanmean(v[:, -1])) if not np.all(np.isnan(v[:, -1])) else math.nan
                for key, v in m.items()}
        ret = float(np.nanmean(self.last_return)) if not all(
            math.isnan(r) for r in self.last_return) else math.nan
        if self.bar is not None:
            self.bar.update(k * self.steps_per_update)
            self.bar.set_postfix(sps=f"{sps:,.0f}", ret=f"{ret:.3g}")
        self.calls += 1
        if self.calls % self.print_every == 0:
            parts = [f"update {first_update + k}/{self.total}", f"steps {(first_update + k) * self.steps_per_update}",
                     f"sps {sps:,.0f}"]
            parts += [f"{key} {last[key]:.4g}" for key in _PRINT_KEYS if key in last]
            self.write(" | ".join(parts))
        resets = m.get("env/nan_resets")
        if resets is not None and np.nansum(resets) > 0:
            self.write(
                f"warning: env/nan_resets {np.nanmax(resets):.3g} in updates "
                f"{first_update + 1}-{first_update + k}: envs were reset after a non-finite "
                "physics state (the fraction of env steps, per update); check the task "
                "settings (e.g. push_vel, dt, gains) - training on such resets is unreliable")
        if extra:
            keep = self.extra_shown if self.extra_shown is not None else tuple(extra)
            shown = [f"{key[5:]} {np.nanmean(v):.4g}" for key, v in extra.items()
                     if key in keep and np.isfinite(v).any()]
            took = f" ({extra_seconds:.1f} s)" if extra_seconds > 0 else ""
            self.write(f"eval at update {first_update + k}{took}: " + " | ".join(shown))
        return last

    def write(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line, file=sys.stdout)
        else:
            print(line, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self._csv_file is not None:
            self._csv_file.close()
        self.tb.close()


def _truncate_csv(path: str, start_update: int) -> None:
    """Drops rows after ``start_update`` (written before a crash, redone on resume) and
    a row a kill cut short (`_rewrite_csv`: atomic; nothing is rewritten when no row is
    dropped)."""
    if not os.path.exists(path):
        return
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return
    header, body = rows[0], rows[1:]
    keep = [r for r in body if len(r) == len(header) and _update_of(r) <= start_update]
    if len(keep) < len(body):
        _rewrite_csv(path, header, keep)


def _widen_csv(path: str, fields: list[str]) -> list[str]:
    """The columns of the existing ``metrics.csv`` at ``path``, with those of ``fields``
    that it lacks appended (sorted) and the file rewritten with them, empty in its rows
    (`_rewrite_csv`); unchanged when it has them all."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    new = sorted(set(fields) - set(header))
    if not new:
        return header
    _rewrite_csv(path, header + new, [r + [""] * len(new) for r in body])
    return header + new


def _rewrite_csv(path: str, header: list[str], rows: list[list[str]]) -> None:
    """Writes ``header`` and ``rows`` to a temporary file that then replaces ``path`` in
    one rename, so a kill during the rewrite leaves the old file or the new one, never a
    truncated one."""
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _update_of(row: list[str]) -> float:
    """The update number of a CSV row (a row cut short by a kill: infinity, dropped)."""
    try:
        return int(row[0])
    except ValueError:
        return math.inf
