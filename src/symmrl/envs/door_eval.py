"""door's eval protocol: success rates per door side, their mean and symmetry index,
in and out of distribution (Su, Huang et al., IROS 2024, door table; SymmLoco's
``c2_pushdoor_env.py`` ``collect_test_stats`` and ``scripts/test.py``).

The policy acts deterministically in the reference's test settings (``test_mode``: no
pushes, no curricula, no trunk COM offset; DR and obs noise stay on) with the door on the
right (``side=right``) and on the left (``side=left``). OOD repeats both with the
initial roll, pitch and yaw U(±15°) (``randomize_rot``, commented out in the reference's
test.py). Per complete episode, at its last step:

* ``success``: t > 150 steps and ((x − x0 > 2 m and hinge angle > π/3) or angle >
  π/2 − 0.1) (`symmrl.envs.door.success`); ``sr`` is the percentage of successes;
* ``door_angle``: the hinge angle, rad; ``base_x``: x − x0, m;
* ``terminated_frac``: episodes that ended by a termination, not the time limit;
* ``episodes``, ``mean_length``.

The env reports each of success, angle and x as its per-step increment (0 at reset),
so an episode's sum is the value at its last step. The ``rsi`` rows give 2|X_R − X_L| /
(X_R + X_L) of each metric as a fraction; the ``summary`` row gives the paper's numbers:
``mean_sr`` = (SR_R + SR_L)/2 and ``rsi`` = 2|SR_R − SR_L|/(SR_R + SR_L)·100 (%), and the
same for OOD (``ood_mean_sr``, ``ood_rsi``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from symmrl.envs.protocol import (
    EpisodeRecords,
    EvalProtocol,
    episode_summary,
    mean_over_episodes,
    rsi,
)

__all__ = ["METRICS", "PROTOCOL", "DoorEval", "combine", "conditions", "reduce"]

METRICS = ("eval/success", "eval/door_angle", "eval/base_x")
"""The per-step metrics of `symmrl.envs.door` that the protocol sums (increments)."""


@dataclasses.dataclass(frozen=True)
class DoorEval:
    """door's evaluation settings."""

    ood: bool = True
    """Also evaluate out of distribution: initial roll, pitch, yaw U(±ood_rot_deg)."""
    ood_rot_deg: float = 15.0
    """Half-width of the OOD initial roll, pitch and yaw, degrees (the reference's 15)."""

    def __post_init__(self):
        if not 0.0 <= self.ood_rot_deg <= 90.0:
            raise ValueError(f"ood_rot_deg must be in [0, 90], got {self.ood_rot_deg}")


def conditions(s: DoorEval, run: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Right and left doors in the test settings; with ``ood``, both again with the
    initial orientation randomised."""
    out: dict[str, dict[str, Any]] = {
        side: {"side": side, "test_mode": True} for side in ("right", "left")}
    if s.ood:
        rot = {"randomize_rot": True, "rot_range": math.radians(s.ood_rot_deg)}
        out.update({f"ood_{side}": {**out[side], **rot} for side in ("right", "left")})
    return out


NOTES = {"sr": "NaN: no episode completed", "door_angle": "NaN: no episode completed"}


def reduce(s: DoorEval, rec: EpisodeRecords, idx: Mapping[str, int],
           dt: float) -> dict[str, float]:
    """Per-episode end values averaged over the valid episodes of one side."""
    sums = np.asarray(rec.sums, np.float64)
    # the success increments sum to 0 or 1 exactly; round away float32 noise
    succ = np.rint(sums[..., idx["eval/success"]])
    return {"sr": 100.0 * mean_over_episodes(rec, succ), **episode_summary(rec, {
        "door_angle": sums[..., idx["eval/door_angle"]],
        "base_x": sums[..., idx["eval/base_x"]]})}


def combine(s: DoorEval, per: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """The paper's row: mean SR of the two sides and their RSI in percent (and OOD)."""
    row = {}
    for prefix in ("", "ood_") if s.ood else ("",):
        r, l_ = per[f"{prefix}right"]["sr"], per[f"{prefix}left"]["sr"]
        row[f"{prefix}mean_sr"] = 0.5 * (r + l_)
        row[f"{prefix}rsi"] = 100.0 * rsi(r, l_)
    return {"summary": row}


PROTOCOL = EvalProtocol(
    conditions=conditions, reduce=reduce, metrics=METRICS,
    mirror_pairs=(("right", "left"), ("ood_right", "ood_left")),
    rsi_keys=("sr", "door_angle", "base_x"), settings=DoorEval, notes=NOTES, combine=combine,
    headline=("right/sr", "right/door_angle", "left/sr", "ood_right/sr", "summary/mean_sr",
              "summary/rsi", "summary/ood_mean_sr"))
"""The door task's protocol (`symmrl.envs.registry.TaskSpec`)."""
