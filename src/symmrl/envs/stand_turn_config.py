"""stand_turn settings: `StandTurnConfig` (the physics, DR and push settings of
`symmrl.envs.legged.LeggedConfig`, and the task's own) and its `StandTurnRewards`.

Defaults are the SymmLoco reference values (``cyber2_stand_dance_config.py``). Every
field is an override key of ``make("stand_turn", ...)``, a YAML ``env:`` section and
``--env KEY=VALUE`` (``--env reward_scales.upright=2.0``); the docstrings are the
``--help`` text.
"""

from __future__ import annotations

import dataclasses
import math

from symmrl.envs.legged.config import LeggedConfig
from symmrl.envs.robots.base import DRConfig
from symmrl.envs.robots.cyberdog2 import CYBERDOG2, SIT_BASE_HEIGHT

__all__ = ["StandTurnConfig", "StandTurnRewards"]


@dataclasses.dataclass(frozen=True)
class StandTurnRewards:
    """Reward scales: each term × scale × dt, summed, clipped at ≥ 0; the negative
    scales follow the reward curriculum (× cl). The reference's values."""

    feet_slip: float = -0.4
    """Σ over feet below 3 cm of |v_xy|² + (ω_z/π)²"""
    feet_clearance_cmd_linear: float = -300.0
    """rear-foot swing-height tracking of the gait clock (t > 30)"""
    collision: float = -2.0
    """penalised bodies in contact (t > 30)"""
    torque_limits: float = -0.01
    """Σ relu(|τ| − 6 N m)"""
    tracking_lin_vel: float = 0.6
    """exp(−|v_cmd − v_yaw|²/0.05), gated by upright and rear height"""
    tracking_ang_vel: float = 0.25
    """exp(−(heading error/π)²/0.05), gated likewise"""
    rear_air: float = -0.5
    """both rear feet unloaded, or a rear calf loaded while its foot is not"""
    action_rate: float = -0.03
    """|a − a_prev|²"""
    action_q_diff: float = -1.0
    """|target − q|² while t ≤ 30"""
    dof_vel: float = -1e-4
    """|q̇|²"""
    dof_acc: float = -2.5e-7
    """|Δq̇/dt|²"""
    dof_pos_limits: float = -10.0
    """distance outside 95 % of the joint ranges"""
    upright: float = 1.0
    """(cos/2 + 1/2)² of the body x-axis to the yaw-rotated upright_vec"""
    lift_up_linear: float = 0.5
    """clip((z − 0.15)/0.27, 0, 1)"""
    foot_shift: float = -50.0
    """feet drifting from their first positions while t < 30"""


@dataclasses.dataclass(frozen=True)
class StandTurnConfig(LeggedConfig):
    """stand_turn settings; defaults are the SymmLoco reference values."""

    dr: DRConfig = CYBERDOG2.dr
    """domain-randomization ranges (CyberDog2's)"""
    episode_length: int = 1000
    """policy steps per episode (20 s); timeout = truncation"""
    history_length: int = 3
    """stacked actor frames"""
    eval_turn: float | None = None
    """test mode: vx = vy = 0, heading = initial + this, never resampled; curricula and
    pushes off"""
    init_clock: float = 0.0
    """gait clock (phase in [0, 1)) at every episode start; the reference's 0. The
    mirror image of phase g is g + 0.5"""
    curriculum: bool = True
    """reward and command curricula"""
    cl_init: float = 0.6
    """initial factor of the negative reward scales"""
    cl_step: float = 0.2
    """reward-curriculum increment"""
    widen_vy: bool = False
    """command curriculum widens vy too (reference quirk)"""
    heading_range: float = math.pi / 2
    """heading command = current + U(±this), rad"""
    vx_range: float = 0.3
    """initial |vx| command range, m/s"""
    max_curriculum: float = 1.0
    """command-curriculum limit of |vx|, |vy|"""
    resample_steps: int = 500
    """command resampling period, steps (10 s)"""
    upright_vec: tuple[float, float, float] = (0.2, 0.0, 1.0)
    """target body x-axis"""
    base_z: float = SIT_BASE_HEIGHT
    """initial base height, m (the sit pose)"""
    reward_scales: StandTurnRewards = StandTurnRewards()
    """reward scales (reward_scales.<term>=...)"""
