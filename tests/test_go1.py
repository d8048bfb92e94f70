"""Go1 model: generated XML, mass and inertia vs the URDF, axes and limits, feet at the
default pose, the mirror check, standing under PD, the actuator hook (clip, offsets,
strength, a learned actuator net) and the fixed action delay."""

import dataclasses
import importlib.util

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from symmrl.envs import legged as lg
from symmrl.envs.mirror_check import check_mirror
from symmrl.envs.robots import asset_path, go1
from symmrl.envs.robots.actuator import ActuatorNet, PDServo

ROBOT = go1.GO1


@pytest.fixture(scope="module")
def model():
    return ROBOT.load_model("flat")


def _generator():
    spec = importlib.util.spec_from_file_location("go1_generate", asset_path("go1", "generate.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_xml_is_generated():
    assert asset_path("go1", "go1.xml").read_text() == _generator().robot_xml()


def _urdf_parts(gen):
    """Every URDF link (mass, COM, inertia) in the trunk frame at zero joint angles, from
    the URDF's own offsets (not the MJCF's)."""
    parts = [gen.TRUNK, gen.IMU]
    for leg in go1.LEGS:
        sy = 1.0 if leg[1] == "L" else -1.0
        hip = np.array([0.1881 if leg[0] == "F" else -0.1881, 0.04675 * sy, 0.0])
        thigh = hip + [0.0, 0.08 * sy, 0.0]
        calf, foot = thigh + [0.0, 0.0, -0.213], thigh + [0.0, 0.0, -0.426]
        for (m, c, i), origin in ((gen.hip(leg), hip), (gen.thigh(leg), thigh),
                                  (gen.CALF, calf), (gen.FOOT, foot)):
            parts.append((m, origin + np.asarray(c), i))
    return parts


def _model_parts(model):
    data = mujoco.MjData(model)
    data.qpos[3] = 1.0
    mujoco.mj_forward(model, data)
    out = []
    for b in range(1, model.nbody):
        r = data.ximat[b].reshape(3, 3)
        out.append((model.body_mass[b], data.xipos[b] - data.xpos[1],
                    r @ np.diag(model.body_inertia[b]) @ r.T))
    return out


def test_mass_and_inertia_match_urdf(model):
    """Total mass 11.31 kg; the whole robot's COM and inertia (zero joint angles) equal
    the URDF's, except what the symmetrization removes: COM y (1.95 mm) and the
    products ixy, iyz; ixx, izz move by m·y² (2.4e-4 relative)."""
    gen = _generator()
    mass, com, inertia = gen.merge(_urdf_parts(gen))
    mass_m, com_m, inertia_m = gen.merge(_model_parts(model))
    assert mass == pytest.approx(11.309932) and mass_m == pytest.approx(mass, rel=1e-12)
    assert com[1] == pytest.approx(0.00195, abs=1e-5) and abs(com_m[1]) < 1e-12
    np.testing.assert_allclose(com_m[[0, 2]], com[[0, 2]], atol=1e-9)
    np.testing.assert_allclose(np.diag(inertia_m), np.diag(inertia), rtol=5e-4)
    assert inertia_m[0, 2] == pytest.approx(inertia[0, 2], rel=1e-6)
    assert abs(inertia_m[0, 1]) < 1e-12 and abs(inertia_m[1, 2]) < 1e-12
    body = {model.body(i).name: model.body_mass[i] for i in range(model.nbody)}
    assert body["trunk"] == pytest.approx(4.801) and body["RR_hip"] == pytest.approx(0.510299)
    assert body["FL_thigh"] == pytest.approx(0.898919) and body["RL_calf"] == pytest.approx(0.158015)
    assert body["FR_foot"] == pytest.approx(0.06)


def test_names_axes_and_limits(model):
    assert (model.nq, model.nv, model.nu) == (19, 18, 12)
    np.testing.assert_array_equal(ROBOT.joint_qpos_adr(model), np.arange(7, 19))
    for i, name in enumerate(go1.JOINT_NAMES):
        j = model.joint(name)
        assert model.actuator(go1.ACTUATOR_NAMES[i]).id == i
        np.testing.assert_array_equal(j.axis, [1, 0, 0] if "hip" in name else [0, 1, 0])
    np.testing.assert_allclose(model.jnt_range[1:, 0], go1.JOINT_LOWER)
    np.testing.assert_allclose(model.jnt_range[1:, 1], go1.JOINT_UPPER)
    np.testing.assert_allclose(go1.JOINT_UPPER[:3], [0.802851455917, 4.18879020479, -0.916297857297])
    np.testing.assert_allclose(model.actuator_forcerange, np.tile([-33.5, 33.5], (12, 1)))
    assert model.geom("FL_foot").size[0] == go1.FOOT_RADIUS and model.opt.timestep == go1.SIM_DT
    np.testing.assert_allclose(ROBOT.action_scales, np.tile([0.125, 0.25, 0.25], 4))


def _fk_feet(q):
    """Feet in the trunk frame by hand from the URDF offsets: R_x(hip) R_y(thigh) R_y(calf)."""
    rx = lambda a: np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = lambda a: np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    out = []
    for k, leg in enumerate(go1.LEGS):
        sy = 1.0 if leg[1] == "L" else -1.0
        h, t, c = q[3 * k:3 * k + 3]
        r_hip, r_thigh = rx(h), rx(h) @ ry(t)
        p = np.array([0.1881 if leg[0] == "F" else -0.1881, 0.04675 * sy, 0.0])
        p = p + r_hip @ [0, 0.08 * sy, 0] + r_thigh @ [0, 0, -0.213]
        out.append(p + r_thigh @ ry(c) @ [0, 0, -0.213])
    return np.array(out)


def test_feet_at_the_default_pose(model):
    data = mujoco.MjData(model)
    data.qpos[2], data.qpos[3], data.qpos[7:] = 0.5, 1.0, go1.DEFAULT_ANGLES
    mujoco.mj_forward(model, data)
    feet = data.site_xpos[[model.site(n).id for n in go1.FOOT_NAMES]] - data.xpos[1]
    np.testing.assert_allclose(feet, _fk_feet(go1.DEFAULT_ANGLES), atol=1e-9)
    # the reference's start height 0.34 puts the feet 1.8 cm (front) / 2.7 cm (rear) up
    np.testing.assert_allclose(feet[:, 2] - go1.FOOT_RADIUS, [-0.3218, -0.3218, -0.3125, -0.3125],
                               atol=1e-4)


def test_mirror_check_passes_and_fails_when_it_should(model):
    for scene in go1.SCENES:
        ROBOT.load_model(scene)  # raises on any asymmetry or a wrong declared rep
    report = check_mirror(model)
    assert report.ok and report.joint_rep == go1.JOINT_REP
    bad = ROBOT.load_model("flat")
    bad.body_ipos[bad.body("FL_calf").id, 1] = 0.001307  # the URDF's unsymmetrized COM
    report = check_mirror(bad)
    assert not report.ok and any(i.quantity == "com" and "FL_calf" in i.name
                                 for i in report.issues)


def test_stands_under_pd_at_the_default_pose(model):
    """Released at z 0.34 with ctrl = q0, the PD servos hold the robot up on its feet.

    Kp = 20 is soft for 11.3 kg: the knees give 0.23 rad and the hips splay 0.1-0.2 rad,
    so the trunk settles near 0.26 m (0.256 m after 6 s), well above the 0.2 m
    termination height."""
    data = mujoco.MjData(model)
    data.qpos[2], data.qpos[3], data.qpos[7:] = go1.BASE_HEIGHT, 1.0, go1.DEFAULT_ANGLES
    data.ctrl[:] = go1.DEFAULT_ANGLES
    zs = []
    for _ in range(int(1.0 / go1.SIM_DT)):
        mujoco.mj_step(model, data)
        zs.append(data.qpos[2])
    touching = {model.geom(g).name for c in data.contact[:data.ncon] for g in c.geom} - {"floor"}
    assert touching == set(go1.FOOT_NAMES)
    assert min(zs) > 0.24 and data.qpos[2] == pytest.approx(0.26, abs=0.01)
    assert abs(data.qpos[3]) > 0.999 and np.abs(data.qvel).max() < 0.3  # still settling
    assert np.abs(data.qpos[7:] - go1.DEFAULT_ANGLES).max() < 0.25


@pytest.fixture(scope="module")
def forward():
    """A jitted ``mjx.forward`` without constraints (the actuation is all it reads)."""
    m = ROBOT.load_model("flat")
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return mjx.put_model(m), mjx.make_data(m), jax.jit(mjx.forward)


def _state(data0, q, qd):
    return data0.replace(qpos=jnp.asarray(np.r_[0, 0, 0.34, 1, 0, 0, 0, q]),
                         qvel=jnp.asarray(np.r_[np.zeros(6), qd]))


def test_pd_servo_is_the_clipped_law_with_strength_and_offset(forward):
    mx, data0, fwd = forward
    q = go1.DEFAULT_ANGLES - np.linspace(1.0, -1.0, 12)  # errors up to 2 rad: some clip
    qd = np.linspace(-6, 6, 12)
    motor = {"kp_f": jnp.ones(12), "kd_f": jnp.ones(12), "strength": jnp.asarray(1.01),
             "offset": jnp.linspace(-0.002, 0.002, 12)}
    act = PDServo()
    target = ROBOT.joint_targets(jnp.linspace(4.0, -4.0, 12))
    _, ctrl = act.control(ROBOT, {}, target, q, qd, motor)
    d = fwd(act.prepare(ROBOT, mx, motor), _state(data0, q, qd).replace(ctrl=ctrl))
    law = np.clip(1.01 * (20.0 * (np.asarray(target) + np.asarray(motor["offset"]) - q)
                          - 0.5 * qd), -33.5, 33.5)
    assert np.any(np.abs(law) == 33.5) and np.any(np.abs(law) < 33.5)
    np.testing.assert_allclose(d.actuator_force, law, atol=1e-4)
    hip = ROBOT.joint_targets(jnp.ones(12)) - jnp.asarray(go1.DEFAULT_ANGLES)
    np.testing.assert_allclose(hip, np.tile([0.125, 0.25, 0.25], 4), atol=1e-7)


def test_actuator_net_hook_runs_an_mlp_of_the_history(forward, tmp_path):
    """A learned actuator (random weights here) through the same servos: ctrl is its
    torque × strength, the model's forcerange clips it, the history shifts per substep."""
    mx, data0, fwd = forward
    rng = np.random.default_rng(0)
    shapes = [(6, 32), (32, 32), (32, 1)]
    np.savez(tmp_path / "net.npz", **{f"kernel_{i}": 20 * rng.normal(size=s) / np.sqrt(s[0])
                                      for i, s in enumerate(shapes)},
             **{f"bias_{i}": rng.normal(size=s[1]) for i, s in enumerate(shapes)})
    net = ActuatorNet.load(str(tmp_path / "net.npz"))
    robot = dataclasses.replace(ROBOT, actuator=net)
    assert robot.actuator.info_spec(robot).names == ("err", "vel")
    motor = {"kp_f": jnp.ones(12), "kd_f": jnp.ones(12), "strength": jnp.asarray(0.99),
             "offset": jnp.full(12, 0.001)}
    q, qd = go1.DEFAULT_ANGLES + rng.normal(0, 0.3, 12), rng.normal(0, 3, 12)
    target = robot.joint_targets(jnp.asarray(rng.normal(size=12)))
    state = {"err": jnp.asarray(rng.normal(0, 0.1, (2, 12))),
             "vel": jnp.asarray(rng.normal(0, 1, (2, 12)))}
    new, tau = net.control(robot, state, target, jnp.asarray(q), jnp.asarray(qd), motor)
    e = q - np.asarray(target) + 0.001
    x = np.stack([e, state["err"][0], state["err"][1], qd, state["vel"][0], state["vel"][1]], -1)
    h = np.asarray(x, np.float64)
    for i, (k, b) in enumerate(zip(net.kernels, net.biases)):
        h = h @ k + b
        h = h / (1 + np.abs(h)) if i < 2 else h
    np.testing.assert_allclose(tau, 0.99 * h[:, 0], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(new["err"][0], e, atol=1e-6)
    np.testing.assert_allclose(new["vel"][1], state["vel"][0])
    d = fwd(net.prepare(robot, mx, motor), _state(data0, q, qd).replace(ctrl=tau))
    assert np.any(np.abs(tau) > 33.5)
    np.testing.assert_allclose(d.actuator_force, np.clip(tau, -33.5, 33.5), atol=1e-4)
    with pytest.raises(ValueError, match="choose one of: softsign"):
        ActuatorNet(net.kernels, net.biases, "relu6")


def test_fixed_delay_of_six_substeps_from_a_zero_buffer():
    """The Go1 delay: the target is the action of 6 substeps before, whatever the feet
    do; the buffer starts at zero actions (the default pose)."""
    delay = lg.init_delay(ROBOT, jnp.asarray(go1.DEFAULT_ANGLES) + 0.3)
    np.testing.assert_array_equal(delay["buf"], 0.0)
    applied = []
    for k in range(12):
        feet_z = jnp.full(4, 0.5 if k % 3 else 0.0)  # swing and stance mixed
        delay, a = lg.delay_push(ROBOT, delay, jnp.full(12, k + 1.0), feet_z)
        applied.append(float(a[0]))
    assert applied == [0.0] * 6 + [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
