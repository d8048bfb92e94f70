"""Generate ``cyberdog2.xml`` from the CyberDog2 URDF numbers (run: ``python generate.py``).

The numbers below are transcribed from the reference ``cyberdog2.urdf``; nothing is
parsed at run time. The script owns two computations that are easy to get wrong by hand:

* **merging** the massless-joint links (rotors, imu_link) into their parents with the
  parallel-axis theorem, giving one ``<inertial>`` per MuJoCo body;
* **symmetrizing** every left/right pair (and the trunk with itself) so that the model
  is exactly mirror symmetric about the trunk's x-z plane (see README.md).

Output is deterministic; ``tests/test_robot.py`` checks the committed XML matches it.
"""

from __future__ import annotations

import pathlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
LEGS = ("FL", "FR", "RL", "RR")  # qpos order (the URDF lists FR, FL, RR, RL)
MIRROR = np.diag([1.0, -1.0, 1.0])  # the sagittal reflection, in every link frame used here


def inertia(ixx, iyy, izz, ixy=0.0, ixz=0.0, iyz=0.0) -> np.ndarray:
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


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


def merge(parts: list) -> tuple[float, np.ndarray, np.ndarray]:
    """Combine rigid parts (mass, com, I_com) into one: total mass, COM, inertia about COM."""
    mass = sum(m for m, _, _ in parts)
    com = sum(m * np.asarray(c) for m, c, _ in parts) / mass
    total = np.zeros((3, 3))
    for m, c, i in parts:
        d = np.asarray(c) - com
        total += i + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, total


def mirror(body: tuple) -> tuple:
    m, c, i = body
    return m, MIRROR @ c, MIRROR @ i @ MIRROR


def symmetrize(left: tuple, right: tuple) -> tuple[tuple, tuple]:
    """Average left with the mirror image of right; return (left', mirror(left'))."""
    lm, lc, li = left
    rm, rc, ri = mirror(right)
    avg = (0.5 * (lm + rm), 0.5 * (lc + rc), 0.5 * (li + ri))
    return avg, mirror(avg)


def merged_bodies() -> dict[str, tuple]:
    """Every MuJoCo body's (mass, com, inertia) after merging and symmetrizing."""
    bodies = {"trunk": symmetrize(merge([TRUNK, IMU]), merge([TRUNK, IMU]))[0]}
    for front in "FR":
        left, right = front + "L", front + "R"
        for part, fn in (("hip", hip_parts), ("thigh", thigh_parts)):
            bodies[f"{left}_{part}"], bodies[f"{right}_{part}"] = symmetrize(
                merge(fn(left)), merge(fn(right)))
        bodies[f"{left}_calf"], bodies[f"{right}_calf"] = symmetrize(CALF, CALF)
        bodies[f"{left}_foot"], bodies[f"{right}_foot"] = symmetrize(FOOT, FOOT)
    return bodies


def fmt(v) -> str:
    return " ".join(f"{x:.9g}" if abs(x) > 1e-15 else "0" for x in np.ravel(v))


def inertial(body: tuple) -> str:
    m, c, i = body
    full = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    return f'<inertial pos="{fmt(c)}" mass="{m:.9g}" fullinertia="{fmt(full)}"/>'


THIGH_RANGE = {"F": "-2.79252680319 1.32645023152", "R": "-3.14159265359 0.977384381117"}


def leg_xml(leg: str, b: dict[str, tuple]) -> str:
    x = 0.164 if leg[0] == "F" else -0.164
    sy = 1.0 if leg[1] == "L" else -1.0
    return f"""
      <body name="{leg}_hip" pos="{fmt([x, 0.042 * sy, 0])}">
        {inertial(b[leg + '_hip'])}
        <joint name="{leg}_hip_joint" class="hip"/>
        <geom name="{leg}_hip_visual" class="visual" type="cylinder" size="0.039 0.0175"
              pos="{fmt([0, 0.059 * sy, 0])}" zaxis="0 1 0"/>
        <body name="{leg}_thigh" pos="{fmt([0, 0.094 * sy, 0])}" quat="0 0 0 1">
          {inertial(b[leg + '_thigh'])}
          <joint name="{leg}_thigh_joint" class="thigh" range="{THIGH_RANGE[leg[0]]}"/>
          <geom name="{leg}_thigh" class="collision" type="capsule" size="0.015"
                fromto="0 0 -0.015 0 0 -0.105"/>
          <body name="{leg}_calf" pos="0 0 -0.12">
            {inertial(b[leg + '_calf'])}
            <joint name="{leg}_calf_joint" class="calf"/>
            <geom name="{leg}_calf" class="collision" type="sphere" size="0.016"
                  pos="0.01 0 -0.007"/>
            <geom name="{leg}_calf_rod" class="inactive" type="capsule" size="0.008"
                  fromto="0 0 -0.008 0 0 -0.1754"/>
            <body name="{leg}_foot" pos="-0.0055 0 -0.17391">
              {inertial(b[leg + '_foot'])}
              <geom name="{leg}_foot" class="collision" type="sphere" size="0.019"/>
              <site name="{leg}_foot" size="0.01"/>
            </body>
          </body>
        </body>
      </body>"""


def robot_xml() -> str:
    b = merged_bodies()
    legs = "".join(leg_xml(leg, b) for leg in LEGS)
    motors = "\n".join(f'    <position name="{leg}_{j}" class="cyberdog2" joint="{leg}_{j}_joint"/>'
                       for leg in LEGS for j in ("hip", "thigh", "calf"))
    return f"""<!-- CyberDog2 for MuJoCo/MJX. GENERATED by generate.py from the URDF numbers:
     edit generate.py, not this file. Modelling decisions: README.md. -->
<mujoco model="cyberdog2">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <option timestep="0.005" iterations="2" ls_iterations="4" integrator="implicitfast"/>

  <default>
    <default class="cyberdog2">
      <geom contype="0" conaffinity="0" condim="3" friction="2 0.005 0.0001"/>
      <joint damping="0" frictionloss="0" armature="0" limited="true"/>
      <!-- actuator_force = clip(kp (ctrl - q) - kv qdot, +-12): the reference PD law, with
           ctrl = joint target; implicitfast integrates the kv term implicitly -->
      <position kp="30" kv="3" ctrllimited="false" forcerange="-12 12" gear="1"/>
      <default class="hip">
        <joint axis="1 0 0" range="-0.680678408278 0.680678408278"/>
      </default>
      <default class="thigh">
        <joint axis="0 1 0"/>
      </default>
      <default class="calf">
        <joint axis="0 1 0" range="0.523598775598 2.53072741539"/>
      </default>
      <!-- robot collision geoms touch the floor (contype 1) and nothing else -->
      <default class="collision">
        <geom contype="0" conaffinity="1" group="3" rgba="0.9 0.5 0.1 0.5"/>
      </default>
      <default class="inactive">
        <geom contype="0" conaffinity="0" group="3" rgba="0.5 0.5 0.5 0.3"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" rgba="0.8 0.8 0.8 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.3" childclass="cyberdog2">
      {inertial(b['trunk'])}
      <freejoint name="root"/>
      <geom name="trunk" class="collision" type="box" size="0.118 0.095 0.0545"/>
      <geom name="head" class="collision" type="capsule" size="0.02"
            fromto="0.238 0 0.12 0.274 0 0.12"/>
      <geom name="head_top" class="collision" type="sphere" size="0.02" pos="0.225 0 0.18"/>
      <site name="imu" pos="0.0334 0 0.0510469" size="0.01"/>{legs}
    </body>
  </worldbody>

  <actuator>
{motors}
  </actuator>
</mujoco>
"""


def main() -> None:
    (HERE / "cyberdog2.xml").write_text(robot_xml())


if __name__ == "__main__":
    main()
