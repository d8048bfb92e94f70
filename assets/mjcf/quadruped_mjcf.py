"""What the quadruped MJCF generators share (``<robot>/generate.py`` loads this file).

Each robot's ``generate.py`` transcribes its URDF numbers and its collision geometry;
this module owns the computations and the file layout they have in common:

* **merging** massless-joint links into their parents with the parallel-axis theorem
  (`merge`), giving one ``<inertial>`` per MuJoCo body;
* **symmetrizing** every left/right pair, and the trunk with itself, so that the model
  is exactly mirror symmetric about the trunk's x-z plane (`symmetrize`,
  `symmetric_bodies`; see each robot's README.md);
* the body tree of the quadruped convention (``symmrl.envs.robots.quadruped``): a
  free-jointed ``trunk`` with an ``imu`` site, and per leg FL, FR, RL, RR the bodies
  ``<leg>_hip`` → ``_thigh`` → ``_calf`` → ``_foot`` with their joints, a foot sphere
  and site (`leg_xml`), the default classes and one position servo per joint
  (`robot_xml`).

Output is deterministic; ``tests/test_robot.py`` and ``tests/test_go1.py`` check that
the committed XML files match it.
"""

from __future__ import annotations

import numpy as np

LEGS = ("FL", "FR", "RL", "RR")  # qpos order (the URDFs list FR, FL, RR, RL)
JOINTS = ("hip", "thigh", "calf")
MIRROR = np.diag([1.0, -1.0, 1.0])  # the sagittal reflection, in every link frame used here
INDENT = "  "


def inertia(ixx, iyy, izz, ixy=0.0, ixz=0.0, iyz=0.0) -> np.ndarray:
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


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


def symmetric_bodies(trunk: tuple, links: dict) -> dict[str, tuple]:
    """Every MuJoCo body's (mass, com, inertia): the ``trunk`` symmetrized with itself,
    and for each link kind of ``links`` (``{"hip": body_of(leg), ...}``, in the link
    frame) each left/right pair symmetrized."""
    bodies = {"trunk": symmetrize(trunk, trunk)[0]}
    for front in "FR":
        left, right = front + "L", front + "R"
        for kind, body_of in links.items():
            bodies[f"{left}_{kind}"], bodies[f"{right}_{kind}"] = symmetrize(
                body_of(left), body_of(right))
    return bodies


def fmt(v) -> str:
    return " ".join(f"{x:.9g}" if abs(x) > 1e-15 else "0" for x in np.ravel(v))


def inertial(body: tuple) -> str:
    m, c, i = body
    full = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    return f'<inertial pos="{fmt(c)}" mass="{m:.9g}" fullinertia="{fmt(full)}"/>'


def _lines(depth: int, elements) -> str:
    """``elements`` one per line at nesting ``depth``; an element's further lines (after
    a newline) keep their indentation relative to its first."""
    pad = INDENT * depth
    return "".join(f"\n{pad}" + e.replace("\n", "\n" + pad) for e in elements)


def _body(tag: str, children) -> str:
    """A ``<body>`` element with its ``children`` one level in."""
    return f"<body {tag}>" + _lines(1, children) + "\n</body>"


def leg_xml(leg: str, b: dict[str, tuple], *, hip_pos, hip_geoms, thigh_pos, thigh_geoms,
            calf_pos, calf_geoms, foot_pos, foot_radius, thigh_attrs: str = "",
            thigh_joint_attrs: str = "") -> str:
    """The body tree of one leg, at the trunk's children's depth: positions in the
    parent frame; ``*_geoms`` the link's geom elements (their further lines indented by 6
    spaces); ``thigh_attrs``, ``thigh_joint_attrs``: further attributes of the thigh body
    and joint."""
    foot = _body(f'name="{leg}_foot" pos="{fmt(foot_pos)}"', [
        inertial(b[leg + "_foot"]),
        f'<geom name="{leg}_foot" class="collision" type="sphere" size="{fmt(foot_radius)}"/>',
        f'<site name="{leg}_foot" size="0.01"/>'])
    calf = _body(f'name="{leg}_calf" pos="{fmt(calf_pos)}"', [
        inertial(b[leg + "_calf"]), f'<joint name="{leg}_calf_joint" class="calf"/>',
        *calf_geoms, foot])
    thigh = _body(f'name="{leg}_thigh" pos="{fmt(thigh_pos)}"{thigh_attrs}', [
        inertial(b[leg + "_thigh"]),
        f'<joint name="{leg}_thigh_joint" class="thigh"{thigh_joint_attrs}/>',
        *thigh_geoms, calf])
    hip = _body(f'name="{leg}_hip" pos="{fmt(hip_pos)}"', [
        inertial(b[leg + "_hip"]), f'<joint name="{leg}_hip_joint" class="hip"/>',
        *hip_geoms, thigh])
    return _lines(3, [hip])


def robot_xml(*, model: str, title: str, bodies: dict[str, tuple], legs: str, friction: str,
              servo_note: str, kp: float, kv: float, torque_limit: float,
              joint_ranges: dict[str, str | None], classes, trunk_z: float, trunk_geoms,
              imu_pos) -> str:
    """The robot file: ``title`` in its header comment; the default class ``model``
    (geom ``friction``; the position servos, ``servo_note`` their comment; each joint
    class's axis and ``joint_ranges`` entry, None: no default range) and its geom
    ``classes`` (``(comment or None, name, geom attributes)``, comments' further lines
    indented by 5 spaces); the trunk at height ``trunk_z`` with ``trunk_geoms``, the
    ``imu`` site and the ``legs`` (`leg_xml`); one servo per joint."""
    axes = {"hip": "1 0 0", "thigh": "0 1 0", "calf": "0 1 0"}
    joints = "".join(
        f'\n      <default class="{j}">\n        <joint axis="{axes[j]}"'
        + (f' range="{joint_ranges[j]}"' if joint_ranges[j] else "") + "/>\n      </default>"
        for j in JOINTS)
    geom_classes = "".join(
        (_lines(3, [f"<!-- {note} -->"]) if note else "")
        + f'\n      <default class="{name}">\n        <geom {attrs}/>\n      </default>'
        for note, name, attrs in classes)
    motors = "\n".join(f'    <position name="{leg}_{j}" class="{model}" joint="{leg}_{j}_joint"/>'
                       for leg in LEGS for j in JOINTS)
    return f"""<!-- {title} for MuJoCo/MJX. GENERATED by generate.py from the URDF numbers:
     edit generate.py, not this file. Modelling decisions: README.md. -->
<mujoco model="{model}">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <option timestep="0.005" iterations="2" ls_iterations="4" integrator="implicitfast"/>

  <default>
    <default class="{model}">
      <geom contype="0" conaffinity="0" condim="3" friction="{friction}"/>
      <joint damping="0" frictionloss="0" armature="0" limited="true"/>{_lines(3, [f"<!-- {servo_note} -->"])}
      <position kp="{kp:g}" kv="{kv:g}" ctrllimited="false" forcerange="{-torque_limit:g} {torque_limit:g}" gear="1"/>{joints}{geom_classes}
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 {trunk_z:g}" childclass="{model}">
      {inertial(bodies['trunk'])}
      <freejoint name="root"/>{_lines(3, trunk_geoms)}
      <site name="imu" pos="{fmt(imu_pos)}" size="0.01"/>{legs}
    </body>
  </worldbody>

  <actuator>
{motors}
  </actuator>
</mujoco>
"""
