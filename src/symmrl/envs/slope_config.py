"""slope settings: `SlopeConfig` (the physics, DR and push settings of
`symmrl.envs.legged.LeggedConfig`, stand_turn's task settings where they mean the same,
and the terrain's) and `SlopeRewards`.

Defaults are the SymmLoco reference values (``c2_walkslope_config.py``, the
``cyber2_walk_slope`` task; its test settings in ``legged_gym/scripts/test.py``). Every
field is an override key of ``make("slope", ...)``, a YAML ``env:`` section and ``--env
KEY=VALUE``; the docstrings are the ``--help`` text.
"""

from __future__ import annotations

import dataclasses
import math

from symmrl.envs import slope_terrain as terrain
from symmrl.envs.legged.config import LeggedConfig
from symmrl.envs.robots.base import DRConfig
from symmrl.envs.robots.cyberdog2 import CYBERDOG2
from symmrl.envs.stand_turn_config import StandTurnRewards

__all__ = ["SLOPE_DR", "SlopeConfig", "SlopeRewards"]

TERRAIN_FRICTION = 0.4
"""The terrain's friction (``terrain.static_friction``; stand_turn's plane has 0.2)."""
SLOPE_DR = dataclasses.replace(CYBERDOG2.dr, floor_friction=TERRAIN_FRICTION)
"""CyberDog2's DR ranges on the slope's terrain."""


@dataclasses.dataclass(frozen=True)
class SlopeRewards(StandTurnRewards):
    """stand_turn's reward terms and scales, with the slope's tracking scales; heights
    are above the terrain (`symmrl.envs.slope_terrain.sampled_height`)."""

    tracking_lin_vel: float = 1.2
    """exp(−|v_cmd − v_yaw|²/0.05), gated by upright and rear height above the terrain"""
    tracking_ang_vel: float = 0.5
    """exp(−(heading error/π)²/0.05), gated likewise"""


@dataclasses.dataclass(frozen=True)
class SlopeConfig(LeggedConfig):
    """slope settings; defaults are the SymmLoco reference values."""

    dr: DRConfig = SLOPE_DR
    """domain-randomization ranges (CyberDog2's, terrain friction 0.4)"""
    episode_length: int = 1000
    """policy steps per episode (20 s); timeout = truncation"""
    history_length: int = 3
    """stacked actor frames"""
    eval_level: int | None = None
    """test mode: every env at this level, vx = eval_vx, heading = initial (re-set to the
    current heading every resample_steps), no y jitter; curricula and pushes off, obs noise
    on and the trunk COM offset 0 (the reference's test.py)"""
    eval_vx: float = 0.3
    """test mode: the vx command, m/s"""
    init_clock: float = 0.0
    """gait clock (phase in [0, 1)) at every episode start; the reference's 0. The
    mirror image of phase g is g + 0.5"""
    curriculum: bool = True
    """reward and command curricula (as stand_turn's)"""
    cl_init: float = 0.6
    """initial factor of the negative reward scales"""
    cl_step: float = 0.2
    """reward-curriculum increment"""
    widen_vy: bool = False
    """command curriculum widens vy too (reference quirk)"""
    heading_range: float = 0.1 * math.pi
    """heading command = current + U(±this), rad"""
    vx_range: tuple[float, float] = (0.15, 0.3)
    """initial vx command range, m/s; draws are rounded to 0.1 ({0.2, 0.3})"""
    max_curriculum: float = 1.0
    """command-curriculum limit of |vx|, |vy|"""
    resample_steps: int = 500
    """command resampling period, steps (10 s)"""
    upright_vec: tuple[float, float, float] = (0.4, 0.0, 1.0)
    """target body x-axis"""
    base_z: float = 0.18
    """initial base height, m (sit pose)"""
    terrain_curriculum: bool = True
    """level curriculum at each reset: up if the robot got > promote_distance from its
    spawn, down if less than |cmd|·T/2 (T the episode's time limit) after > demote_steps"""
    init_level_max: int = 2
    """initial level U{0, ..., this} (max_init_terrain_level)"""
    promote_distance: float = 1.5
    """distance from the spawn that promotes, m"""
    demote_steps: int = 100
    """an episode shorter than this many steps is never demoted"""
    spawn_y_range: float = 2.0
    """spawn y = tile centre + U(±this) in training, m (0 in test mode)"""
    reward_scales: SlopeRewards = SlopeRewards()
    """reward scales (reward_scales.<term>=...)"""

    def __post_init__(self):
        super().__post_init__()
        levels = tuple(range(terrain.NUM_LEVELS))
        if self.eval_level is not None and self.eval_level not in levels:
            raise ValueError(f"eval_level must be None or one of {levels}, got "
                             f"{self.eval_level!r}")
        if self.init_level_max not in levels:
            raise ValueError(f"init_level_max must be one of {levels}, got "
                             f"{self.init_level_max!r}")
        if not self.vx_range[0] <= self.vx_range[1]:
            raise ValueError(f"vx_range must be (low, high) with low <= high, got "
                             f"{self.vx_range!r}")
