"""CyberDog2 model: generated XML, names, mass merging, poses by numbers, contacts, PD law."""

import importlib.util

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from symmrl.envs import legged as lg
from symmrl.envs.robots import asset_path
from symmrl.envs.robots import cyberdog2 as cd

ROBOT = cd.CYBERDOG2


@pytest.fixture(scope="module")
def model():
    return ROBOT.load_model("flat")


def _generator():
    path = asset_path("cyberdog2", "generate.py")
    spec = importlib.util.spec_from_file_location("cyberdog2_generate", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_xml_is_generated():
    assert asset_path("cyberdog2", "cyberdog2.xml").read_text() == _generator().robot_xml()


def test_names_and_order(model):
    assert (model.nq, model.nv, model.nu) == (19, 18, 12)
    np.testing.assert_array_equal(ROBOT.joint_qpos_adr(model), np.arange(7, 19))
    np.testing.assert_array_equal(ROBOT.joint_dof_adr(model), np.arange(6, 18))
    for i, name in enumerate(cd.ACTUATOR_NAMES):
        assert model.actuator(name).id == i
        assert model.actuator_trnid[i, 0] == model.joint(cd.JOINT_NAMES[i]).id
    for name in cd.FOOT_NAMES + cd.CALF_NAMES + cd.THIGH_NAMES + cd.BASE_GEOMS + ("floor",):
        model.geom(name)
    for name in cd.FOOT_NAMES + (cd.IMU_SITE,):
        model.site(name)
    assert model.geom("FL_foot").size[0] == cd.FOOT_RADIUS
    assert model.opt.timestep == cd.SIM_DT
    np.testing.assert_allclose(model.jnt_range[1:, 0], cd.JOINT_LOWER)
    np.testing.assert_allclose(model.jnt_range[1:, 1], cd.JOINT_UPPER)


def test_masses_match_urdf(model):
    mass = {model.body(i).name: model.body_mass[i] for i in range(model.nbody)}
    assert mass["trunk"] == pytest.approx(4.031)
    assert mass["FR_hip"] == pytest.approx(0.354 + 0.0567)
    assert mass["RL_thigh"] == pytest.approx(0.482 + 2 * 0.0567)
    assert mass["FL_calf"] == pytest.approx(0.116) and mass["RR_foot"] == pytest.approx(0.06)
    assert model.body_subtreemass[1] == pytest.approx(8.7594)


def test_merge_agrees_with_mujoco_fusestatic():
    """Our parallel-axis merge of the thigh + 2 rotors equals MuJoCo fusing welded bodies."""
    gen = _generator()
    parts = gen.thigh_parts("FL")
    bodies = "".join(
        f'<body pos="{gen.fmt(c)}"><inertial pos="0 0 0" mass="{mm}" '
        f'fullinertia="{gen.fmt([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])}"/></body>'
        for mm, c, i in parts)
    xml = (f'<mujoco><compiler fusestatic="true" inertiafromgeom="false"/><worldbody>'
           f'<body name="b"><freejoint/>{bodies}</body></worldbody></mujoco>')
    m = mujoco.MjModel.from_xml_string(xml)
    mass, com, inertia = gen.merge(parts)
    b = m.body("b").id
    assert m.nbody == 2 and m.body_mass[b] == pytest.approx(mass)
    np.testing.assert_allclose(m.body_ipos[b], com, atol=1e-12)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.body_iquat[b])
    rot = rot.reshape(3, 3)
    np.testing.assert_allclose(rot @ np.diag(m.body_inertia[b]) @ rot.T, inertia, atol=1e-12)


def _pose(model, angles, z=0.5):
    data = mujoco.MjData(model)
    data.qpos[2], data.qpos[3], data.qpos[7:] = z, 1.0, angles
    mujoco.mj_forward(model, data)
    return data


def test_poses_by_numbers(model):
    feet = [model.site(n).id for n in cd.FOOT_NAMES]
    hips = [model.body(n).id for n in cd.HIP_NAMES]
    stand = _pose(model, cd.DEFAULT_ANGLES)
    rel = stand.site_xpos[feet] - stand.xpos[1]
    np.testing.assert_allclose(rel[:, 2], -0.2402, atol=5e-4)  # feet 24 cm below the trunk
    # feet under the hips (6 mm behind), at the thigh joint's lateral offset
    np.testing.assert_allclose(rel[:, 0] - (stand.xpos[hips, 0] - stand.xpos[1, 0]), -0.0064,
                               atol=1e-3)
    np.testing.assert_allclose(np.abs(rel[:, 1]), 0.136, atol=1e-9)
    sit = _pose(model, cd.SIT_ANGLES, z=cd.SIT_BASE_HEIGHT)
    # the reference sit pose at z = 0.11 starts with the feet 2.5 cm inside the floor
    np.testing.assert_allclose(sit.site_xpos[feet, 2] - cd.FOOT_RADIUS, -0.0251, atol=5e-4)
    knees = [model.geom(n).id for n in cd.CALF_NAMES]
    assert np.all(sit.geom_xpos[knees, 2] > 0.07)  # knees up, shank folded under the thigh


def _settle(model, q_init, z, target, seconds):
    data = mujoco.MjData(model)
    data.qpos[2], data.qpos[7:] = z, q_init
    data.ctrl[:] = target
    mujoco.mj_step(model, data, int(seconds / cd.SIM_DT))
    touching = {model.geom(g).name for c in data.contact[: data.ncon] for g in c.geom}
    return data, touching - {"floor"}


def test_stands_and_sits_under_pd(model):
    """The PD servos hold both poses; the robot rests on its four feet only."""
    stand, touching = _settle(model, cd.DEFAULT_ANGLES, 0.27, cd.DEFAULT_ANGLES, 2.0)
    # 0.259 m geometrically; the joints give ~0.06 rad under load (Kp = 30)
    assert stand.qpos[2] == pytest.approx(0.2458, abs=3e-3)
    assert touching == set(cd.FOOT_NAMES) and np.abs(stand.qvel).max() < 0.05
    sit, touching = _settle(model, cd.SIT_ANGLES, cd.SIT_BASE_HEIGHT, cd.SIT_ANGLES, 1.0)
    assert sit.qpos[2] == pytest.approx(0.108, abs=3e-3)  # feet pushed out of the floor
    assert touching == set(cd.FOOT_NAMES) and abs(sit.qpos[3]) > 0.999


def test_contact_candidates(model):
    """Robot geoms touch only the floor: 23 candidate contacts, no self-collision."""
    floor = model.geom("floor").id
    robot = [g for g in range(model.ngeom) if g != floor]
    assert np.all(model.geom_contype[robot] == 0) and model.geom_conaffinity[floor] == 0
    assert mjx.make_data(model)._impl.ncon == 23


def test_actuator_force_is_the_reference_law():
    model = ROBOT.load_model("flat")
    # the floor is irrelevant to actuation; without constraints the step jits ~5x faster
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    mx = ROBOT.set_pd_gains(mjx.put_model(model), kp_factor=jnp.linspace(0.8, 1.2, 12),
                         kd_factor=jnp.linspace(1.2, 0.8, 12))
    q = cd.DEFAULT_ANGLES + np.linspace(-0.5, 0.5, 12)  # big errors: some torques clip
    qd = np.linspace(-3, 3, 12)
    data = mjx.make_data(model).replace(
        qpos=jnp.asarray(np.r_[0, 0, 0.3, 1, 0, 0, 0, q]), qvel=jnp.asarray(np.r_[np.zeros(6), qd]))
    target = ROBOT.joint_targets(jnp.linspace(1.0, -1.0, 12))
    data = jax.jit(mjx.step)(mx, data.replace(ctrl=target))
    law = ROBOT.pd_torque(target, q, qd, jnp.linspace(0.8, 1.2, 12), jnp.linspace(1.2, 0.8, 12))
    assert np.any(np.abs(law) == cd.TORQUE_LIMIT) and np.any(np.abs(law) < cd.TORQUE_LIMIT)
    np.testing.assert_allclose(data.actuator_force, law, atol=1e-4)
    np.testing.assert_allclose(data.qfrc_actuator[6:], law, atol=1e-4)


def test_scene_errors():
    with pytest.raises(ValueError, match="choose one of: flat"):
        ROBOT.scene_path("rough")
    with pytest.raises(FileNotFoundError):
        asset_path("cyberdog2", "nope.xml")


def test_physx_friction():
    assert lg.physx_friction(2.0, cd.FLOOR_FRICTION) == pytest.approx(1.1)


def test_action_for_targets_inverts_joint_targets():
    q = jnp.asarray(cd.SIT_ANGLES)
    np.testing.assert_allclose(ROBOT.joint_targets(ROBOT.action_for_targets(q)), q, atol=1e-6)
    np.testing.assert_allclose(ROBOT.action_for_targets(jnp.asarray(cd.DEFAULT_ANGLES)), 0.0)


def test_the_robot_is_a_value_checked_against_its_model():
    """`load_model` runs check_mirror once per scene and compares the declared joint,
    leg and root representations with the model's; a wrong declaration is named."""
    import dataclasses

    from symmrl.symmetry import SignedPerm

    assert ROBOT.num_joints == 12 and ROBOT.ctrl_dt == cd.CTRL_DT
    assert ROBOT.joint_perm_rep == SignedPerm(cd.JOINT_REP.perm)
    unsigned = dataclasses.replace(ROBOT, joint_rep=SignedPerm(cd.JOINT_REP.perm))
    with pytest.raises(ValueError, match="check_mirror derives the joint rep"):
        unsigned.load_model("flat")
    bad_root = dataclasses.replace(ROBOT, root_qvel_rep=SignedPerm(range(6)))
    with pytest.raises(ValueError, match="free-joint reps"):
        bad_root.load_model("flat")
    with pytest.raises(ValueError, match="does not swap the joints of the legs"):
        dataclasses.replace(ROBOT, leg_rep=SignedPerm([0, 1, 3, 2]))
