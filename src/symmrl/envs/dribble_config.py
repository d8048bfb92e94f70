"""dribble settings: `DribbleConfig` (the physics and DR settings of
`symmrl.envs.legged.LeggedConfig`, and the task's own) and its `DribbleRewards`.

Defaults are the SymmLoco reference values (branch ``dribbling``,
``dribblebot/scripts/train_dribbling.py`` on top of ``go1_config.py`` and
``legged_robot_config.py``). Every field is an override key of ``make("dribble", ...)``,
a YAML ``env:`` section and ``--env KEY=VALUE``; the docstrings are the ``--help`` text.
"""

from __future__ import annotations

import dataclasses
import math

from symmrl.envs.legged.config import LeggedConfig
from symmrl.envs.robots.base import DRConfig
from symmrl.envs.robots.go1 import BASE_HEIGHT, GO1, GROUND_FRICTION

__all__ = ["DribbleConfig", "DribbleRewards"]


@dataclasses.dataclass(frozen=True)
class DribbleRewards:
    """Reward scales (each term × scale × dt; combined as r = P·exp(N/sigma_rew_neg),
    `symmrl.envs.dribble.ji22`). The reference's values."""

    orientation: float = -5.0
    """Σ g_xy² of the projected gravity"""
    torques: float = -1e-4
    """Στ² (last substep)"""
    dof_vel: float = -1e-4
    """Σq̇²"""
    dof_acc: float = -2.5e-7
    """Σ(Δq̇/dt)²"""
    collision: float = -5.0
    """thighs and calves with |F| > 0.1 N"""
    action_rate: float = -0.01
    """Σ(a − a_prev)²"""
    tracking_contacts_shaped_force: float = 4.0
    """−¼Σ(1 − C_i)(1 − exp(−F_i²/σ_F)): foot forces in the gait's swing (values ≤ 0)"""
    tracking_contacts_shaped_vel: float = 4.0
    """−¼Σ C_i(1 − exp(−v_i²/σ_v)): foot speeds in the gait's stance (values ≤ 0)"""
    dof_pos_limits: float = -10.0
    """distance outside 90 % of the joint ranges"""
    dof_pos: float = -0.05
    """Σ(q − q0)²"""
    action_smoothness_1: float = -0.1
    """Σ(target − target_prev)² of the applied joint targets (from the 2nd step)"""
    action_smoothness_2: float = -0.1
    """Σ(target − 2 target_prev + target_prev2)² (from the 3rd step)"""
    dribbling_robot_ball_vel: float = 0.5
    """max over the front shoulders of exp(−relu(|cmd| − d̂·v_shoulder)²)"""
    dribbling_robot_ball_pos: float = 4.0
    """max over the front shoulders of exp(−4|p_ball − p_shoulder|²) (observed ball)"""
    dribbling_ball_vel: float = 4.0
    """exp(−|cmd − v_ball,xy|²/(2 tracking_sigma))"""
    dribbling_robot_ball_yaw: float = 0.0
    """exp(−2[(1 − d̂·ĉ) + (1 − d̂·ψ̂)]): robot→ball along the command and the heading.
    The reference's config says 4.0, but its term is NaN for a zeroed command (0/0), and
    a NaN batch sum puts the term in neither P nor N, so it trained without it
    (docs/deviations.md §38); 4.0 gives the term as the config meant it"""
    dribbling_ball_vel_norm: float = 4.0
    """exp(−2(|cmd| − |v_ball,xy|)²)"""
    dribbling_ball_vel_angle: float = 4.0
    """1 − wrap(∠cmd − ∠v_ball)²/π²"""


@dataclasses.dataclass(frozen=True)
class DribbleConfig(LeggedConfig):
    """dribble settings; defaults are the SymmLoco reference values."""

    dr: DRConfig = GO1.dr
    """domain-randomization ranges of the robot (Go1's: payload, motor strength, offsets)"""
    push: bool = False
    """push the robot every push_interval steps, v_xy += U(±push_vel) (off in the
    reference's dribbling; the ball is not pushed)"""
    episode_length: int = 2000
    """policy steps per episode (40 s); timeout = truncation"""
    history_length: int = 15
    """stacked actor frames"""
    history_reset: bool = True
    """zero the frame history at an episode start; False: the reference's HistoryWrapper
    quirk, which never clears it (the new episode's frames follow the old ones)"""
    resample_steps: int = 350
    """command resampling period, steps (7 s)"""
    vel_range: float = 1.5
    """commanded world-frame ball velocity vx, vy ~ U(±this), m/s"""
    min_vel: float = 0.2
    """commands with |v| below this are zeroed"""
    cmd_vy_sign: int = 0
    """0: vy ~ U(±vel_range) (training); +1 / −1: vy = ±|vy|, the eval protocol's left and
    right command sets, mirror images of each other"""
    eval_cmd: tuple[float, float] | None = None
    """test mode: a fixed commanded (vx, vy) for every env and the whole episode (never
    resampled, not zeroed); None: sampled"""
    init_clock: float = 0.0
    """gait index (clock phase in [0, 1)) at every episode start; the reference's 0. The
    mirror image of phase g is g + 0.5"""
    body_height_range: float = 0.05
    """body-height command ~ U(±this), m (observed only)"""
    stance_width_range: tuple[float, float] = (0.0, 0.1)
    """stance-width command range (observed only)"""
    stance_length_range: tuple[float, float] = (0.0, 0.1)
    """stance-length command range (observed only)"""
    aux_range: tuple[float, float] = (0.0, 0.01)
    """the 15th command (aux reward coefficient, observed only)"""
    gait_frequency: float = 3.0
    """gait frequency command, Hz"""
    gait_phase: float = 0.5
    """gait phase command (0.5: trot)"""
    gait_offset: float = 0.0
    """gait offset command"""
    gait_bound: float = 0.0
    """gait bound command"""
    gait_duration: float = 0.5
    """stance fraction of the gait cycle"""
    footswing_height: float = 0.09
    """footswing-height command, m (observed only)"""
    kappa_gait: float = 0.07
    """std of the normal CDFs that smooth the desired contact states"""
    gait_force_sigma: float = 100.0
    """σ_F of tracking_contacts_shaped_force, N²"""
    gait_vel_sigma: float = 10.0
    """σ_v of tracking_contacts_shaped_vel, m²/s²"""
    tracking_sigma: float = 0.25
    """dribbling_ball_vel = exp(−err²/(2 this))"""
    soft_dof_pos_limit: float = 0.9
    """fraction of each joint range outside which dof_pos_limits counts"""
    sigma_rew_neg: float = 0.02
    """r = P·exp(N / this)"""
    terminal_height: float = 0.2
    """terminate when the base is below this, m"""
    base_z: float = BASE_HEIGHT
    """initial base height, m"""
    joint_scale_range: tuple[float, float] = (0.5, 1.5)
    """reset joints q = q0·U(range)"""
    xy_range: float = 0.2
    """reset base x, y ~ U(±this), m"""
    yaw_range: float = math.pi
    """reset yaw ~ U(±this), rad"""
    root_vel_range: float = 0.5
    """reset root linear and angular velocities ~ U(±this)"""
    ball_height: float = 0.5
    """reset ball height, m, before the offset below"""
    ball_pos_range: tuple[float, float, float] = (1.0, 1.0, 0.2)
    """reset ball position offset ~ U(±this), m"""
    ball_vel_range: tuple[float, float, float] = (0.5, 0.5, 0.3)
    """reset ball velocity ~ U(±this), m/s"""
    ball_mass_factor: tuple[float, float] = (0.5, 0.8)
    """ball mass = 0.318 kg × U(range), per env at creation"""
    ball_drag_range: tuple[float, float] = (0.1, 0.8)
    """ball drag coefficient d (force −d v² sign(v) on x, y), per env"""
    drag_resample_steps: int = 750
    """every env redraws its drag when the global step count is a multiple of this (15 s)"""
    ball_pos_reset_prob: float = 2e-4
    """per step: the ball jumps by U(±ball_pos_reset_range)"""
    ball_pos_reset_range: tuple[float, float, float] = (1.0, 1.0, 0.0)
    """the jump's range, m"""
    ball_vel_reset_prob: float = 8e-4
    """per step: the ball's velocity is set to U(±ball_vel_reset_range)"""
    ball_vel_reset_range: tuple[float, float, float] = (0.3, 0.3, 0.3)
    """the new velocity's range, m/s"""
    ball_obs_prob: float = 0.7
    """per step, the observed ball position updates with this probability (else stale)"""
    ground_friction: tuple[float, float] = GROUND_FRICTION
    """ground (tile) friction ~ U(range), per tile, drawn at every reset; the floor gets
    PhysX's average of the robot's and the tile's under the trunk, the ball's contact
    that of the ball's (the robot's 1.0) and the tile's under the ball"""
    ground_restitution: tuple[float, float] = (0.0, 1.0)
    """ground (tile) restitution ~ U(range), per tile, drawn at every reset (the
    reference's); the ball-floor contact bounces with PhysX's average of the ball's and
    the tile's under the ball (`symmrl.envs.dribble_bounce`)"""
    ball_restitution: float = 0.0
    """the ball's own restitution (the reference's: Isaac Gym's default material, 0)"""
    restitution: bool = True
    """model the ball's bounce (the reference's restitution); False: the ball-floor
    contact is inelastic, MuJoCo's default solref (0.02, 1), as before it was modelled"""
    ground_tiles: int = 21
    """tiles per side of the ground's square grid (odd: the spawn is the centre of the
    middle tile, and the grid mirrors into itself); the reference's 20 x 20; 1: one
    friction per episode"""
    tile_size: float = 5.0
    """tile side, m (beyond the grid the edge tiles extend)"""
    border: bool = True
    """the reference's border (``num_border_boxes = 5``): its terrain is ``spawn_tiles`` x
    ``spawn_tiles`` tiles ringed by 5 rings of friction ``border_friction``, and a robot
    spawns on one of the inner tiles; each reset draws that tile, and every tile of the
    grid outside the inner square takes ``border_friction``: the rings and, beyond them,
    where the reference's terrain ends (with DR on; False: every tile drawn)"""
    spawn_tiles: int = 10
    """the side of the inner square of tiles the robot spawns on (the reference's 20 − 2·5)"""
    border_friction: float = 3.0
    """the friction of the border tiles (the reference's ``tm_box_terrain.py``); their
    restitution is drawn as every tile's"""
    motor_resample_steps: int = 300
    """motor strength and offsets are redrawn every this many steps of an episode (6 s)"""
    reward_scales: DribbleRewards = DribbleRewards()
    """reward scales (reward_scales.<term>=...)"""

    def __post_init__(self):
        super().__post_init__()
        if self.cmd_vy_sign not in (-1, 0, 1):
            raise ValueError(f"cmd_vy_sign must be one of (-1, 0, 1), got {self.cmd_vy_sign!r}")
        if not 0.0 <= self.init_clock < 1.0:
            raise ValueError(f"init_clock must lie in [0, 1), got {self.init_clock!r}")
        if not (isinstance(self.ground_tiles, int) and self.ground_tiles >= 1
                and self.ground_tiles % 2 == 1):
            raise ValueError(f"ground_tiles must be an odd positive int (1: one tile), got "
                             f"{self.ground_tiles!r}")
        lo, hi = self.ground_restitution
        if not 0.0 <= lo <= hi <= 1.0 or not 0.0 <= self.ball_restitution <= 1.0:
            raise ValueError("ground_restitution must be a range within [0, 1] and "
                             "ball_restitution within [0, 1], got "
                             f"{self.ground_restitution!r}, {self.ball_restitution!r}")
        if not (isinstance(self.spawn_tiles, int) and self.spawn_tiles >= 1):
            raise ValueError(f"spawn_tiles must be an int >= 1, got {self.spawn_tiles!r}")
        if not self.tile_size > 0:
            raise ValueError(f"tile_size must be > 0, got {self.tile_size!r}")
        if self.eval_cmd is not None and len(self.eval_cmd) != 2:
            raise ValueError(f"eval_cmd must be None or (vx, vy), got {self.eval_cmd!r}")
