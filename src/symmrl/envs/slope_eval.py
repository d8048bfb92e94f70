"""slope's eval protocol: walking up the top level at 0.3 m/s, and the symmetry index
between mirrored starts (SymmLoco ``legged_gym/scripts/test.py`` and
``c2_walkslope_env.py``'s ``collect_test_stats``; the paper's slope claims).

The policy acts deterministically in the test mode ``eval_level = level`` (every env on
that level, half of them on flat columns as in the reference; vx = ``vx``, heading =
the initial one; no y jitter, pushes or curricula; the trunk COM offset 0 while the
other DR and the obs noise stay on, as the reference's ``test.py``). The ``mirrored``
condition starts at gait phase 0.5, the mirror image of ``original``'s 0 (the clock's
mirror is a half-period shift, docs/deviations.md §26), so the two start distributions
are mirror images and their RSI measures the policy. Per complete episode:

* ``success``: 1 if x − x0 > 1 m at the episode's end (the reference's);
* ``distance``: x − x0 at the end, m;
* ``vel_error``: mean over the steps of |v_x − vx_cmd|, v_x the base velocity in the
  yaw frame (the paper's "walks at 0.25 m/s ... more accurately");
* ``speed``: mean v_x, m/s;
* ``energy_per_m``: Σ_t Σ_j τ·q̇·dt / (x − x0), with the last substep's torque (the
  reference's signed "energy per distance", J/m); ``pos_energy_per_m``: the same with
  [τ·q̇]⁺, the positive work;
* ``survival_s``: the episode's length, s; ``terminated_frac``: episodes that ended by
  a termination (a fall), not the time limit;
* ``episodes``, ``mean_length``: how many were counted, and their mean length in steps.

Metrics are averaged over episodes (the energies too: the mean of per-episode ratios,
as the reference); RSI = 2|X_b − X_a|/(X_b + X_a) compares the two starts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from symmrl.envs.protocol import EpisodeRecords, EvalProtocol, episode_summary, mirrored_clock

__all__ = ["METRICS", "PROTOCOL", "SlopeEval", "conditions", "reduce"]

METRICS = ("eval/dx", "eval/speed", "eval/vel_error", "eval/power", "eval/power_pos")
"""The per-step metrics of `symmrl.envs.slope` that the protocol sums."""
LEVELS = tuple(range(6))


@dataclasses.dataclass(frozen=True)
class SlopeEval:
    """slope's evaluation settings."""

    level: int = 5
    """Terrain level of every env (5: rise/run 0.2, 11.3°; half the columns are flat)."""
    vx: float = 0.3
    """Commanded forward speed, m/s."""
    mirrored_start: bool = True
    """Start the mirrored condition at gait phase 0.5, the mirror image of the original's
    0 (False: both at the reference's phase 0, which is not a mirror pair)."""

    def __post_init__(self):
        if self.level not in LEVELS:
            raise ValueError(f"level must be one of {LEVELS}, got {self.level!r}")


def conditions(s: SlopeEval, run: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The original start and its mirror image (at the mirrored gait phase)."""
    base: dict[str, Any] = {"eval_level": s.level, "eval_vx": s.vx}
    mirrored = dict(base)
    if s.mirrored_start:
        mirrored["init_clock"] = mirrored_clock(run)
    return {"original": base, "mirrored": mirrored}


NOTES = {
    "energy_per_m": "NaN: no counted episode completed; large where an episode hardly "
                    "moved (the reference divides by x - x0)",
}


def reduce(s: SlopeEval, rec: EpisodeRecords, idx: Mapping[str, int],
           dt: float) -> dict[str, float]:
    """Per-episode metrics averaged over the valid episodes of one condition."""
    sums = np.asarray(rec.sums, np.float64)
    steps = np.asarray(rec.steps, np.float64)
    dist = sums[..., idx["eval/dx"]]
    with np.errstate(divide="ignore", invalid="ignore"):
        return episode_summary(rec, {
            "success": (dist > 1.0).astype(np.float64),
            "distance": dist,
            "vel_error": sums[..., idx["eval/vel_error"]] / steps,
            "speed": sums[..., idx["eval/speed"]] / steps,
            "energy_per_m": sums[..., idx["eval/power"]] * dt / dist,
            "pos_energy_per_m": sums[..., idx["eval/power_pos"]] * dt / dist,
            "survival_s": steps * dt,
        })


PROTOCOL = EvalProtocol(
    conditions=conditions, reduce=reduce, metrics=METRICS,
    mirror_pairs=(("original", "mirrored"),),
    rsi_keys=("vel_error", "distance", "success", "pos_energy_per_m"), settings=SlopeEval,
    notes=NOTES, headline=("original/vel_error", "original/success", "original/survival_s",
                           "mirrored/vel_error", "rsi/vel_error"))
