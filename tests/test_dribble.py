"""dribble: obs layout and its mirror, the gait clock, the ball drag (formula and a rolling
ball), the ji22 combination, every reward term's mirror invariance (which the reference's
shoulder points fail), reset mirror and the history quirk; slow: mirrored rollouts with
the ball, and the wrapped vector env.

The default tests avoid compiling the dribble step (about 60 s on 2 CPU cores; 42
candidate contacts): reward terms are evaluated eagerly on C-MuJoCo states.
"""

import copy
import dataclasses
import math
import types

import golden_record
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from physics_state import assert_steps_read_only_the_integration_state

import symmrl.envs as E
from symmrl.envs import dribble as dr
from symmrl.envs import dribble_obs as dro
from symmrl.envs.info_spec import InfoSpec
from symmrl.envs.robots import go1
from symmrl.symmetry import SignedPerm, quadruped_joints

# its module fixtures (compiled steps, trained runs) are built once, on one xdist worker
pytestmark = pytest.mark.xdist_group("dribble_step")


@pytest.fixture(scope="module")
def env():
    return E.make("dribble", randomize=False)


@pytest.fixture(scope="module")
def reset(env):
    return jax.jit(env.reset)


def test_obs_layout_and_reference_mirror():
    """The 78-dim frame in the reference's order, and its mirror: negate 1, 4, 7, 9, 11;
    ρ_Q on 24-35, 36-47, 48-59, 60-71; swap (72, 73), (74, 75), (76, 77). Extras (6):
    negate 1 and 4."""
    spec = dro.FRAME_SPEC
    starts = {n: spec.slice(n).start for n in spec.names}
    assert starts == {"ball_pos": 0, "gravity": 3, "forward": 6, "command": 9, "joint_pos": 24,
                      "joint_vel": 36, "action": 48, "last_action": 60, "clock": 72,
                      "timing": 76}
    assert spec.size == 78 and dro.EXTRAS_SPEC.size == 6
    perm, sign = list(range(78)), [1] * 78
    for i in (1, 4, 7, 9, 11):
        sign[i] = -1
    q = quadruped_joints()
    for off in (24, 36, 48, 60):
        for i in range(12):
            perm[off + i], sign[off + i] = off + q.perm[i], q.sign[i]
    for a, b in ((72, 73), (74, 75), (76, 77)):
        perm[a], perm[b] = b, a
    x = np.random.default_rng(0).normal(size=(5, 78))
    np.testing.assert_array_equal(spec.rep(x), SignedPerm(perm, sign)(x))
    y = np.random.default_rng(1).normal(size=(5, 6))
    np.testing.assert_array_equal(dro.EXTRAS_SPEC.rep(y), y * [1, -1, 1, 1, -1, 1])
    assert list(dro.COMMAND_NAMES[:3]) == ["vy", "vx", "yaw"]


def test_gait_clock_mirrors_by_half_a_period():
    cfg = dr.DribbleConfig()
    g = jnp.linspace(0.0, 0.999, 37)
    phases = jax.jit(jax.vmap(lambda x: dro.foot_phases(x, cfg)))
    ph, ph_m = phases(g), phases(jnp.mod(g + 0.5, 1.0))
    legs = go1.GO1.leg_rep
    np.testing.assert_allclose(np.sin(2 * np.pi * ph_m), legs(np.sin(2 * np.pi * ph)), atol=1e-5)
    # trot: FL with RR, FR with RL
    np.testing.assert_allclose(ph[:, 0], ph[:, 3])
    np.testing.assert_allclose(ph[:, 1], ph[:, 2])
    timing_fn = jax.jit(jax.vmap(dro.timing))
    timing, timing_m = timing_fn(g), timing_fn(jnp.mod(g + 0.5, 1.0))
    np.testing.assert_allclose(timing_m, timing[:, ::-1], atol=1e-6)
    np.testing.assert_allclose(dro.timing(jnp.asarray(0.5)), [0.0, 0.0])  # odd at 0.5 too
    np.testing.assert_allclose(dro.timing(jnp.asarray(0.75)), [-0.25, 0.25])
    c = dro.desired_contacts(jnp.array([0.25, 0.75, 0.0, 0.5]), 0.07)
    cdf = lambda x: 0.5 * (1 + math.erf(x / 0.07 / math.sqrt(2)))
    tail = 1 - cdf(0.25)  # Φ's tail a quarter period from the stance/swing switches
    np.testing.assert_allclose(c, [cdf(0.25) ** 2, 2 * tail * cdf(0.75), 0.5, 0.5], atol=1e-6)


def test_ji22_on_hand_values():
    terms = {"a": jnp.asarray(0.3), "b": jnp.asarray(-0.01), "c": jnp.asarray(-0.02),
             "d": jnp.asarray(0.1)}
    scales = {"a": 4.0, "b": -5.0, "c": 4.0, "d": 0.5}  # c: positive scale, values <= 0
    r, p, n = dr.ji22(terms, ("c",), scales, 0.02)
    assert float(p) == pytest.approx(0.4) and float(n) == pytest.approx(-0.03)
    assert float(r) == pytest.approx(0.4 * np.exp(-1.5), rel=1e-6)
    assert set(dr.NONPOSITIVE_TERMS) <= {f.name for f in dataclasses.fields(dr.DribbleRewards)}
    assert len(dataclasses.fields(dr.DribbleRewards)) == 18


def test_ball_drag_formula_and_a_rolling_ball(env):
    """−d v² sign(v) on x and y; in the scene, a ball rolling on the floor under that force
    (applied per policy step from the step's start velocity, as the env does) follows
    v' = −d v²/(1.4 m): a rolling solid sphere's effective mass is m + I/r² = 1.4 m."""
    np.testing.assert_allclose(dr.ball_drag(jnp.array([2.0, -0.5, 3.0]), 0.4), [-1.6, 0.1])
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[2] = 5.0  # the robot far above, out of the way
    bq, bd = env.ball_qpos, env.ball_dof
    d.qpos[bq:bq + 7] = [0, 0, 0.0889, 1, 0, 0, 0]
    v0, drag, mass = 1.5, 0.5, m.body_mass[env.ball_body]
    d.qvel[bd:bd + 6] = [v0, 0, 0, 0, v0 / 0.0889, 0]  # rolling without slipping
    m.opt.gravity[:] = [0, 0, -9.81]
    robot_free = np.r_[0:7]
    vs = []
    for _ in range(50):  # 1 s
        d.xfrc_applied[env.ball_body, :2] = dr.ball_drag(jnp.asarray(d.qvel[bd:bd + 3]), drag)
        for _ in range(go1.N_SUBSTEPS):
            d.qpos[robot_free[:3]] = [0, 0, 5.0]
            d.qvel[:6] = 0
            mujoco.mj_step(m, d)
        vs.append(d.qvel[bd])
    t = np.arange(1, 51) * go1.CTRL_DT
    want = v0 / (1 + drag * v0 * t / (1.4 * mass))
    np.testing.assert_allclose(vs, want, rtol=0.02)
    assert vs[-1] < 0.6 * v0


def _fake_step(env, seed):
    """(prev info, next info, data, sim, kinematics) for `_reward_terms`, from a random
    C-MuJoCo state; ``mirror=True`` builds the mirror image of the same state."""
    rng = np.random.default_rng(seed)
    m, r = env.mj_model, go1.GO1
    qpos = np.array(m.qpos0)
    qpos[0:3] = [0.1, -0.2, 0.3]
    quat = rng.normal(size=4) * [1, 0.1, 0.1, 1]
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[7:19] = np.asarray(r.default_pose) + rng.normal(0, 0.3, 12)
    qpos[env.ball_qpos:env.ball_qpos + 3] = [0.4, 0.15, 0.09]
    qvel = rng.normal(0, 1, m.nv)
    cmd = {"vx": jnp.asarray(0.8), "vy": jnp.asarray(-0.6), "body_height": jnp.asarray(0.0),
           "stance_width": jnp.asarray(0.05), "stance_length": jnp.asarray(0.05),
           "aux": jnp.asarray(0.0)}
    info = {"action": rng.normal(size=12), "prev_action": rng.normal(size=12),
            "target": rng.normal(size=12), "prev_target": rng.normal(size=12),
            "last_qvel": rng.normal(size=12), "gait": jnp.asarray(0.37),
            "ball_obs": jnp.asarray([0.3, 0.2, 0.0]), "cmd": cmd}
    info = {k: jnp.asarray(v) if not isinstance(v, dict) else v for k, v in info.items()}
    nxt = {**info, "target": jnp.asarray(rng.normal(size=12))}
    fnorm = rng.uniform(0, 1, len(r.contact_bodies)) * (rng.uniform(size=13) > 0.5)
    extra = (jnp.asarray(rng.normal(size=12)), jnp.asarray(rng.normal(size=12)),
             jnp.asarray(rng.normal(size=(4, 3))), jnp.asarray(fnorm))
    return qpos, qvel, info, nxt, extra


@pytest.fixture(scope="module")
def terms_fn(env):
    """`Dribble._reward_terms` jitted over the state, with the shoulder bodies as an input."""

    def fn(shoulders, info, nxt, data, sim, k):
        e = copy.copy(env)
        e._shoulders = shoulders
        ns = types.SimpleNamespace
        return e._reward_terms(info, nxt, ns(**data), ns(**sim), ns(**k))

    return jax.jit(fn)


def _terms(env, fn, qpos, qvel, info, nxt, extra, shoulders=None):
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    data = {k: jnp.asarray(getattr(d, k), jnp.float32) for k in (
        "qpos", "qvel", "xpos", "xquat", "cvel", "subtree_com")}
    tau, action, foot_v, fnorm = extra
    ids = env.ids
    k = {"q": data["qpos"][ids.qadr], "qd": data["qvel"][ids.dadr], "fnorm": fnorm,
         "foot_v": foot_v}
    sh = env._shoulders if shoulders is None else shoulders
    return fn(jnp.asarray(sh), info, nxt, data, {"tau": tau, "action": action}, k)


def _mirror(env, qpos, qvel, info, nxt, extra):
    r = go1.GO1
    mq, mv = np.array(qpos), np.array(qvel)
    for x, root, adr, objs in ((mq, r.root_qpos_rep, env.ids.qadr, [env.ball_qpos]),
                               (mv, r.root_qvel_rep, env.ids.dadr, [env.ball_dof])):
        x[:root.size] = root(x[:root.size])
        x[adr] = r.joint_rep(x[adr])
        for i in objs:
            x[i:i + root.size] = root(x[i:i + root.size])
    spec = InfoSpec(tuple(t for t in dr.TASK_INFO.terms if t.name in info))
    mi, mn = spec.mirror(info), spec.mirror(nxt)
    tau, action, foot_v, fnorm = extra
    pairs = env.tracked_index([m.replace("FL", "xx").replace("FR", "FL").replace("xx", "FR")
                               .replace("RL", "yy").replace("RR", "RL").replace("yy", "RR")
                               for m in r.contact_bodies])
    mfoot_v = r.leg_rep(foot_v.T).T * jnp.array([1.0, -1.0, 1.0])
    return mq, mv, mi, mn, (r.joint_rep(tau), r.joint_rep(action), mfoot_v, fnorm[pairs])


def test_every_reward_term_is_mirror_invariant(env, terms_fn):
    """r_i(g·s) = r_i(s) for all 18 terms at random states (float32)."""
    for seed in range(3):
        s = _fake_step(env, seed)
        a, b = _terms(env, terms_fn, *s), _terms(env, terms_fn, *_mirror(env, *s))
        assert len(a) == 18
        for name in a:
            np.testing.assert_allclose(b[name], a[name], rtol=2e-5, atol=1e-7, err_msg=name)
        assert float(a["dribbling_robot_ball_pos"]) > 0 and float(a["torques"]) < 0


def test_the_reference_shoulder_points_break_the_symmetry(env, terms_fn):
    """With the reference's points (FR_thigh_shoulder, and FL's collapsed into the last
    body), the ball-position and approach rewards are not invariant."""
    m = env.mj_model
    last = m.nbody - 2  # the robot's last body (the ball is the scene's last)
    bad = np.array([m.body("FR_thigh").id, last])
    s = _fake_step(env, 0)
    a = _terms(env, terms_fn, *s, shoulders=bad)
    b = _terms(env, terms_fn, *_mirror(env, *s), shoulders=bad)
    assert abs(float(a["dribbling_robot_ball_pos"] - b["dribbling_robot_ball_pos"])) > 1e-3


def test_reset_mirror_and_history_quirk(env, reset):
    s = reset(jax.random.PRNGKey(3))
    assert s.obs.shape == (78,) and s.critic_obs.shape == (84,)
    z = s.data.qpos[2]
    assert z == pytest.approx(0.34) and 0.29 <= float(s.data.qpos[env.ball_qpos + 2]) <= 0.71
    # without DR every tile has the midpoints: friction 2.35, restitution 0.5 (e 0.25)
    np.testing.assert_array_equal(s.info["tile_restitution"], 0.5)
    assert float(env.ball_restitution(s.info)) == 0.25

    @jax.jit
    def mirror_and_observe(state):
        m = env.mirror_state(state)
        return m, jnp.concatenate(env.observe(m.data, m.info))

    mirrored, obs_m = mirror_and_observe(s)
    np.testing.assert_allclose(obs_m, env.symmetry.critic_obs(s.critic_obs), atol=1e-6)
    # the ball's free joint is mirrored: y → −y, quaternion (w, −x, y, −z)
    bq = env.ball_qpos
    np.testing.assert_allclose(mirrored.data.qpos[bq:bq + 3],
                               s.data.qpos[bq:bq + 3] * jnp.array([1, -1, 1]))
    # history: zeroed at a reset by default; carried on with history_reset=False
    f = dro.FRAME_SPEC.size
    old = s.replace(obs=jnp.arange(3 * f, dtype=jnp.float32),
                    critic_obs=jnp.arange(3 * f + 6, dtype=jnp.float32))
    new = s.replace(obs=jnp.concatenate([jnp.zeros(2 * f), s.obs]),
                    critic_obs=jnp.concatenate([jnp.zeros(2 * f), s.critic_obs]))
    np.testing.assert_array_equal(env.carry_over(old, new).obs, new.obs)
    quirk = dr.Dribble(dataclasses.replace(env.config, history_reset=False), randomize=False)
    got = quirk.carry_over(old, new)
    np.testing.assert_array_equal(got.obs, jnp.concatenate([old.obs[f:], s.obs]))
    np.testing.assert_array_equal(got.critic_obs[-6:], s.critic_obs[-6:])


def test_reset_and_reward_terms_are_golden(env, reset, terms_fn):
    """Two resets and every reward term of three random states agree bit for bit with
    tests/golden/dribble.npz (`golden_record.dribble_parts`, on this module's compiled
    functions; the step with DR, in the wrapper stack: tests/test_golden.py)."""
    got = golden_record.dribble_parts(
        env, reset, lambda seed: _terms(env, terms_fn, *_fake_step(env, seed)))
    # bit-identical on this machine (max error 0); 1e-5 for another CPU's rounding (CI)
    golden_record.compare(got, "dribble.npz", rtol=1e-5, atol=1e-5)


def test_registry_and_config():
    assert "dribble" in E.names()
    cfg = E.make_config("dribble", vel_range=1.0)
    assert cfg.vel_range == 1.0 and cfg.history_length == 15 and cfg.episode_length == 2000
    with pytest.raises(E.ConfigError):
        E.make_config("dribble", ball_radius=0.1)


# --------------------------------------------------------------------------- slow


def _roll(step, state, actions):
    out = []
    for a in actions:
        state = step(state, a)
        out.append(state)
    return state, jax.tree.map(lambda *x: np.stack(x), *jax.device_get(out))


@pytest.mark.slow
def test_mirrored_rollouts_with_the_ball_stay_mirrored(env):
    """5 warm-up steps, then 15 steps from s and from its mirror image with mirrored
    actions: observations, every reward term and terminations agree (float32 rounding).
    Kept under 25 steps: the timing pair jumps at g = 0 and 0.5, where float rounding of
    the two clocks could land on different sides."""
    step = jax.jit(env.step)
    ka, kb = jax.random.split(jax.random.PRNGKey(11))
    acts = 0.5 * jax.random.normal(kb, (20, 12))
    s, _ = _roll(step, jax.jit(env.reset)(ka), acts[:5])
    m = jax.jit(env.mirror_state)(s)
    rho, rho_a = env.symmetry.critic_obs, env.symmetry.action
    _, traj = _roll(step, s, acts[5:])
    _, mtraj = _roll(step, m, jax.vmap(rho_a)(acts[5:]))
    err = np.max(np.abs(mtraj.critic_obs - jax.vmap(rho)(traj.critic_obs)), axis=-1)
    print("mirror obs error per step:", err)
    assert float(err.max()) < 1e-5  # measured 4.8e-7 (float32)
    for name in traj.metrics:
        if name.startswith("reward/"):
            np.testing.assert_allclose(mtraj.metrics[name], traj.metrics[name], rtol=1e-3,
                                       atol=1e-6, err_msg=name)
    np.testing.assert_allclose(mtraj.reward, traj.reward, rtol=1e-3, atol=1e-6)
    np.testing.assert_array_equal(mtraj.terminated, traj.terminated)
    bq = env.ball_qpos
    np.testing.assert_allclose(mtraj.data.qpos[:, bq + 1], -traj.data.qpos[:, bq + 1], atol=1e-4)
    # with the ball's drag (xfrc_applied): a checkpoint's integration state is all a step
    # reads of the physics (tests/physics_state.py)
    assert_steps_read_only_the_integration_state(step, s, jax.jit(env.reset)(kb), acts[5:8])
    # actions are clipped at ±10 (the reference's clip_actions), not the layer's ±100
    # (two steps: the 30 ms delay holds an action back for 6 substeps)
    big, edge, inside = (step(step(s, jnp.full(12, v)), jnp.full(12, v))
                         for v in (50.0, 10.0, 9.0))
    np.testing.assert_array_equal(big.data.qpos, edge.data.qpos)
    assert np.abs(np.asarray(edge.data.qpos) - np.asarray(inside.data.qpos)).max() > 1e-6


@pytest.mark.slow
def test_vector_env_with_history_runs_finite():
    vec = E.make("dribble", num_envs=2)
    assert vec.obs_size == 15 * 78 and vec.critic_obs_size == 15 * 78 + 6
    step = jax.jit(vec.step)
    s = jax.jit(vec.reset)(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(s.obs[:, :14 * 78], 0.0)
    for i in range(10):
        s = step(s, 0.3 * jax.random.normal(jax.random.PRNGKey(i), (2, 12)))
    assert np.isfinite(np.asarray(s.obs)).all() and np.isfinite(np.asarray(s.reward)).all()
    assert np.all(np.asarray(s.reward) >= 0)
    assert float(jnp.abs(s.data.xfrc_applied[:, -1, :2]).max()) > 0  # the drag acts


@pytest.mark.slow
def test_pushes_kick_the_robot_not_the_ball():
    """push=True (off in the reference) kicks the root's v_xy by U(±push_vel) after the
    physics of a step; nothing else of the physics changes (~40 s: two step compiles)."""
    on = E.make("dribble", randomize=True, push=True, push_interval=1, push_vel=0.5)
    off = E.make("dribble", randomize=True, push=False)
    s = jax.jit(on.reset)(jax.random.PRNGKey(0))
    a = jnp.zeros(on.action_size)
    pushed, plain = jax.jit(on.step)(s, a), jax.jit(off.step)(s, a)
    dv = np.asarray(pushed.data.qvel[:2] - plain.data.qvel[:2])
    assert np.all(np.abs(dv) <= 0.5 + 1e-6) and np.abs(dv).max() > 1e-3, dv
    np.testing.assert_array_equal(pushed.data.qvel[2:], plain.data.qvel[2:])  # the ball too
    np.testing.assert_array_equal(pushed.data.qpos, plain.data.qpos)
