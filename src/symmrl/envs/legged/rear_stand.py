"""What SymmLoco's three CyberDog2 tasks share: stand_turn, slope and door, in each of
which the robot rises from the sit pose onto its rear legs.

The reference runs one code base for them (``legged_gym/envs/cyberdog2/``: the
``cyber2_stand_dance``, ``cyber2_walk_slope`` and ``cyber2_push_door`` tasks on top of
``legged_gym/envs/base/legged_robot.py``), and the same pieces are here once:

* `PRIVILEGED_TERMS` / `privileged`: the critic's base velocities and DR parameters,
  scaled as the reference's privileged observation;
* `info_terms`: the info entries the shared terms read (the last action and joint
  velocities, the feet's first positions, contact flags);
* `RearStand`: an env's contact rows and joint limits, and from them those entries at
  a reset and a step, the shared terminations and the shared reward terms;
* `reward_curriculum`: the reward curriculum's batch update.

Each task keeps its own differences explicit: its contact bodies, its further
terminations and reward terms, and the height its ``lift_up_linear`` reads (door: the
absolute base height; stand_turn and slope: above the terrain under the rear feet).
The shared terms are listed in docs/door.md and docs/interfaces.md.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs import rewards as rw
from symmrl.envs.base import State
from symmrl.envs.info_spec import InfoTerm, RowsCols
from symmrl.envs.legged.geometry import quat_rotate_inv
from symmrl.envs.robots.base import Robot
from symmrl.metrics import EPISODE_END
from symmrl.symmetry import (
    Term,
    axial_vector,
    invariant,
    polar_vector,
    quadruped_legs,
)

PRIVILEGED_TERMS = (
    Term("base_lin_vel", polar_vector(), "base velocity, body frame, ×2"),
    Term("base_ang_vel", axial_vector(), "base angular velocity, body frame, ×0.25"),
    Term("friction", invariant(1), "robot friction μ − 2"),
    Term("restitution", invariant(1), "(e − 0.2)/0.2 (observed only)"),
    Term("joint_friction", quadruped_legs(3), "(frictionloss − 0.055)/0.025"),
    Term("com", polar_vector(), "base COM offset / (0.01, 1e-5, 0.01)"),
    Term("mass", invariant(1), "base mass offset / 0.5"),
)
"""The first critic extras of the three tasks, in the reference's order (the contact
flags, each task's own bodies, follow them)."""
RAISED = 0.1
"""N: a contact flag is set above this force (``|F| > 0.1``)."""
TOUCH = 1.0
"""N: a terminating or allowed-initial contact is one above this force."""
ALLOW_STEPS = 30
"""The reference's ``allow_contact_steps``: the first steps in which the robot stands
up (allowed contacts, the stand_air and abrupt checks, action_q_diff, foot_shift)."""


def privileged(data, dr: dict) -> dict[str, jax.Array]:
    """The values of `PRIVILEGED_TERMS` from ``data`` (qpos, qvel) and the env's DR
    parameters ``dr`` (``info["dr"]``)."""
    quat = data.qpos[3:7]
    return {
        "base_lin_vel": quat_rotate_inv(quat, data.qvel[0:3]) * 2.0,
        "base_ang_vel": data.qvel[3:6] * 0.25,
        "friction": (dr["friction"] - 2.0)[None],
        "restitution": ((dr["restitution"] - 0.2) / 0.2)[None],
        "joint_friction": (dr["frictionloss"] - 0.055) / 0.025,
        "com": dr["com"] / jnp.array([0.01, 1e-5, 0.01]),
        "mass": (dr["base_mass"] / 0.5)[None],
    }


def info_terms(robot: Robot, contacts: Term) -> tuple[InfoTerm, ...]:
    """The info entries `RearStand` keeps, with their mirrors; ``contacts``: the task's
    contact-flag observation term (its representation is the entry's)."""
    nj, nl = robot.num_joints, len(robot.legs)
    return (
        InfoTerm("last_action", robot.joint_rep, f"[{nj}] previous action"),
        InfoTerm("last_qvel", robot.joint_rep, f"[{nj}] previous joint velocities"),
        InfoTerm("feet_init", RowsCols(robot.leg_rep, polar_vector()),
                 f"[{nl}, 3] foot positions at t = 1"),
        InfoTerm("contacts", contacts.rep, f"[{contacts.size}] contact flags"),
    )


def reward_curriculum(state: State, cl_step: float) -> tuple[jax.Array, jax.Array]:
    """``(cl, done)``: the reward curriculum's new factor from a batched state (leaves
    ``[B, ...]``, ``info["shared"]`` replicated; `rewards.update_reward_curriculum`) and
    the ``[B]`` float flags of the episodes that ended."""
    sh = state.info["shared"]
    done = ((state.terminated > 0) | (state.truncated > 0)).astype(jnp.float32)
    cl = rw.update_reward_curriculum(sh["cl"][0], sh["step"][0], done,
                                     state.info["episode_return"], cl_step=cl_step)
    return cl, done


class RearStand:
    """One env's part of the shared machinery: its contact rows and joint limits.

    Args:
      env: the task's `LeggedEnv` (its robot, contact rows and policy period).
      contact_bodies: the bodies of the contact flags, in the observation's order (the
        reference's ``penalize_contacts_on``).
      terminate_bodies: a contact above `TOUCH` on one of them ends the episode
        (``terminate_after_contacts_on``), ...
      allowed_initial: ... unless, in the first `ALLOW_STEPS` steps, one of these
        touches too (the reference's allowed initial contacts).
    """

    def __init__(self, env, contact_bodies, terminate_bodies, allowed_initial):
        self.robot, self.dt, self._dadr = env.robot, env.dt, env.ids.dadr
        self.num_contacts = len(contact_bodies)
        self.contact_idx = env.tracked_index(contact_bodies)
        self.terminate_bodies = tuple(terminate_bodies)
        self.term_idx = env.tracked_index(terminate_bodies)
        self.allowed_idx = env.tracked_index(allowed_initial)
        self.rear_calf_idx = env.tracked_index(("RL_calf", "RR_calf"))
        self.rear_foot_idx = env.tracked_index(("RL_foot", "RR_foot"))
        self.lower = np.asarray(self.robot.joint_lower)
        self.upper = np.asarray(self.robot.joint_upper)
        self.soft = rw.soft_limits(self.lower, self.upper, 0.95)

    def reset_info(self, data) -> dict[str, jax.Array]:
        """The `info_terms` entries at a reset: no last action, the reset's joint
        velocities, feet and contacts 0 (set at t = 1)."""
        return {"last_action": jnp.zeros(self.robot.num_joints),
                "last_qvel": data.qvel[self._dadr],
                "feet_init": jnp.zeros((len(self.robot.legs), 3)),
                "contacts": jnp.zeros(self.num_contacts)}

    def step_info(self, info: dict, t: jax.Array, sim, k) -> dict[str, jax.Array]:
        """The `info_terms` entries after the step to ``t`` (``sim``, ``k``: the step's
        `Simulated` and `Kinematics`)."""
        return {"last_action": sim.action, "last_qvel": k.qd,
                "feet_init": jnp.where(t == 1, k.feet, info["feet_init"]),
                "contacts": (k.fnorm[self.contact_idx] > RAISED).astype(k.fnorm.dtype)}

    def terminations(self, t, sim, k, hf: jax.Array) -> dict[str, jax.Array]:
        """The shared termination causes' flags (the reference's ``check_termination``);
        ``hf [L]`` is the terrain height under each foot (`LeggedEnv.terrain_height`)."""
        touch = jnp.any(k.fnorm[self.term_idx] > TOUCH)
        allowed = (t <= ALLOW_STEPS) & jnp.any(k.fnorm[self.allowed_idx] > TOUCH)
        margin = 5.0 * math.pi / 180.0
        near_limit = jnp.any((k.q < self.lower + margin) | (k.q > self.upper - margin))
        early = (t > 3) & (t <= ALLOW_STEPS)
        stand_air = early & jnp.any(k.feet[2:, 2] - hf[2:] > 0.06)
        abrupt = early & jnp.any(jnp.abs(k.q - sim.q_pre) > 0.3)
        return {"contact": touch & ~allowed, "joint_limit": near_limit & (t > 3),
                "stand_air": stand_air, "abrupt": abrupt}

    def end_keys(self, causes) -> tuple[str, ...]:
        """The names of `end_metrics` for the task's termination ``causes`` (its
        ``terminations`` keys, in order)."""
        return tuple(f"{EPISODE_END}{n}" for n in (
            *(f"terminated_by/{c}" for c in causes),
            *(f"terminated_by/contact_{b}" for b in self.terminate_bodies),
            "terminated_early", "terminated_late"))

    def end_metrics(self, t, terminated, causes: dict, k, dtype) -> dict[str, jax.Array]:
        """How an episode ended (PPO logs them as ``episode/...``, over the episodes that
        ended; `symmrl.metrics.EPISODE_END`): ``terminated_by/<cause>`` for each of the
        task's termination ``causes``; ``terminated_by/contact_<body>`` for each body whose
        force exceeds `TOUCH` on a contact termination; ``terminated_early`` (t ≤
        `ALLOW_STEPS` + 1: did not rise in time, the first steps' checks) against
        ``terminated_late`` (fell after standing up)."""
        end = {f"terminated_by/{n}": v & terminated for n, v in causes.items()}
        touched = (k.fnorm[self.term_idx] > TOUCH) & causes["contact"]
        end.update({f"terminated_by/contact_{b}": touched[i]
                    for i, b in enumerate(self.terminate_bodies)})
        end["terminated_early"] = terminated & (t <= ALLOW_STEPS + 1)
        end["terminated_late"] = terminated & (t > ALLOW_STEPS + 1)
        return {f"{EPISODE_END}{n}": v.astype(dtype) for n, v in end.items()}

    def reward_terms(self, prev: dict, nxt: dict, sim, k, hf: jax.Array, c: jax.Array,
                     z: jax.Array) -> dict[str, jax.Array]:
        """The shared reward terms' raw values (`symmrl.envs.rewards`), from the previous
        info, the step's new info entries (``t``, ``contacts``, ``feet_init``), the
        terrain height under each foot ``hf [L]``, the upright cosine ``c`` and the base
        height ``z`` that ``lift_up_linear`` reads (the task's)."""
        t = nxt["t"]
        return {
            "feet_slip": rw.r_feet_slip(k.foot_v[:, :2], k.foot_w[:, 2], k.feet[:, 2] - hf),
            "collision": rw.r_collision(nxt["contacts"], t),
            "torque_limits": rw.r_torque_limits(sim.tau),
            "rear_air": rw.r_rear_air(k.force[self.rear_foot_idx, 2],
                                      k.force[self.rear_calf_idx, 2]),
            "action_rate": rw.r_action_rate(sim.action, prev["last_action"]),
            "action_q_diff": rw.r_action_q_diff(self.robot.joint_targets(sim.action),
                                                sim.q_pre, t),
            "dof_vel": rw.r_dof_vel(k.qd),
            "dof_acc": rw.r_dof_acc(k.qd, prev["last_qvel"], self.dt),
            "dof_pos_limits": rw.r_dof_pos_limits(k.q, *self.soft),
            "upright": rw.r_upright(c),
            "lift_up_linear": rw.r_lift_up_linear(z),
            "foot_shift": rw.r_foot_shift(k.feet, nxt["feet_init"], t, hf[2:, None]),
        }
