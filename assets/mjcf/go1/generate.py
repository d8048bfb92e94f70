"""Generate ``go1.xml`` from the Unitree Go1 URDF numbers (run: ``python generate.py``).

The numbers are transcribed from the reference ``go1.urdf`` (SymmLoco branch
``dribbling``, ``dribblebot/resources/robots/go1/urdf/go1.urdf``); nothing is parsed at
run time. Merging fixed links (parallel-axis theorem), symmetrizing left/right pairs and
the file's layout are the quadruped generators' shared code (``../quadruped_mjcf.py``:
`merge`, `symmetrize`, `leg_xml`, `robot_xml`), so both robots are built the same way;
see README.md for the modelling decisions.

Output is deterministic; ``tests/test_go1.py`` checks the committed XML matches it.
"""

from __future__ import annotations

import pathlib
import runpy
import types

HERE = pathlib.Path(__file__).resolve().parent
# the generators' shared code, run from its file (sys.path untouched)
_Q = types.SimpleNamespace(**runpy.run_path(str(HERE.parent / "quadruped_mjcf.py")))
inertia, merge, fmt = _Q.inertia, _Q.merge, _Q.fmt

# (mass, com, inertia about com) in the link frame, from the URDF.
TRUNK = (4.8, (0.011611, 0.004437, 0.000108),
         inertia(0.016130741919, 0.036507810812, 0.044693872053,
                 0.000593180607, 7.324662e-06, 2.0969537e-05))
IMU = (0.001, (-0.01592, -0.06659, -0.00617), inertia(1e-4, 1e-4, 1e-4))
FOOT = (0.06, (0.0, 0.0, 0.0), inertia(9.6e-06, 9.6e-06, 9.6e-06))
# The URDF gives every calf the same local values (COM y = +0.001307, ixy, iyz): not
# mirror images. Symmetrization averages them to y = ixy = iyz = 0.
CALF = (0.158015, (0.006286, 0.001307, -0.122269),
        inertia(0.003607648222, 0.003626771492, 3.5148003e-05,
                1.494971e-06, -0.000132778525, -2.8638535e-05))


def hip(leg: str) -> tuple:
    """URDF hip link (the massless ``*_thigh_shoulder`` link merges into it)."""
    fx = 1.0 if leg[0] == "F" else -1.0
    sy = 1.0 if leg[1] == "L" else -1.0
    return (0.510299, (-0.00541 * fx, -0.00074 * sy, 6e-06),
            inertia(0.00030528937, 0.000590894859, 0.000396594572,
                    -7.788013e-06 * fx * sy, 2.2016e-07 * fx, -1.7175e-08 * sy))


def thigh(leg: str) -> tuple:
    sy = 1.0 if leg[1] == "L" else -1.0
    return (0.898919, (-0.003468, -0.018947 * sy, -0.032736),
            inertia(0.005395867678, 0.005142451046, 0.00102478732,
                    1.02809e-07 * sy, 0.000337529085, -5.816563e-06 * sy))


def merged_bodies() -> dict[str, tuple]:
    """Every MuJoCo body's (mass, com, inertia) after merging and symmetrizing."""
    return _Q.symmetric_bodies(merge([TRUNK, IMU]), {
        "hip": hip, "thigh": thigh, "calf": lambda leg: CALF, "foot": lambda leg: FOOT})


def leg_xml(leg: str, b: dict[str, tuple]) -> str:
    x = 0.1881 if leg[0] == "F" else -0.1881
    sy = 1.0 if leg[1] == "L" else -1.0
    return _Q.leg_xml(
        leg, b, hip_pos=[x, 0.04675 * sy, 0],
        hip_geoms=[f'<geom name="{leg}_hip" class="ball_only" type="cylinder" size="0.046 0.02"'
                   f'\n      pos="{fmt([0, 0.045 * sy, 0])}" zaxis="0 1 0"/>'],
        thigh_pos=[0, 0.08 * sy, 0],
        thigh_geoms=[f'<geom name="{leg}_thigh" class="collision" type="capsule" size="0.017"'
                     '\n      fromto="0 0 -0.017 0 0 -0.196"/>'],
        calf_pos=[0, 0, -0.213],
        calf_geoms=[f'<geom name="{leg}_calf" class="collision" type="capsule" size="0.008"'
                    '\n      fromto="0 0 -0.008 0 0 -0.205"/>'],
        foot_pos=[0, 0, -0.213], foot_radius=0.02)


def robot_xml() -> str:
    b = merged_bodies()
    return _Q.robot_xml(
        model="go1", title="Unitree Go1", bodies=b,
        legs="".join(leg_xml(leg, b) for leg in _Q.LEGS), friction="1 0.005 0.0001",
        servo_note="actuator_force = clip(kp (ctrl - q) - kv qdot, +-33.5): the PD law that "
                   "stands in\n     for the reference's actuator net; implicitfast integrates "
                   "the kv term implicitly",
        kp=20, kv=0.5, torque_limit=33.5,
        joint_ranges={"hip": "-0.802851455917 0.802851455917",
                      "thigh": "-1.0471975512 4.18879020479",
                      "calf": "-2.69653369433 -0.916297857297"},
        classes=[("touch the floor (contype 1) and the ball (contype 3); nothing else",
                  "collision", 'contype="0" conaffinity="1" group="3" rgba="0.9 0.5 0.1 0.5"'),
                 ("touch the ball only (its contype has bit 2): hips, which meet the floor "
                  "only\n     after a fall that ends the episode",
                  "ball_only", 'contype="0" conaffinity="2" group="3" rgba="0.5 0.5 0.9 0.5"')],
        trunk_z=0.34,
        trunk_geoms=['<geom name="trunk" class="collision" type="box" size="0.1881 0.04675 0.057"/>'],
        imu_pos=[-0.01592, 0, -0.00617])


def main() -> None:
    (HERE / "go1.xml").write_text(robot_xml())


if __name__ == "__main__":
    main()
