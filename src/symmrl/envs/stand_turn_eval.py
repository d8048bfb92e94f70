"""stand_turn's eval protocol: the paper's metrics for left and right turns and their
symmetry index (Su, Huang et al., IROS 2024, stand-turning table; SymmLoco has no
metric code for this task).

The policy acts deterministically in the test mode ``eval_turn = ±turn`` (vx = vy = 0,
heading = initial ± turn, no pushes, no curricula); left is +turn (counter-clockwise).
The right side's episodes start at gait phase 0.5 (``mirrored_start``), the mirror image
of the left side's 0: the gait clock's mirror is a half-period shift, so with both sides
at phase 0 (the reference) they are not mirror images, and even an exactly equivariant
policy shows a left/right difference (docs/deviations.md §26). Per complete episode:

* ``heading_error`` (rad): mean of |wrap(h_cmd − h)| over the steps at t ≥ ``settle_s``
  (default 5 s: the turn itself takes about 2 s, so this is the steady-state error);
* ``heading_error_all``: the same over the whole episode, the turn included;
* ``cot``: Σ_t pos_power / Σ_t |v_xy|, where pos_power is Σ_substeps Σ_joints [τ·q̇]⁺
  (the paper's "J·s/m");
* ``upright_frac``: mean of the upright flag (upright cosine > 0.9);
* ``terminated_frac``: episodes that ended by a termination (a fall), not the time limit;
* ``episodes``, ``mean_length``: how many were counted, and their mean length in steps.

Metrics are averaged over episodes; RSI = 2|X_R − X_L|/(X_R + X_L) compares the sides.
The paper gives no code for its heading error; its 0.254 rad is compared with
``heading_error`` (a tracking error after the commanded turn, as a heading controller's
error is normally quoted), and ``heading_error_all`` is reported beside it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from symmrl.envs.protocol import EpisodeRecords, EvalProtocol, episode_summary, mirrored_clock

__all__ = ["METRICS", "PROTOCOL", "StandTurnEval", "conditions", "reduce"]

METRICS = ("eval/heading_error", "eval/pos_power", "eval/speed_xy", "eval/upright")
"""The per-step metrics of `symmrl.envs.stand_turn` that the protocol sums."""


@dataclasses.dataclass(frozen=True)
class StandTurnEval:
    """stand_turn's evaluation settings."""

    settle_s: float = 5.0
    """heading_error counts steps at t >= settle_s seconds of each episode (0: all)."""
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
        right["init_clock"] = mirrored_clock(run)
    return {"left": {"eval_turn": s.turn}, "right": right}


NOTES = {
    "heading_error": "NaN: no counted episode lasted past settle_s (all fell earlier), "
                     "or no episode completed",
    "cot": "NaN: no counted episode completed",
}


def reduce(s: StandTurnEval, rec: EpisodeRecords, idx: Mapping[str, int],
           dt: float) -> dict[str, float]:
    """Per-episode metrics averaged over the valid episodes of one side."""
    sums, settled = np.asarray(rec.sums, np.float64), np.asarray(rec.settled, np.float64)
    steps = np.asarray(rec.steps, np.float64)
    n_set = np.asarray(rec.settled_steps, np.float64)
    he = idx["eval/heading_error"]
    with np.errstate(divide="ignore", invalid="ignore"):
        return episode_summary(rec, {
            "heading_error": np.where(n_set > 0, settled[..., he] / n_set, np.nan),
            "heading_error_all": sums[..., he] / steps,
            "cot": sums[..., idx["eval/pos_power"]]
            / np.maximum(sums[..., idx["eval/speed_xy"]], 1e-9),
            "upright_frac": sums[..., idx["eval/upright"]] / steps,
        })


PROTOCOL = EvalProtocol(
    conditions=conditions, reduce=reduce, metrics=METRICS, mirror_pairs=(("left", "right"),),
    rsi_keys=("heading_error", "heading_error_all", "cot"), settings=StandTurnEval,
    notes=NOTES, headline=("left/heading_error", "left/upright_frac", "right/heading_error",
                           "right/upright_frac", "rsi/heading_error"))
