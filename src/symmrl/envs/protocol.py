"""Evaluation protocols: how a task is evaluated, as data that ``symmrl.eval`` runs.

An `EvalProtocol` names the conditions a policy is evaluated in, each a dict of task
overrides on top of the run's own (stand_turn: a left and a right turn), and reduces
the deterministic rollouts: `EvalProtocol.episode_metrics` per condition and seed, then
`EvalProtocol.compare` across conditions (stand_turn: the symmetry index `rsi`). Its
settings are a frozen dataclass whose fields become the eval command's flags. A task
registers its protocol with its `symmrl.envs.registry.TaskSpec`; one without gets
`RETURNS` (one condition, the mean episode return).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np

__all__ = ["RETURNS", "EvalProtocol", "NoSettings", "Rollout", "rsi"]


class Rollout(NamedTuple):
    """A deterministic rollout's records on the host, ``[T, B]`` each.

    Attributes:
      metrics: the task's per-step ``state.metrics``.
      episode_step: 1-based step index within the episode.
      done, terminated: the episode ended at t / ended by termination.
      episode_return: the return so far (the finished episode's where it ended).
      dt: the policy period, s.
    """

    metrics: Mapping[str, np.ndarray]
    episode_step: np.ndarray
    done: np.ndarray
    terminated: np.ndarray
    episode_return: np.ndarray
    dt: float


@dataclasses.dataclass(frozen=True)
class NoSettings:
    """A protocol without settings."""


Conditions = Callable[[Any, Mapping[str, Any]], dict[str, dict[str, Any]]]
EpisodeMetrics = Callable[[Any, Rollout], dict[str, float]]
Compare = Callable[[Any, Mapping[str, list[dict[str, float]]]], dict[str, dict[str, list[float]]]]


@dataclasses.dataclass(frozen=True)
class EvalProtocol:
    """A task's evaluation: conditions, per-rollout metrics, a comparison, settings.

    Attributes:
      conditions: ``(settings, run_overrides) -> {name: task overrides}``, the overrides
        applied on top of the run's own.
      episode_metrics: ``(settings, rollout) -> {metric: value}`` of one condition and
        seed (an ``"episodes"`` count among them).
      compare: ``(settings, {condition: [metrics per seed]}) -> {row: {metric: [value
        per seed]}}``, extra summary rows (e.g. ``"rsi"``); None: none.
      settings: a frozen dataclass type; its fields are eval flags.
    """

    conditions: Conditions
    episode_metrics: EpisodeMetrics
    compare: Compare | None = None
    settings: type = NoSettings


def mean_return(settings: Any, ro: Rollout) -> dict[str, float]:
    """The mean return of the episodes that ended, and their count."""
    n = ro.done.sum()
    return {"return": float((ro.episode_return * ro.done).sum() / max(n, 1)),
            "episodes": int(n)}


RETURNS = EvalProtocol(conditions=lambda settings, run: {"all": {}}, episode_metrics=mean_return)
"""The protocol of a task that declares none."""


def rsi(x_right: float, x_left: float) -> float:
    """Symmetry index 2|X_R − X_L| / (X_R + X_L) (a fraction; ×100 for percent)."""
    return 2.0 * abs(x_right - x_left) / (x_right + x_left)
