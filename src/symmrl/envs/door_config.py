"""door settings: `DoorConfig` (the physics, DR and push settings of
`symmrl.envs.legged.LeggedConfig`, and the task's own) and its `DoorRewards`.

Defaults are the SymmLoco reference values (``legged_gym/envs/cyberdog2/
c2_pushdoor_config.py``). Every field is an override key of ``make("door", ...)``, a YAML
``env:`` section and ``--env KEY=VALUE`` (``--env side=both``); the docstrings are the
``--help`` text.
"""

from __future__ import annotations

import dataclasses
import math

from symmrl.envs.legged.config import LeggedConfig
from symmrl.envs.robots.base import DRConfig
from symmrl.envs.robots.cyberdog2 import CYBERDOG2, SIT_BASE_HEIGHT

__all__ = ["SIDES", "DoorConfig", "DoorRewards"]

SIDES = ("right", "left", "both")
"""Door sides: hinge on the robot's +y side ("right", the reference's default), on its
−y side ("left", the mirror image), or either, drawn per episode with p = 1/2 ("both")."""


@dataclasses.dataclass(frozen=True)
class DoorRewards:
    """Reward scales: each term × scale × dt, summed, clipped at ≥ 0; the negative
    scales follow the reward curriculum (× cl). The reference's values."""

    feet_slip: float = -0.4
    """Σ over feet below 3 cm of |v_xy|² + (ω_z/π)²"""
    feet_clearance_cmd_linear: float = -300.0
    """rear feet tracking 0.05 relu(±sin 2πφ) + 0.02 m (RL +, RR −; t > 30)"""
    collision: float = -2.0
    """penalised bodies in contact (t > 30)"""
    torque_limits: float = -0.01
    """Σ relu(|τ| − 6 N m)"""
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
    """clip((z − 0.15)/0.27, 0, 1), absolute base height"""
    foot_shift: float = -50.0
    """feet drifting from their first positions while t < 30"""
    only_move_forward: float = 3.0
    """exp(−|v_world − (0.5, 0, 0)|²/0.05) while z > 0.35 and t > 80"""
    face_forward: float = -0.1
    """1 − cos(heading)"""
    not_too_upright: float = -0.4
    """1 when the body x-axis is within 0.05 rad of vertical"""


@dataclasses.dataclass(frozen=True)
class DoorConfig(LeggedConfig):
    """door settings; defaults are the SymmLoco reference values."""

    dr: DRConfig = CYBERDOG2.dr
    """domain-randomization ranges (CyberDog2's); the door's own ranges are below"""
    side: str = "right"
    """door side: 'right' (hinge on the robot's +y side, the reference's default), 'left'
    (the mirror image) or 'both' (each episode draws its side with p = 1/2)"""
    episode_length: int = 1000
    """policy steps per episode (20 s); timeout = truncation"""
    history_length: int = 5
    """stacked actor frames"""
    door_dx: tuple[float, float] = (0.4, 0.6)
    """door placement: root x − robot x ~ U(range), m, per episode"""
    door_dy: tuple[float, float] = (-0.2, 0.2)
    """door placement: root y − (robot y ± 0.45) ~ U(range), m, per episode"""
    door_density: tuple[float, float] = (200.0, 250.0)
    """panel density ~ U(range), kg/m³, per env (panel mass 25.2-31.5 kg)"""
    door_damping: tuple[float, float] = (0.01, 0.05)
    """hinge damping ~ U(range), N m s/rad, per env"""
    door_friction: tuple[float, float] = (0.005, 0.02)
    """hinge friction (MuJoCo frictionloss) ~ U(range), N m, per env"""
    door_init_angle: tuple[float, float] = (0.0, 0.2)
    """initial hinge angle ~ U(range), rad, per episode"""
    randomize_rot: bool = False
    """initial roll, pitch, yaw ~ U(±rot_range) (the reference's randomize_rot; the OOD
    evaluation turns it on)"""
    rot_range: float = 15.0 * math.pi / 180.0
    """half-width of the initial roll, pitch and yaw with randomize_rot, rad"""
    test_mode: bool = False
    """the reference's test.py settings: no pushes, no curricula (final reward scales),
    trunk COM offset 0"""
    curriculum: bool = True
    """reward curriculum"""
    cl_init: float = 0.4
    """initial factor of the negative reward scales"""
    cl_step: float = 0.2
    """reward-curriculum increment"""
    upright_vec: tuple[float, float, float] = (0.2, 0.0, 1.0)
    """target body x-axis"""
    desired_vel_x: float = 0.5
    """only_move_forward's target world velocity along x, m/s"""
    before_move_forward_steps: int = 80
    """only_move_forward is 0 for t ≤ this; hand_down ends episodes only after it"""
    too_upright_threshold: float = 0.05
    """not_too_upright: angle between the body x-axis and world z below this, rad"""
    hand_down_height: float = 0.02
    """hand_down: a front foot centre below this (t > before_move_forward_steps) ends the
    episode, m"""
    base_z: float = SIT_BASE_HEIGHT
    """initial base height, m (the sit pose)"""
    reward_scales: DoorRewards = DoorRewards()
    """reward scales (reward_scales.<term>=...)"""

    def __post_init__(self):
        super().__post_init__()
        if self.side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {self.side!r}")
        for name in ("door_dx", "door_dy", "door_density", "door_damping", "door_friction",
                     "door_init_angle"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"{name} must be a range (low, high) with low <= high, "
                                 f"got {(lo, hi)}")
        if self.door_density[0] <= 0:
            raise ValueError(f"door_density must be positive, got {self.door_density}")
        lo, hi = self.door_init_angle
        if lo < 0 or hi > math.pi / 2:
            raise ValueError(f"door_init_angle must lie in the hinge range [0, pi/2], got "
                             f"{(lo, hi)}")
