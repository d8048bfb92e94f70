"""The quadruped convention every robot here follows, and `quadruped_robot`.

The MJCF generators (``assets/mjcf/<robot>/generate.py``, on the shared
``assets/mjcf/quadruped_mjcf.py``) write every robot the same way: a free root joint
on the body ``trunk``, then for each leg FL, FR, RL, RR (qpos order) the bodies
``<leg>_hip`` → ``<leg>_thigh`` → ``<leg>_calf`` → ``<leg>_foot``, the joints
``<leg>_{hip,thigh,calf}_joint`` with position servos ``<leg>_{hip,thigh,calf}``, a
``<leg>_foot`` site at each foot centre and an ``imu`` site on the trunk; hips turn
about x, thighs and calves about y. So the mirror (y → −y) swaps FL ↔ FR and RL ↔ RR
and negates the hip angles (`JOINT_REP`), and acts on the free root as
`ROOT_QPOS_REP`, `ROOT_QVEL_REP`. `Robot.load_model` checks all of it against each
compiled model. A robot module (`cyberdog2`, `go1`) republishes these names (`__all__`)
as its own, and builds its value with `quadruped_robot`.
"""

from __future__ import annotations

from typing import Any

from symmrl.envs.robots.base import Robot
from symmrl.symmetry import SignedPerm, quadruped_joints, quadruped_legs

__all__ = ["ACTUATOR_NAMES", "CALF_NAMES", "CONTACT_BODIES", "FOOT_NAMES", "HIP_NAMES",
           "IMU_SITE", "JOINT_KINDS", "JOINT_NAMES", "JOINT_REP", "LEGS", "NUM_JOINTS",
           "ROOT_QPOS_REP", "ROOT_QVEL_REP", "THIGH_NAMES", "TRUNK_BODY", "quadruped_robot"]

LEGS = ("FL", "FR", "RL", "RR")
"""Leg order used for every per-leg and per-joint array (qpos[7:19], qvel[6:18])."""
JOINT_KINDS = ("hip", "thigh", "calf")
JOINT_NAMES = tuple(f"{leg}_{kind}_joint" for leg in LEGS for kind in JOINT_KINDS)
ACTUATOR_NAMES = tuple(f"{leg}_{kind}" for leg in LEGS for kind in JOINT_KINDS)
FOOT_NAMES = tuple(f"{leg}_foot" for leg in LEGS)
"""Foot body, foot sphere geom and foot-centre site all carry these names."""
CALF_NAMES = tuple(f"{leg}_calf" for leg in LEGS)
THIGH_NAMES = tuple(f"{leg}_thigh" for leg in LEGS)
"""Thigh bodies; their origins are the thigh joints."""
HIP_NAMES = tuple(f"{leg}_hip" for leg in LEGS)
TRUNK_BODY = "trunk"
IMU_SITE = "imu"
NUM_JOINTS = 12

JOINT_REP = quadruped_joints()
"""Mirror action on every 12-vector of joint quantities (q, qdot, actions, targets)."""
ROOT_QPOS_REP = SignedPerm(range(7), [1, -1, 1, 1, -1, 1, -1])
"""The mirror of the free root's qpos: position (x, −y, z), wxyz quaternion (w, −x, y, −z)."""
ROOT_QVEL_REP = SignedPerm(range(6), [1, -1, 1, -1, 1, -1])
"""The mirror of the free root's qvel: linear velocity (x, −y, z), angular (−x, y, −z)."""

CONTACT_BODIES = (TRUNK_BODY,) + tuple(
    f"{leg}_{k}" for leg in LEGS for k in ("thigh", "calf", "foot"))
"""Bodies with contact forces: trunk, FL_thigh, FL_calf, FL_foot, FR_thigh, ... RR_foot."""


def quadruped_robot(**fields: Any) -> Robot:
    """A `Robot` of this convention: the legs, joint, actuator and body names (link
    bodies hip, thigh, calf, foot; contact bodies `CONTACT_BODIES`; ``"base"`` the
    reference's name of the trunk) and the mirror representations. ``fields``: the
    robot's own `Robot` fields (name, scenes, poses, gains, limits, timing, delay,
    support bodies, DR ranges, physics profiles, ...)."""
    return Robot(
        legs=LEGS, joint_names=JOINT_NAMES, actuator_names=ACTUATOR_NAMES,
        trunk_body=TRUNK_BODY, foot_bodies=FOOT_NAMES,
        link_bodies=(HIP_NAMES, THIGH_NAMES, CALF_NAMES, FOOT_NAMES),
        contact_bodies=CONTACT_BODIES, body_aliases={"base": TRUNK_BODY},
        joint_rep=JOINT_REP, leg_rep=quadruped_legs(1),
        root_qpos_rep=ROOT_QPOS_REP, root_qvel_rep=ROOT_QVEL_REP, **fields)
