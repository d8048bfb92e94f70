"""Pure parts of symmrl.envs.legged (math, delay buffer, DR) and symmrl.envs.rewards
(reward terms, curriculum)."""

import jax
import jax.extend.core
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl.envs import legged as lg
from symmrl.envs import rewards as rw
from symmrl.envs.robots import cyberdog2 as cd2

ROBOT = cd2.CYBERDOG2


def _quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return jnp.asarray(np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis]),
                       jnp.float32)


def test_quat_and_heading():
    q = _quat([0, 0, 1], 0.7)
    np.testing.assert_allclose(lg.quat_rotate(q, jnp.array([1.0, 0, 0])),
                               [np.cos(0.7), np.sin(0.7), 0], atol=1e-6)
    np.testing.assert_allclose(lg.quat_rotate_inv(q, lg.quat_rotate(q, jnp.array([1., 2, 3]))),
                               [1, 2, 3], atol=1e-5)
    assert abs(float(lg.heading(q)) - 0.7) < 1e-6
    # pitched up 80° then yawed: heading is still the yaw
    qq = _quat([0, 0, 1], -1.2)
    p = _quat([0, 1, 0], -1.4)
    w1, v1, w2, v2 = qq[0], qq[1:], p[0], p[1:]
    prod = jnp.concatenate([jnp.array([w1 * w2 - v1 @ v2]), w1 * v2 + w2 * v1 + jnp.cross(v1, v2)])
    assert abs(float(lg.heading(prod)) + 1.2) < 1e-5
    # mirror: (w, −x, y, −z) → −heading
    m = prod * jnp.array([1.0, -1, 1, -1])
    assert abs(float(lg.heading(m)) - 1.2) < 1e-5
    assert abs(float(lg.wrap_angle(jnp.array(3 * np.pi / 2))) + np.pi / 2) < 1e-6


def test_delay_lag_grows_by_one_and_stance_is_one():
    q = jnp.asarray(cd2.DEFAULT_ANGLES) + 0.25
    dl = lg.init_delay(ROBOT, q)
    np.testing.assert_allclose(dl["buf"], 1.0, atol=1e-6)  # (q − q0)/0.25
    swing = jnp.array([1.0, 1.0, 1.0, 1.0])  # all feet high: target lag 6
    outs = []
    for k in range(8):
        dl, applied = lg.delay_push(ROBOT, dl, jnp.full(12, 10.0 + k), swing)
        outs.append(float(applied[0]))
        assert int(dl["lag"][0]) == min(1 + k + 1, 6)
    # lag 2 at substep 0: two entries back is still the reset fill (1.0)
    assert outs[0] == 1.0 and outs[1] == 1.0 and outs[5] == 1.0
    assert outs[6] == 10.0 and outs[7] == 11.0  # lag 6 reached: action of 6 substeps ago
    dl, applied = lg.delay_push(ROBOT, dl, jnp.full(12, 99.0), jnp.zeros(4))  # stance: lag 1 at once
    assert int(dl["lag"][0]) == 1 and float(applied[0]) == 17.0


def test_reward_terms_by_hand():
    t_early, t_late = jnp.array(5), jnp.array(40)
    flags = jnp.array([1.0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 1])
    assert float(rw.r_collision(flags, t_early)) == 0.0
    assert float(rw.r_collision(flags, t_late)) == 3.0
    assert float(rw.r_torque_limits(jnp.array([7.0, -8.0, 5.0]))) == 3.0
    assert float(rw.r_rear_air(jnp.array([0.0, 0.5]), jnp.array([2.0, 0.0]))) == 2.0
    assert float(rw.r_rear_air(jnp.array([5.0, 0.5]), jnp.array([2.0, 3.0]))) == 1.0
    lo, hi = rw.soft_limits(cd2.JOINT_LOWER, cd2.JOINT_UPPER, 0.95)
    q = jnp.asarray((lo + hi) / 2).at[0].set(hi[0] + 0.1)
    assert abs(float(rw.r_dof_pos_limits(q, lo, hi)) - 0.1) < 1e-6
    assert float(rw.r_lift_up_linear(jnp.array(0.42))) == pytest.approx(1.0)
    assert float(rw.r_upright(jnp.array(1.0))) == 1.0
    # upright cosine: body x-axis straight up vs yaw-rotated [0.2, 0, 1]
    up = _quat([0, 1, 0], -np.pi / 2)
    c = float(lg.upright_cos(up, (0.2, 0.0, 1.0)))
    assert abs(c - 1 / np.sqrt(1.04)) < 1e-3
    feet = jnp.zeros((4, 3)).at[:, 2].set(0.02)
    assert float(rw.r_foot_shift(feet, feet, jnp.array(1))) < 1e-5
    moved = feet.at[0, 0].add(-0.3).at[2, 1].add(0.1)
    assert abs(float(rw.r_foot_shift(moved, feet, jnp.array(1))) - (0.05 + 0.15)) < 1e-5
    assert float(rw.r_foot_shift(moved, feet, jnp.array(30))) == 0.0
    # clearance: zero in stance phase (C = 1 near f = 0.25), positive in swing (f = 0.75)
    z = jnp.array([0.02, 0.02])
    assert float(rw.r_feet_clearance(z, jnp.array([0.25, 0.25]), t_late)) < 1e-6
    sw = float(rw.r_feet_clearance(z, jnp.array([0.75, 0.75]), t_late))
    assert abs(sw - 2 * 0.05**2) < 1e-4
    assert float(rw.r_feet_clearance(z, jnp.array([0.75, 0.75]), t_early)) == 0.0


def test_reward_curriculum_update():
    done = jnp.array([1.0, 0.0, 1.0])
    ret = jnp.array([0.5, -9.0, 0.3])
    cl = jnp.array(0.6)
    assert abs(float(rw.update_reward_curriculum(cl, jnp.array(400), done, ret)) - 0.8) < 1e-6
    assert float(rw.update_reward_curriculum(cl, jnp.array(401), done, ret)) == pytest.approx(0.6)  # off-beat
    assert float(rw.update_reward_curriculum(cl, jnp.array(400), done * 0, ret)) == pytest.approx(0.6)
    low = jnp.array([0.1, 9.0, 0.1])  # only the ended envs count
    assert float(rw.update_reward_curriculum(cl, jnp.array(400), done, low)) == pytest.approx(0.6)
    assert float(rw.update_reward_curriculum(jnp.array(0.9), jnp.array(200), done, ret)) == pytest.approx(1.0)
    s = rw.curriculum_scales({"a": -2.0, "b": 1.0}, jnp.array(0.6))
    assert abs(float(s["a"]) + 1.2) < 1e-6 and float(s["b"]) == pytest.approx(1.0)


@pytest.mark.parametrize("randomize", [True, False])
def test_dr_sampling_ranges(randomize):
    dr = lg.sample_dr(jax.random.PRNGKey(3), ROBOT.dr, 12, randomize)
    assert 1.0 <= float(dr["friction"]) <= 3.0 and float(dr["com"][1]) == 0.0
    assert dr["damping"].shape == (12,) and bool(jnp.all(dr["frictionloss"] >= 0.03))
    if not randomize:
        assert float(dr["friction"]) == 2.0 and float(dr["base_mass"]) == 0.0


def test_apply_dr_writes_the_randomized_fields():
    """apply_dr (masks and index maps) against the plain scatter formulation."""
    from mujoco import mjx
    mj = ROBOT.load_model("flat")
    ids = lg.robot_ids(mj, ROBOT)
    m = mjx.put_model(mj)
    dr = lg.sample_dr(jax.random.PRNGKey(5), ROBOT.dr, 12, True)
    out = lg.apply_dr(m, ids, dr, 0.2)
    mass = np.array(mj.body_mass)
    mass[ids.trunk] += float(dr["base_mass"])
    for k in range(4):
        mass[ids.links[k]] += float(dr["link_mass"][k])
    ratio = np.ones_like(mass)
    ratio[1:] = mass[1:] / mj.body_mass[1:]
    ipos = np.array(mj.body_ipos)
    ipos[ids.trunk] += np.asarray(dr["com"])
    fric = np.array(mj.geom_friction)
    fric[ids.floor, 0] = 0.5 * (float(dr["friction"]) + 0.2)
    damp, fl = np.array(mj.dof_damping), np.array(mj.dof_frictionloss)
    damp[ids.dadr], fl[ids.dadr] = dr["damping"], dr["frictionloss"]
    np.testing.assert_allclose(out.body_mass, mass, rtol=1e-6)
    np.testing.assert_allclose(out.body_inertia, mj.body_inertia * ratio[:, None], rtol=1e-5)
    np.testing.assert_allclose(out.body_ipos, ipos, atol=1e-7)
    np.testing.assert_allclose(out.geom_friction, fric, rtol=1e-6)
    np.testing.assert_allclose(out.dof_damping, damp, rtol=1e-6)
    np.testing.assert_allclose(out.dof_frictionloss, fl, rtol=1e-6)
    assert float(dr["com"][1]) == 0.0
    motor = lg.motor_from_uniform(jnp.linspace(0, 1, 24), ROBOT.dr, True)
    np.testing.assert_allclose(np.asarray(motor["kp_f"])[[0, -1]], [0.8, 0.8 + 0.4 * 11 / 23], rtol=1e-6)
    np.testing.assert_allclose(lg.push(jnp.array([1.0, 0.0]), jnp.zeros(18), 0.2)[:3],
                               [0.2, -0.2, 0.0])


def test_floor_distance_matches_mujoco_plane_collision():
    """floor_distance (sphere, capsule, box) = the min dist of C MuJoCo's plane contacts
    of each geom, at random low poses; geoms MuJoCo reports no contact for are above the
    floor. Every geom is seen penetrating in some pose."""
    import mujoco

    mj = ROBOT.load_model("flat")
    robot = np.flatnonzero((mj.geom_conaffinity > 0) & (mj.geom_bodyid > 0))
    assert len(robot) == 15  # trunk box, head capsule, head_top sphere; per leg thigh, knee, foot
    d = mujoco.MjData(mj)
    rng = np.random.default_rng(0)
    floor = mj.geom("floor").id
    seen = set()
    for _ in range(300):
        d.qpos[:] = mj.qpos0
        d.qpos[2] = rng.uniform(0.0, 0.25)
        quat = rng.normal(size=4)
        d.qpos[3:7] = quat / np.linalg.norm(quat)
        d.qpos[7:] = rng.uniform(-1.5, 1.5, 12)
        mujoco.mj_forward(mj, d)
        ref = {}
        for c in d.contact[: d.ncon]:
            g = int(c.geom2 if c.geom1 == floor else c.geom1)
            ref[g] = min(ref.get(g, np.inf), c.dist)
        got = np.asarray(lg.floor_distance(mj, robot, jnp.asarray(d.geom_xpos),
                                           jnp.asarray(d.geom_xmat.reshape(-1, 3, 3))))
        for g, dist in zip(robot, got, strict=True):
            if int(g) in ref:
                np.testing.assert_allclose(dist, ref[int(g)], atol=1e-6)
                seen.add(int(g))
            else:
                assert dist > -1e-6
    assert seen == set(int(g) for g in robot)


def test_physics_matmul_precision_applies_to_the_physics_step_only():
    """``matmul_precision='float32'`` makes every matmul of the physics step HIGHEST
    (TF32 off on GPUs) and leaves the task's own (observation, rewards) at the default;
    bad values name the allowed ones."""
    import symmrl.envs as E

    env = E.make("stand_turn", randomize=False, matmul_precision="float32")
    s = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    eqns = []

    def walk(jaxpr):
        for e in jaxpr.eqns:
            if e.primitive.name == "dot_general":
                eqns.append(e.params.get("precision"))
            for sub in jax.extend.core.jaxprs_in_params(e.params):
                walk(sub)

    walk(jax.make_jaxpr(env.step)(s, jnp.zeros(12)).jaxpr)
    highest = [p for p in eqns if p is not None and "HIGHEST" in str(p)]
    assert len(highest) > 50 and len(eqns) - len(highest) > 0, (len(highest), len(eqns))
    with pytest.raises(ValueError, match=r"matmul_precision must be one of \('default', "
                                         r"'float32'\), got 'tf32'"):
        E.make_config("stand_turn", matmul_precision="tf32")
