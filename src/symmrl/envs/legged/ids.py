"""Model ids of a robot, looked up by name once, when the env is built."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from symmrl.envs.robots.base import Robot


@dataclasses.dataclass(frozen=True)
class RobotIds:
    """Ids looked up by name once, when the env is built.

    Attributes:
      qadr, dadr: ``[J]`` qpos / qvel addresses of the joints (the robot's joint order).
      feet: ``[L]`` foot body ids. trunk: trunk body id. floor: floor geom id.
      links: ``[4, L]`` body ids of (hip, thigh, calf, foot) × legs (`Robot.link_bodies`).
      tracked: body ids whose contact forces are read (`Robot.contact_bodies`).
    """

    qadr: np.ndarray
    dadr: np.ndarray
    feet: np.ndarray
    trunk: int
    floor: int
    links: np.ndarray
    tracked: np.ndarray


def robot_ids(m: mujoco.MjModel, robot: Robot) -> RobotIds:
    """Looks up every id `symmrl.envs.legged.LeggedEnv` needs, by name."""
    body = lambda n: m.body(n).id
    return RobotIds(
        qadr=robot.joint_qpos_adr(m), dadr=robot.joint_dof_adr(m),
        feet=np.array([body(n) for n in robot.foot_bodies]), trunk=body(robot.trunk_body),
        floor=m.geom(robot.floor_geom).id,
        links=np.array([[body(n) for n in kind] for kind in robot.link_bodies]),
        tracked=np.array([body(n) for n in robot.contact_bodies]),
    )


def tracked_index(robot: Robot, names: Sequence[str]) -> np.ndarray:
    """Rows of `Robot.contact_bodies` for body names (or their aliases, e.g. ``"base"``)."""
    return np.array([robot.contact_bodies.index(robot.body_aliases.get(n, n)) for n in names])
