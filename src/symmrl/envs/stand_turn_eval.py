"""stand_turn's eval protocol: the paper's metrics for left and right turns and their
symmetry index (Su, Huang et al., IROS 2024, stand-turning table; SymmLoco has no
metric code for this task).

The policy acts deterministically in ``eval_turn=±turn`` (vx = vy = 0, heading =
initial ± turn, no pushes or curricula); left is +turn (counter-clockwise). The right
side's episodes start at gait phase 0.5 (``mirrored_start``), the mirror image of the
left side's 0: the gait clock's mirror is a half-period shift, so with both sides at 0
(the reference) they are not mirror images, and an exactly equivariant policy shows a
left/right difference. Per complete episode, from the task's per-step metrics:

* heading error (rad) = mean over the episode's steps with t ≥ ``settle_s`` of
  ``eval/heading_error`` = |wrap(h_cmd − h)|;
* cost of transport = Σ_t ``eval/pos_power`` / Σ_t ``eval/speed_xy``, where pos_power is
  Σ_sim-substeps Σ_12 joints [τ·q̇]⁺ (the paper's definition, "J·s/m");
* upright fraction = mean of ``eval/upright`` (upright cosine > 0.9);
* terminated fraction.

Metrics are averaged over episodes; RSI = 2|X_R − X_L|/(X_R + X_L) compares the sides.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from symmrl.envs.protocol import EvalProtocol, Rollout, rsi

__all__ = ["PROTOCOL", "StandTurnEval", "episode_metrics"]


@dataclasses.dataclass(frozen=True)
class StandTurnEval:
    """stand_turn's evaluation settings."""

    settle_s: float = 5.0
    """Heading error counts steps at t >= settle_s seconds of each episode (0: all)."""
    turn: float = math.pi / 2
    """Commanded turn, rad: left = +turn, right = -turn."""
    mirrored_start: bool = True
    """Start the right turns at gait phase 0.5, the mirror image of the left turns' 0, so
    the two sides' start distributions are mirror images and RSI measures the policy
    (False: both at the reference's phase 0, which is not a mirror pair)."""

    def __post_init__(self):
        if self.settle_s < 0:
            raise ValueError(f"settle_s must be >= 0, got {self.settle_s}")


def conditions(s: StandTurnEval, run: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Left (+turn) and right (−turn) turns; the right ones at the mirrored phase."""
    right: dict[str, Any] = {"eval_turn": -s.turn}
    if s.mirrored_start:  # the mirror of the left side's phase
        right["init_clock"] = (float(run.get("init_clock", 0.0)) + 0.5) % 1.0
    return {"left": {"eval_turn": s.turn}, "right": right}


def episode_metrics(metrics: dict[str, np.ndarray], step_in_ep: np.ndarray, done: np.ndarray,
                    terminated: np.ndarray, dt: float, settle_s: float) -> dict[str, float]:
    """Per-episode stand_turn metrics averaged over complete episodes.

    Args:
      metrics: ``eval/heading_error``, ``eval/pos_power``, ``eval/speed_xy``,
        ``eval/upright``, each ``[T, B]``.
      step_in_ep: ``[T, B]`` 1-based step index within the episode.
      done, terminated: ``[T, B]`` episode ended at t / by termination.
      dt: policy step, s.
      settle_s: heading error ignores steps before this time.
    """
    T, B = done.shape
    done = done > 0
    ep = np.concatenate([np.zeros((1, B), int), np.cumsum(done, 0)[:-1]], 0)  # episode id
    n_ep = int(ep.max()) + 1
    flat = lambda x: np.asarray(x, np.float64).reshape(-1)
    idx = (ep * B + np.arange(B)[None]).reshape(-1)

    def per_ep(x):
        out = np.zeros(n_ep * B)
        np.add.at(out, idx, flat(x))
        return out

    settled = (step_in_ep * dt >= settle_s).astype(np.float64)
    he_sum, he_n = per_ep(metrics["eval/heading_error"] * settled), per_ep(settled)
    power, speed = per_ep(metrics["eval/pos_power"]), per_ep(metrics["eval/speed_xy"])
    upright, steps = per_ep(metrics["eval/upright"]), per_ep(np.ones((T, B)))
    complete = per_ep(done) > 0
    term = per_ep(terminated * done) > 0
    has_he = complete & (he_n > 0)
    return {
        "heading_error": float(np.mean(he_sum[has_he] / he_n[has_he])) if has_he.any() else math.nan,
        "cot": float(np.mean(power[complete] / np.maximum(speed[complete], 1e-9)))
        if complete.any() else math.nan,
        "upright_frac": float(np.mean(upright[complete] / steps[complete]))
        if complete.any() else math.nan,
        "terminated_frac": float(np.mean(term[complete])) if complete.any() else math.nan,
        "episodes": int(complete.sum()),
    }


def _rollout_metrics(s: StandTurnEval, ro: Rollout) -> dict[str, float]:
    return episode_metrics(ro.metrics, ro.episode_step, ro.done, ro.terminated, ro.dt,
                           s.settle_s)


def _compare(s: StandTurnEval, per: Mapping[str, list[dict[str, float]]]):
    """RSI of the heading error and the cost of transport, per seed."""
    pairs = list(zip(per["right"], per["left"], strict=True))
    return {"rsi": {k: [rsi(r[k], l[k]) for r, l in pairs] for k in ("heading_error", "cot")}}


PROTOCOL = EvalProtocol(conditions=conditions, episode_metrics=_rollout_metrics,
                        compare=_compare, settings=StandTurnEval)
