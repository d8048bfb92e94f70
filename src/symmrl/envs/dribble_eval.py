"""dribble's eval protocol: the episodic ji22 return (the paper's metric), the ball-velocity
tracking error, and the symmetry index between mirrored command sets (Su, Huang et al.,
IROS 2024, dribbling table; SymmLoco's ``dribbling`` branch has no evaluation script,
its number is the logged ``train/episode/rew_total``).

The policy acts deterministically with the training commands and DR, with vy's sign
fixed per condition: ``left`` draws vx, vy ~ U(±1.5) as in training and keeps vy = +|vy|,
``right`` the same with vy = −|vy| (``cmd_vy_sign``), so their commands are mirror
images. ``right`` starts at gait phase 0.5, the mirror image of ``left``'s 0
(``mirrored_start``; the clock's mirror is a half-period shift), so the two conditions'
start distributions are mirror images and their RSI measures the policy. Training draws
vy of either sign with equal odds, so the mean of the two sides (the ``all`` row) is the
training distribution's return, the paper's number (except that half its episodes start
at phase 0.5). ``--vx V --vy W`` instead fixes the command (V, W) for ``left`` and
(V, −W) for ``right``, never resampled. Per complete episode:

* ``return``: the episode's ji22 return Σ_t P·exp(N/0.02) (the paper's "episodic
  return", there of stochastic training episodes; here of the mean action);
* ``ball_vel_error``: mean over the steps of |cmd − v_ball,xy|, m/s;
* ``ball_distance``: mean robot–ball distance in the plane, m (the ball kept close);
* ``terminated_frac``: episodes that ended by a fall (base below 0.2 m), not the time limit;
* ``episodes``, ``mean_length``: how many were counted, and their mean length in steps.

Metrics are averaged over episodes; RSI = 2|X_R − X_L|/(X_R + X_L) compares the sides.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from symmrl.envs.protocol import EpisodeRecords, EvalProtocol, episode_summary, mirrored_clock

__all__ = ["METRICS", "PROTOCOL", "DribbleEval", "combine", "conditions", "reduce"]

METRICS = ("eval/ball_vel_error", "eval/ball_distance")
"""The per-step metrics of `symmrl.envs.dribble` that the protocol sums."""
RSI_KEYS = ("return", "ball_vel_error", "ball_distance")
"""The metrics compared between the mirrored sides."""


@dataclasses.dataclass(frozen=True)
class DribbleEval:
    """dribble's evaluation settings."""

    vx: float | None = None
    """A fixed commanded ball vx, m/s, for both sides (with --vy); unset: the training
    commands, resampled every 7 s."""
    vy: float | None = None
    """A fixed commanded ball vy, m/s: +vy left, -vy right (with --vx)."""
    mirrored_start: bool = True
    """Start the right side at gait phase 0.5, the mirror image of the left side's 0, so
    the two start distributions are mirror images (False: both at the reference's 0,
    which is not a mirror pair)."""

    def __post_init__(self):
        if (self.vx is None) != (self.vy is None):
            raise ValueError(f"vx and vy must be given together (a fixed command) or not at "
                             f"all (the training commands), got vx={self.vx}, vy={self.vy}")


def conditions(s: DribbleEval, run: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Left (vy ≥ 0) and right (vy ≤ 0, at the mirrored gait phase) command sets."""
    if s.vx is None:
        left, right = {"cmd_vy_sign": 1}, {"cmd_vy_sign": -1}
    else:
        left, right = {"eval_cmd": (s.vx, s.vy)}, {"eval_cmd": (s.vx, -s.vy)}
    if s.mirrored_start:  # the mirror of the left side's phase
        right["init_clock"] = mirrored_clock(run)
    return {"left": left, "right": right}


NOTES = {
    "return": "NaN: no counted episode completed",
}


def reduce(s: DribbleEval, rec: EpisodeRecords, idx: Mapping[str, int],
           dt: float) -> dict[str, float]:
    """Per-episode metrics averaged over the valid episodes of one side."""
    sums = np.asarray(rec.sums, np.float64)
    steps = np.asarray(rec.steps, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        return episode_summary(rec, {
            "return": np.asarray(rec.returns, np.float64),
            "ball_vel_error": sums[..., idx["eval/ball_vel_error"]] / steps,
            "ball_distance": sums[..., idx["eval/ball_distance"]] / steps,
        })


def combine(s: DribbleEval, res: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """The ``all`` row: the mean of the two sides (equal numbers of episodes), i.e. the
    training command distribution, and their episodes together."""
    left, right = res["left"], res["right"]
    row = {k: 0.5 * (left[k] + right[k]) for k in ("return", "ball_vel_error", "ball_distance",
                                                   "terminated_frac")}
    row["episodes"] = left["episodes"] + right["episodes"]
    return {"all": row}


PROTOCOL = EvalProtocol(
    conditions=conditions, reduce=reduce, metrics=METRICS, mirror_pairs=(("left", "right"),),
    rsi_keys=RSI_KEYS, settings=DribbleEval, notes=NOTES, combine=combine,
    headline=("all/return", "all/ball_vel_error", "left/return", "right/return",
              "rsi/return"))
