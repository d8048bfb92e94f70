"""stand_turn's evaluation protocol (the paper's Table: heading error, CoT, their RSI).

The policy acts deterministically in the test mode ``eval_turn = ±π/2`` (vx = vy = 0,
heading = initial ± π/2, no pushes, no curricula); left is +π/2 (counter-clockwise),
right −π/2. The right turns start at gait phase 0.5, the mirror image of the left
turns' 0: the gait clock's mirror is a half-period shift, so with both sides at phase 0
(the reference) the two sides are not mirror images and even an exactly equivariant
policy shows a left/right difference (docs/deviations.md §26). Per complete episode:

* ``heading_error`` (rad): mean of |wrap(h_cmd − h)| over the steps at t ≥ settle_s
  (default 5 s: the turn itself takes about 2 s, so this is the steady-state error);
* ``heading_error_all``: the same over the whole episode, the turn included;
* ``cot``: Σ_t pos_power / Σ_t |v_xy|, where pos_power is Σ_substeps Σ_joints [τ·q̇]⁺
  (the paper's "J·s/m");
* ``upright_frac``: mean of the upright flag (upright cosine > 0.9);
* ``terminated_frac``: episodes that ended by a termination (a fall), not the time limit.

The paper gives no code for its heading error; its 0.254 rad is compared with
``heading_error`` (a tracking error after the commanded turn, as a heading controller's
error is normally quoted) and ``heading_error_all`` is reported beside it.
"""

from __future__ import annotations

import math

import numpy as np

from symmrl.evaluation import EpisodeRecords, EvalProtocol

METRICS = ("eval/heading_error", "eval/pos_power", "eval/speed_xy", "eval/upright")

NOTES = {
    "heading_error": "NaN: no counted episode lasted past settle_s (all fell earlier), "
                     "or no episode completed",
    "cot": "NaN: no counted episode completed",
}


def reduce(rec: EpisodeRecords, idx: dict[str, int], dt: float) -> dict[str, float]:
    """Per-episode metrics averaged over the valid episodes of one side."""
    sums, settled = np.asarray(rec.sums, np.float64), np.asarray(rec.settled, np.float64)
    steps = np.asarray(rec.steps, np.float64)
    n_set = np.asarray(rec.settled_steps, np.float64)
    valid = np.asarray(rec.valid) > 0
    he = idx["eval/heading_error"]
    with np.errstate(divide="ignore", invalid="ignore"):
        per = {
            "heading_error": np.where(n_set > 0, settled[..., he] / n_set, np.nan),
            "heading_error_all": sums[..., he] / steps,
            "cot": sums[..., idx["eval/pos_power"]]
            / np.maximum(sums[..., idx["eval/speed_xy"]], 1e-9),
            "upright_frac": sums[..., idx["eval/upright"]] / steps,
            "terminated_frac": np.asarray(rec.terminated, np.float64),
        }
    out = {}
    for k, v in per.items():
        ok = valid & np.isfinite(v)
        out[k] = float(v[ok].mean()) if ok.any() else math.nan
    out["episodes"] = float(valid.sum())
    out["mean_length"] = float(steps[valid].mean()) if valid.any() else math.nan
    return out


def eval_protocol(turn: float = math.pi / 2, mirrored_start: bool = True,
                  init_clock: float = 0.0) -> EvalProtocol:
    """Left (+turn) and right (−turn) turns, the right at the mirrored gait phase."""
    right_clock = (init_clock + 0.5) % 1.0 if mirrored_start else init_clock
    return EvalProtocol(
        conditions={"left": {"eval_turn": turn, "init_clock": init_clock},
                    "right": {"eval_turn": -turn, "init_clock": right_clock}},
        metrics=METRICS, reduce=reduce, mirror_pairs=(("left", "right"),),
        rsi_keys=("heading_error", "heading_error_all", "cot"), settle_s=5.0, notes=NOTES)
