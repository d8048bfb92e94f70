"""Evaluation protocols: how a task is evaluated, as data that ``symmrl.eval`` runs.

An `EvalProtocol` names the conditions a policy is evaluated in, each a dict of task
overrides on top of the run's own (stand_turn: a left and a right turn), the per-step
``state.metrics`` entries to sum per episode, and how to reduce the per-episode sums
(`EpisodeRecords`) of one condition and seed to numbers. Pairs of conditions that are
mirror images also get the symmetry index `rsi` of the listed metrics, and ``combine``
may add rows computed from several conditions (door: the mean success rate of the two
sides). Its settings are
a frozen dataclass whose fields become the eval command's flags. A task registers its
protocol with its `symmrl.envs.registry.TaskSpec`; one without gets `RETURNS` (one
condition, the mean episode return). `symmrl.evaluation` runs a protocol as one jitted
program per condition.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

__all__ = ["RETURNS", "EpisodeRecords", "EvalProtocol", "NoSettings", "episode_summary",
           "mean_over_episodes", "mirrored_clock", "rsi"]


class EpisodeRecords(NamedTuple):
    """Per-env records of the counted episodes (leaves ``[B, E]``, metrics ``[B, E, M]``).

    Attributes:
      sums: Σ over the episode's steps of each metric (order: ``EvalProtocol.metrics``).
      settled: Σ over the steps whose 1-based index in the episode is ≥ the settling step.
      steps, settled_steps: how many steps each sum has.
      returns: the episode's return.
      terminated: 1 if the episode ended by termination (not the time limit).
      valid: 1 if the slot holds a complete episode (an env may finish fewer in time).
    """

    sums: Any
    settled: Any
    steps: Any
    settled_steps: Any
    returns: Any
    terminated: Any
    valid: Any


@dataclasses.dataclass(frozen=True)
class NoSettings:
    """A protocol without settings."""


def mean_over_episodes(rec: EpisodeRecords, values: np.ndarray) -> float:
    """The mean over valid episodes of per-episode ``values [B, E]`` (NaN where none)."""
    ok = (np.asarray(rec.valid) > 0) & np.isfinite(values)
    return float(np.mean(values[ok])) if ok.any() else math.nan


def episode_summary(rec: EpisodeRecords, per: Mapping[str, np.ndarray]) -> dict[str, float]:
    """What a task's ``reduce`` returns: each per-episode ``[B, E]`` array of ``per``
    averaged over the valid episodes (`mean_over_episodes`), then ``terminated_frac``
    (the fraction that ended by termination), ``episodes`` (how many are valid) and
    ``mean_length`` (their mean number of steps; NaN without one)."""
    steps = np.asarray(rec.steps, np.float64)
    valid = np.asarray(rec.valid) > 0
    out = {k: mean_over_episodes(rec, v) for k, v in per.items()}
    out["terminated_frac"] = mean_over_episodes(rec, np.asarray(rec.terminated, np.float64))
    out["episodes"] = float(valid.sum())
    out["mean_length"] = float(steps[valid].mean()) if valid.any() else math.nan
    return out


def mirrored_clock(run: Mapping[str, Any]) -> float:
    """The mirror image of the run's initial gait phase g (its ``init_clock``, default
    0): g + 0.5 mod 1. A condition that mirrors another starts there, so that the policy,
    not the start, is what the symmetry index measures."""
    return (float(run.get("init_clock", 0.0)) + 0.5) % 1.0


Conditions = Callable[[Any, Mapping[str, Any]], dict[str, dict[str, Any]]]
Reduce = Callable[[Any, EpisodeRecords, Mapping[str, int], float], dict[str, float]]
Combine = Callable[[Any, Mapping[str, Mapping[str, float]]], dict[str, dict[str, float]]]


@dataclasses.dataclass(frozen=True)
class EvalProtocol:
    """A task's evaluation: conditions, summed metrics, a reducer, mirror pairs, settings.

    Attributes:
      conditions: ``(settings, run_overrides) -> {name: task overrides}``, applied on top
        of the run's own overrides.
      reduce: ``(settings, records as numpy, metric index {name: i}, dt) -> {metric:
        value}`` for one condition and seed.
      metrics: the per-step ``state.metrics`` entries summed per episode.
      mirror_pairs: pairs ``(a, b)`` of condition names that are mirror images; each gets a
        summary row ``rsi`` (``rsi/<a>-<b>`` when there are several pairs). A pair whose
        conditions the settings leave out is skipped.
      rsi_keys: the reduced metrics whose RSI the mirror pairs report.
      settings: a frozen dataclass type; its fields are eval flags. A ``settle_s`` field
        sets where the ``settled`` sums start (s); none: 0.
      notes: ``{metric: sentence}``, why a metric can be NaN (shown with the results).
      combine: ``(settings, {condition: reduced metrics}) -> {row: {metric: value}}``, rows
        computed from several conditions of one seed (e.g. a mean over two sides); None:
        none.
      headline: the ``"<condition>/<metric>"`` names that say how training goes, shown on
        the console at each evaluation during training (`symmrl.train --eval-every`) and
        as columns of ``benchmarks/screen_table.py``; empty: every ``return`` and ``rsi``
        row.
    """

    conditions: Conditions
    reduce: Reduce
    metrics: tuple[str, ...] = ()
    mirror_pairs: tuple[tuple[str, str], ...] = ()
    rsi_keys: tuple[str, ...] = ()
    settings: type = NoSettings
    notes: Mapping[str, str] = dataclasses.field(default_factory=dict)
    combine: Combine | None = None
    headline: tuple[str, ...] = ()

    def shown(self, names: Sequence[str]) -> tuple[str, ...]:
        """Of ``names`` (``"<condition>/<metric>"``, in their order), those in `headline`;
        without one, those of a ``return`` metric or an ``rsi`` row."""
        if self.headline:
            return tuple(n for n in names if n in self.headline)
        return tuple(n for n in names if n.endswith("/return") or n.startswith("rsi"))

    def rsi_row(self, a: str, b: str) -> str:
        """The summary row of the mirror pair ``(a, b)``."""
        return "rsi" if len(self.mirror_pairs) == 1 else f"rsi/{a}-{b}"

    def metric_names(self, settings: Any = None,
                     run: Mapping[str, Any] | None = None) -> tuple[str, ...]:
        """The ``"<condition>/<metric>"`` names an evaluation gives (RSI rows included)."""
        settings = self.settings() if settings is None else settings
        m = len(self.metrics)
        z = np.zeros((1, 1))
        empty = EpisodeRecords(np.zeros((1, 1, m)), np.zeros((1, 1, m)), z, z, z, z, z)
        with np.errstate(all="ignore"):
            keys = list(self.reduce(settings, empty, {k: i for i, k in enumerate(self.metrics)},
                                    1.0))
            conds = self.conditions(settings, run or {})
            rows = (self.combine(settings, {c: dict.fromkeys(keys, math.nan) for c in conds})
                    if self.combine is not None else {})
        names = [f"{c}/{k}" for c in conds for k in keys]
        for a, b in self.mirror_pairs:
            if a in conds and b in conds:
                names += [f"{self.rsi_row(a, b)}/{k}" for k in self.rsi_keys]
        names += [f"{row}/{k}" for row, ms in rows.items() for k in ms]
        return tuple(names)


def _mean_return(settings: Any, rec: EpisodeRecords, idx: Mapping[str, int],
                 dt: float) -> dict[str, float]:
    """The mean return of the counted episodes, and their number."""
    return {"return": mean_over_episodes(rec, np.asarray(rec.returns, np.float64)),
            "episodes": float(np.asarray(rec.valid).sum())}


RETURNS = EvalProtocol(conditions=lambda settings, run: {"all": {}}, reduce=_mean_return)
"""The protocol of a task that declares none."""


def rsi(x_b: float, x_a: float) -> float:
    """Symmetry index 2|X_b − X_a| / (X_b + X_a) (a fraction; ×100 for percent); 0 for
    two zeros, NaN if either is NaN."""
    if x_b + x_a == 0:
        return 0.0 if x_b == x_a else math.nan
    return 2.0 * abs(x_b - x_a) / (x_b + x_a)
