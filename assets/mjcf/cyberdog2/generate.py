"""Generate ``cyberdog2.xml`` from the CyberDog2 URDF numbers (run: ``python generate.py``).

The numbers below are transcribed from the reference ``cyberdog2.urdf``; nothing is
parsed at run time. Merging the massless-joint links (rotors, imu_link) into their
parents, symmetrizing every left/right pair (and the trunk with itself) and the file's
layout are the quadruped generators' shared code (``../quadruped_mjcf.py``: `merge`,
`symmetrize`, `leg_xml`, `robot_xml`); see README.md for the modelling decisions.

Output is deterministic; ``tests/test_robot.py`` checks the committed XML matches it.
"""

from __future__ import annotations

import pathlib
import runpy
import types

HERE = pathlib.Path(__file__).resolve().parent
# the generators' shared code, run from its file (sys.path untouched)
_Q = types.SimpleNamespace(**runpy.run_path(str(HERE.parent / "quadruped_mjcf.py")))
inertia, merge, fmt = _Q.inertia, _Q.merge, _Q.fmt

ROTOR = (0.0567, inertia(2.53e-05, 2.53e-05, 4.78e-05))

# (mass, com, inertia about com) in the link frame, left side (FL) values from the URDF.
TRUNK = (4.03, (0.0273, -0.000242, 0.0143),
         inertia(0.0185, 0.0517, 0.0483, -0.000173, -0.0102, -2.83e-05))
IMU = (0.001, (0.0334, -0.0172765, 0.0510469), inertia(1e-4, 1e-4, 1e-4))


def hip_parts(leg: str) -> list:
    """URDF hip link + its rotor (at x = -0.0642 front, +0.0642 rear)."""
    fx = 1.0 if leg[0] == "F" else -1.0
    sy = 1.0 if leg[1] == "L" else -1.0
    hip = (0.354, (-0.00392 * fx, 0.015 * sy, -0.000306),
           inertia(0.00019, 0.000276, 0.000233, -2.7e-05 * fx * sy, -3.44e-07 * fx, 1.95e-06 * sy))
    return [hip, (ROTOR[0], (-0.0642303 * fx, 0.0, 0.0), ROTOR[1])]


def thigh_parts(leg: str) -> list:
    """URDF thigh link (frame yawed by pi) + hip and knee rotors, in the thigh frame."""
    sy = 1.0 if leg[1] == "L" else -1.0
    thigh = (0.482, (0.00212, 0.0212 * sy, -0.0184),
             inertia(0.00101, 0.000983, 0.000347, 2.23e-05 * sy, 3.85e-05, -0.000199 * sy))
    return [thigh, (ROTOR[0], (0.0, 0.07577 * sy, 0.0), ROTOR[1]),
            (ROTOR[0], (0.0, 0.0342303 * sy, 0.0), ROTOR[1])]


# The URDF gives every calf the same local values (COM y = +4.72e-5, ixy, iyz > 0 on
# both sides): not mirror images. Symmetrization averages them to y = ixy = iyz = 0.
CALF = (0.116, (-0.0006, 4.72e-05, -0.0893),
        inertia(0.000668, 0.000674, 1.54e-05, 3e-09, -2.37e-05, -6.03e-07))
FOOT = (0.06, (0.0, 0.0, 0.0), inertia(9.6e-06, 9.6e-06, 9.6e-06))


def merged_bodies() -> dict[str, tuple]:
    """Every MuJoCo body's (mass, com, inertia) after merging and symmetrizing."""
    return _Q.symmetric_bodies(merge([TRUNK, IMU]), {
        "hip": lambda leg: merge(hip_parts(leg)), "thigh": lambda leg: merge(thigh_parts(leg)),
        "calf": lambda leg: CALF, "foot": lambda leg: FOOT})


THIGH_RANGE = {"F": "-2.79252680319 1.32645023152", "R": "-3.14159265359 0.977384381117"}


def leg_xml(leg: str, b: dict[str, tuple]) -> str:
    x = 0.164 if leg[0] == "F" else -0.164
    sy = 1.0 if leg[1] == "L" else -1.0
    return _Q.leg_xml(
        leg, b, hip_pos=[x, 0.042 * sy, 0],
        hip_geoms=[f'<geom name="{leg}_hip_visual" class="visual" type="cylinder" '
                   f'size="0.039 0.0175"\n      pos="{fmt([0, 0.059 * sy, 0])}" zaxis="0 1 0"/>'],
        thigh_pos=[0, 0.094 * sy, 0], thigh_attrs=' quat="0 0 0 1"',
        thigh_joint_attrs=f' range="{THIGH_RANGE[leg[0]]}"',
        thigh_geoms=[f'<geom name="{leg}_thigh" class="collision" type="capsule" size="0.015"'
                     '\n      fromto="0 0 -0.015 0 0 -0.105"/>'],
        calf_pos=[0, 0, -0.12],
        calf_geoms=[f'<geom name="{leg}_calf" class="collision" type="sphere" size="0.016"'
                    '\n      pos="0.01 0 -0.007"/>',
                    f'<geom name="{leg}_calf_rod" class="inactive" type="capsule" size="0.008"'
                    '\n      fromto="0 0 -0.008 0 0 -0.1754"/>'],
        foot_pos=[-0.0055, 0, -0.17391], foot_radius=0.019)


def robot_xml() -> str:
    b = merged_bodies()
    return _Q.robot_xml(
        model="cyberdog2", title="CyberDog2", bodies=b,
        legs="".join(leg_xml(leg, b) for leg in _Q.LEGS), friction="2 0.005 0.0001",
        servo_note="actuator_force = clip(kp (ctrl - q) - kv qdot, +-12): the reference PD "
                   "law, with\n     ctrl = joint target; implicitfast integrates the kv term "
                   "implicitly",
        kp=30, kv=3, torque_limit=12,
        joint_ranges={"hip": "-0.680678408278 0.680678408278", "thigh": None,
                      "calf": "0.523598775598 2.53072741539"},
        classes=[("robot collision geoms touch the floor (contype 1) and nothing else",
                  "collision", 'contype="0" conaffinity="1" group="3" rgba="0.9 0.5 0.1 0.5"'),
                 (None, "inactive", 'contype="0" conaffinity="0" group="3" rgba="0.5 0.5 0.5 0.3"'),
                 (None, "visual", 'contype="0" conaffinity="0" group="2" rgba="0.8 0.8 0.8 1"')],
        trunk_z=0.3,
        trunk_geoms=['<geom name="trunk" class="collision" type="box" size="0.118 0.095 0.0545"/>',
                     '<geom name="head" class="collision" type="capsule" size="0.02"'
                     '\n      fromto="0.238 0 0.12 0.274 0 0.12"/>',
                     '<geom name="head_top" class="collision" type="sphere" size="0.02" '
                     'pos="0.225 0 0.18"/>'],
        imu_pos=[0.0334, 0, 0.0510469])


def main() -> None:
    (HERE / "cyberdog2.xml").write_text(robot_xml())


if __name__ == "__main__":
    main()
