"""mirror_check: CyberDog2 passes with the declared joint rep; asymmetries are named."""

import mujoco
import pytest

from symmrl.envs.mirror_check import check_mirror
from symmrl.envs.robots import asset_path
from symmrl.envs.robots import cyberdog2 as cd
from symmrl.symmetry import SignedPerm, quadruped_joints


def _issues(report, quantity):
    return [i for i in report.issues if i.quantity == quantity]


def test_cyberdog2_is_symmetric_with_declared_rep():
    report = check_mirror(cd.CYBERDOG2.load_model("flat"))
    assert report.ok, str(report)
    assert report.joint_names == cd.JOINT_NAMES
    assert report.joint_rep == quadruped_joints() == cd.JOINT_REP
    assert report.body_pairs["FL_calf"] == "FR_calf" and report.body_pairs["trunk"] == "trunk"
    assert report.joint_pairs["RL_hip_joint"] == ("RR_hip_joint", -1)
    assert "OK" in str(report)


def test_urdf_trunk_com_offset_is_reported():
    model = cd.CYBERDOG2.load_model("flat")
    model.body_ipos[model.body("trunk").id, 1] = -0.000242  # the URDF's value
    report = check_mirror(model)
    (issue,) = report.issues
    assert (issue.name, issue.quantity) == ("trunk <-> trunk", "com")
    assert issue.error == pytest.approx(2 * 0.000242)
    assert "trunk <-> trunk: com" in str(report)


def test_hip_mass_shift_is_reported():
    model = cd.CYBERDOG2.load_model("flat")
    model.body_mass[model.body("FR_hip").id] += 0.01
    report = check_mirror(model)
    assert not report.ok
    (issue,) = _issues(report, "mass")
    assert issue.name == "FL_hip <-> FR_hip"


def test_xml_edit_of_a_joint_axis_is_reported():
    xml = asset_path("cyberdog2", "cyberdog2.xml").read_text()
    xml = xml.replace('<joint name="RR_calf_joint" class="calf"/>',
                      '<joint name="RR_calf_joint" class="calf" axis="0 1 0.1"/>')
    report = check_mirror(mujoco.MjModel.from_xml_string(xml))
    assert [(i.name, i.quantity) for i in report.issues] == [
        ("RL_calf_joint <-> RR_calf_joint", "axis")]


TOY = """<mujoco><worldbody><body name="base"><freejoint/>
  <geom type="box" size="0.2 0.1 0.05" mass="1"/>
  <body name="left" pos="0 0.1 0"><joint name="l" axis="1 0 0" range="-1 0.5"/>
    <geom type="capsule" fromto="0 0 0 0 0.1 -0.1" size="0.02" mass="0.1"/></body>
  <body name="right" pos="0 -{y} 0"><joint name="r" axis="{ax}" range="-0.5 1"/>
    <geom type="capsule" fromto="0 0 0 0 -0.1 -0.1" size="0.02" mass="0.1"/></body>
</body></worldbody>
<actuator><motor joint="l"/><motor joint="r"/></actuator></mujoco>"""


def test_toy_symmetric_model_derives_sign():
    report = check_mirror(mujoco.MjModel.from_xml_string(TOY.format(y=0.1, ax="1 0 0")))
    assert report.ok, str(report)
    assert report.joint_rep == SignedPerm([1, 0], [-1, -1])
    # the same leg with its axis flipped: the pair is still symmetric, with sign +1
    flipped = TOY.format(y=0.1, ax="-1 0 0").replace('range="-0.5 1"', 'range="-1 0.5"')
    report = check_mirror(mujoco.MjModel.from_xml_string(flipped))
    assert report.ok, str(report)
    assert report.joint_rep == SignedPerm([1, 0], [1, 1])


def test_toy_asymmetric_model_is_rejected():
    report = check_mirror(mujoco.MjModel.from_xml_string(TOY.format(y=0.12, ax="1 0 0")))
    assert not report.ok
    assert {i.quantity for i in report.issues} >= {"position"}
    assert any(i.name == "left <-> right" for i in report.issues)
    print(report)
