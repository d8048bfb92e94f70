"""stand_turn: layout vs the reference observation layout (docs/deviations.md), reset, mirror, curricula, PD law replay, mirrored
rollouts. MJX jit on CPU costs ~15 s–2 min per distinct function, so the pure-env
rollouts share one jitted step and the VecEnv tests one jitted rollout."""

import copy
import math
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from physics_state import assert_steps_read_only_the_integration_state

import symmrl.envs as E
from symmrl.envs import legged as lg
from symmrl.envs import stand_turn_obs as sto
from symmrl.envs.base import State
from symmrl.envs.robots import cyberdog2 as cd2
from symmrl.envs.stand_turn import CONTACT_BODIES, EXTRAS_SPEC, StandTurnRewards

# shares the session's compiled stand_turn step (conftest `pure_step`) on one xdist worker
pytestmark = pytest.mark.xdist_group("stand_turn_pure")

REWARD_SCALES = StandTurnRewards()


def _expected_frame_rep():
    """Spec §4: negate 1, 4, 6, 8; ρ_Q on 9–20, 21–32, 33–44; swap (45, 46)."""
    perm, sign = list(range(47)), [1] * 47
    for i in (1, 4, 6, 8):
        sign[i] = -1
    for off in (9, 21, 33):
        for i in range(12):
            perm[off + i] = off + cd2.JOINT_REP.perm[i]
            sign[off + i] = cd2.JOINT_REP.sign[i]
    perm[45], perm[46] = 46, 45
    return perm, sign


def test_frame_and_critic_rep_match_spec():
    env = E.make("stand_turn", num_envs=2)
    assert (env.obs_size, env.critic_obs_size, env.action_size) == (141, 176, 12)
    perm, sign = _expected_frame_rep()
    rep = env.symmetry.critic_obs.generators[0]
    for f in range(3):
        assert list(rep.perm[47 * f:47 * f + 47]) == [p + 47 * f for p in perm]
        assert list(rep.sign[47 * f:47 * f + 47]) == sign
    ext_perm, ext_sign = list(range(141, 176)), [1] * 35
    for i in (142, 144, 146, 162):
        ext_sign[i - 141] = -1
    for off in (149, 152, 155, 158):  # leg swap of the 12 joint frictions, no signs
        for i in range(3):
            ext_perm[off + i - 141] = {149: 152, 152: 149, 155: 158, 158: 155}[off] + i
    for a in range(166, 176, 2):
        ext_perm[a - 141], ext_perm[a + 1 - 141] = a + 1, a
    assert list(rep.perm[141:]) == ext_perm and list(rep.sign[141:]) == ext_sign
    assert env.symmetry.action.generators[0] == cd2.JOINT_REP


def test_config_and_registry():
    env = E.make("stand_turn", randomize=False, eval_turn=float(np.pi / 2), push=False)
    assert env.config.eval_turn == pytest.approx(np.pi / 2) and not env._push
    with pytest.raises(E.ConfigError):
        E.make("stand_turn", no_such_key=1)


def test_solver_iteration_overrides():
    """None keeps the MJCF's <option>; an int reaches the MJX model; < 1 is refused."""
    base = E.make("stand_turn", randomize=False)
    assert (base.mjx_model.opt.iterations, base.mjx_model.opt.ls_iterations) == (2, 4)
    env = E.make("stand_turn", randomize=False, solver_iterations=1, ls_iterations=6)
    assert (env.mjx_model.opt.iterations, env.mjx_model.opt.ls_iterations) == (1, 6)
    assert env.mj_model.opt.iterations == 1
    with pytest.raises(ValueError, match="solver_iterations must be None or >= 1"):
        E.make("stand_turn", solver_iterations=0)
    assert base.mjx_model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    cg = E.make("stand_turn", randomize=False, solver="CG")
    assert cg.mjx_model.opt.solver == mujoco.mjtSolver.mjSOL_CG
    with pytest.raises(ValueError, match=r"solver must be None or one of \('Newton', 'CG'\)"):
        E.make("stand_turn", solver="PGS")
    np.testing.assert_array_equal(base.mj_model.dof_armature, 0.0)
    arm = E.make("stand_turn", randomize=False, armature=0.005)
    np.testing.assert_allclose(np.asarray(arm.mjx_model.dof_armature[6:]), 0.005, rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(arm.mjx_model.dof_armature[:6]), 0.0)  # base
    with pytest.raises(ValueError, match="armature must be None or >= 0"):
        E.make("stand_turn", armature=-0.1)


def test_physics_profiles_set_the_solver_and_fields_override_them():
    fast = E.make("stand_turn", randomize=False, physics="fast")
    m = fast.mj_model
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_CG and m.opt.iterations == 1
    np.testing.assert_allclose(m.dof_armature[6:], 0.005)
    assert mjx.make_data(fast.mjx_model)._impl.contact.dist.shape == (6,)  # support contacts
    ref = E.make("stand_turn", randomize=False)  # "reference": the MJCF, all contacts
    assert ref.config.physics == "reference"
    assert ref.mj_model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert ref.mj_model.opt.iterations == 2 and not ref.mj_model.dof_armature.any()
    mixed = E.make("stand_turn", randomize=False, physics="fast", solver_iterations=2,
                   solver_contacts="all")
    assert mixed.mj_model.opt.iterations == 2 and mixed.mj_model.opt.solver == m.opt.solver
    assert mjx.make_data(mixed.mjx_model)._impl.contact.dist.shape[0] > 6
    with pytest.raises(ValueError, match=r"physics must be one of \('reference', 'fast'\)"):
        E.make("stand_turn", physics="quick")


def test_reset_shapes_and_mirror_of_reset(pure, pure_reset):
    s = pure_reset(jax.random.PRNGKey(1))
    assert s.obs.shape == (47,) and s.critic_obs.shape == (82,)
    assert bool(jnp.all(jnp.isfinite(s.critic_obs)))
    np.testing.assert_allclose(s.data.qpos[2], 0.11)
    m = pure.mirror_state(s)
    frame, extras = pure.observe(m.data, m.info)
    rho = pure.symmetry.critic_obs
    np.testing.assert_allclose(jnp.concatenate([frame, extras]), rho(s.critic_obs), atol=1e-6)
    np.testing.assert_allclose(m.critic_obs, rho(s.critic_obs), atol=0)
    back = pure.mirror_state(m)  # an involution
    for a, b in zip(jax.tree.leaves(back), jax.tree.leaves(s)):
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_eval_turn_command(pure_reset):
    env = E.make("stand_turn", randomize=False, eval_turn=float(np.pi / 2))
    s = jax.jit(env.reset)(jax.random.PRNGKey(2))
    cmd = s.info["cmd"]
    assert float(cmd["vx"]) == 0 and float(cmd["vy"]) == 0
    assert float(cmd["heading"]) == pytest.approx(np.pi / 2, abs=1e-5)


def _fake_batch(pure, step, done, ret, track):
    b = done.shape[0]
    sh = {"step": jnp.full((b,), step, jnp.int32), "cl": jnp.full((b,), 0.6),
          "cmd_range": jnp.tile(jnp.array([-0.3, 0.3, 0.0, 0.0]), (b, 1))}
    info = {"shared": sh, "episode_return": ret, "final_track_lin": track}
    z = jnp.zeros(b)
    return State(data=None, obs=z, critic_obs=z, reward=z, terminated=done, truncated=z,
                 info=info)


def test_update_shared_curricula(pure):
    env = E.make("stand_turn")
    done = jnp.array([1.0, 0.0, 1.0, 0.0])
    good = 0.9 * REWARD_SCALES.tracking_lin_vel * 0.02 * 1000
    s = env.update_shared(_fake_batch(env, 1000, done, jnp.array([1.0, -5, 1, -5]),
                                      jnp.array([good, 0, good, 0])))
    sh = s.info["shared"]
    np.testing.assert_allclose(sh["cl"], 0.8, atol=1e-6)
    np.testing.assert_allclose(sh["cmd_range"], np.tile([-0.5, 0.5, 0, 0], (4, 1)), atol=1e-6)
    s = env.update_shared(_fake_batch(env, 1001, done, jnp.ones(4), jnp.full(4, good)))
    np.testing.assert_allclose(s.info["shared"]["cl"], 0.6, atol=1e-6)
    wide = E.make("stand_turn", widen_vy=True)
    s = wide.update_shared(_fake_batch(wide, 1000, done, jnp.ones(4), jnp.full(4, good)))
    np.testing.assert_allclose(s.info["shared"]["cmd_range"][0], [-0.5, 0.5, -0.2, 0.2], 1e-6)
    s = E.make("stand_turn", curriculum=False).update_shared(
        _fake_batch(env, 1000, done, jnp.ones(4), jnp.full(4, good)))
    np.testing.assert_allclose(s.info["shared"]["cl"], 0.6)


# --------------------------------------------------------------------------- rollouts: pure env
# One jitted step (~15 s to compile on CPU; the session's `pure_step`, tests/conftest.py)
# shared by every pure-env rollout below.


def _roll(step, state, actions):
    """Python loop over the jitted step: (final state, stacked per-step states)."""
    out = []
    for a in actions:
        state = step(state, a)
        out.append(state)
    # stacked on the host: an eager jnp.stack compiles one XLA program per leaf shape
    # (~300 compiles, 60 s on 2 cores for a 5-step rollout)
    return state, jax.tree.map(lambda *x: np.stack(x), *jax.device_get(out))


def _mirror_errors(pure, step, key, warmup, steps):
    ka, kb = jax.random.split(key)
    acts = 0.5 * jax.random.normal(kb, (warmup + steps, 12))
    # jitted reset and mirror: their outputs match the step's (eager outputs are committed
    # arrays, and jit retraces the step for them: one more 16 s compile on 2 cores)
    s, _ = _roll(step, jax.jit(pure.reset)(ka), acts[:warmup])  # into a non-trivial state
    m = jax.jit(pure.mirror_state)(s)
    rho, rho_a = pure.symmetry.critic_obs, pure.symmetry.action
    frame, extras = pure.observe(m.data, m.info)
    err0 = float(jnp.max(jnp.abs(jnp.concatenate([frame, extras]) - rho(s.critic_obs))))
    _, traj = _roll(step, s, acts[warmup:])
    _, mtraj = _roll(step, m, jax.vmap(rho_a)(acts[warmup:]))
    err = jnp.max(jnp.abs(mtraj.critic_obs - jax.vmap(rho)(traj.critic_obs)), axis=-1)
    rerr = jnp.abs(mtraj.reward - traj.reward)
    return err0, np.asarray(err), np.asarray(rerr), traj, mtraj


# Tolerances (random actions 0.5·N(0, 1), contacts made and broken every few steps).
# float64 MJX: obs(mirror(s)) = ρ obs(s) to 4e-16 and the mirrored rollout stays within
# 1e-14 for 20 steps, so the env (model, contacts, delay, DR, clock, commands) is exactly
# symmetric and float32 differences are rounding only. float32 (measured): 5e-7 at step 0,
# ≤ 1.1e-6 to step 5, ≤ 2e-6 to step 10, ≤ 6e-6 to step 20 (slow growth, no chaos).
# Bounds: 1e-5 up to 5 steps, 1e-4 up to 20 (≥ 10× the measured error; the old
# control bug, torque fed to the position servos, gave 0.23 at step 10).
def _check_mirror(err0, err, rerr, traj, mtraj, tol):
    print("mirror obs error per step:", err, "initial", err0)
    assert err0 < 2e-6
    assert float(np.max(err)) < tol
    assert float(np.max(rerr)) < tol
    np.testing.assert_array_equal(mtraj.terminated, traj.terminated)
    contacts_rep = EXTRAS_SPEC.term("contacts").rep
    np.testing.assert_array_equal(mtraj.info["contacts"], jax.vmap(contacts_rep)(traj.info["contacts"]))


def test_mirrored_rollouts_stay_mirrored_short(pure, pure_step):
    """Default-suite variant: 5 mirrored steps after 3 warm-up steps."""
    _check_mirror(*_mirror_errors(pure, pure_step, jax.random.PRNGKey(7), 3, 5), tol=1e-5)


@pytest.fixture(scope="module")
def support():
    env = E.make("stand_turn", randomize=False, solver_contacts="support")
    return env, jax.jit(env.step)


@pytest.mark.slow  # opt-in mode; ~40 s on 2 cores (the default mode's check runs always)
def test_support_contacts_mirrored_rollouts(support):
    """solver_contacts='support' (6 solver contacts, the rest geometric) is as symmetric."""
    env, step = support
    assert mjx.make_data(env.mjx_model)._impl.contact.dist.shape == (6,)
    _check_mirror(*_mirror_errors(env, step, jax.random.PRNGKey(7), 3, 5), tol=1e-5)


@pytest.mark.slow  # opt-in profile, ~30 s on 2 cores
def test_fast_physics_mirrored_rollouts():
    """physics='fast' (CG, 1 iteration, armature, support contacts) is as symmetric: to
    1e-5 on AVX2 CPUs; on an AVX-512 one (session 20) the float32 rounding of the mirrored
    step differs by up to 2.4e-5 after 5 steps (the same at 3bdd5dd), so the bound is 5e-5."""
    env = E.make("stand_turn", randomize=False, physics="fast")
    _check_mirror(*_mirror_errors(env, jax.jit(env.step), jax.random.PRNGKey(7), 3, 5), tol=5e-5)


@pytest.mark.slow  # ~30 s on 2 cores; the opt-in support contacts (not the default)
def test_support_contacts_flag_what_the_solver_would(pure, pure_step, support):
    """Upside down at rest, head_top 1 mm in the floor (t = 40): the geometric contact
    gives the same contact flags (critic extras) and termination as the solver's force
    (which holds the robot up; in 'support' mode it sinks, 2.5 mm in this step)."""
    env, step = support
    flags = []
    for e, st in ((pure, pure_step), (env, step)):
        s = jax.jit(e.reset)(jax.random.PRNGKey(0))
        # head_top sphere (r 0.02) at z = +0.18 on the trunk: upside down its bottom is at
        # base z - 0.20
        qpos = s.data.qpos.at[2].set(0.199).at[3:7].set(jnp.array([0.0, 1.0, 0.0, 0.0]))
        data = s.data.replace(qpos=qpos, qvel=jnp.zeros_like(s.data.qvel))
        s = s.replace(data=data, info={**s.info, "t": jnp.asarray(40)})
        out = st(s, jnp.zeros(12))
        flags.append(np.asarray(out.info["contacts"]))
        assert float(out.terminated) == 1.0 and float(out.metrics["term/contact"]) == 1.0
        # how it ended (episode/... in metrics.csv): by contact, of the trunk, after t = 31
        end = {k.removeprefix("end/"): float(v) for k, v in out.metrics.items()
               if k.startswith("end/")}
        bodies = {k for k, v in end.items() if k.startswith("terminated_by/contact_") and v}
        assert bodies == {f"terminated_by/contact_{sto.TERMINATE_BODIES[0]}"}, bodies
        assert end["terminated_by/contact"] == 1.0  # (the joint-limit rule may hold too)
        assert end["terminated_late"] == 1.0 and end["terminated_early"] == 0.0
    assert flags[0][0] == 1.0 and flags[0][1:].sum() == 0  # "base" is the first body
    np.testing.assert_array_equal(flags[0], flags[1])


@pytest.mark.slow  # opt-in mode; compiles its own step (~25-45 s on 2 cores)
def test_support_contacts_same_physics_while_they_are_apart(pure_reset, pure_step, support):
    """While every geometric geom stays clear of the floor, 'support' and 'all' are the
    same physics: 30 steps from the sit start with the same random actions agree to
    1e-4 in qpos (measured 7e-6 worst of 3 seeds), with equal rewards and terminations
    (both end at t = 31, when the front feet may no longer touch)."""
    env, step = support
    x, y = pure_reset(jax.random.PRNGKey(1)), jax.jit(env.reset)(jax.random.PRNGKey(1))
    actions = 0.5 * jax.random.normal(jax.random.PRNGKey(101), (31, 12))
    for t in range(31):
        x, y = pure_step(x, actions[t]), step(y, actions[t])
        dist = lg.floor_distance(env.mj_model, env._geo_geoms, y.data.geom_xpos,
                                 y.data.geom_xmat)
        assert float(dist.min()) > 0.01, t  # the comparison's premise
        np.testing.assert_allclose(y.data.qpos, x.data.qpos, atol=1e-4, err_msg=str(t))
        assert float(x.reward) == pytest.approx(float(y.reward), abs=1e-6)
        assert bool(x.terminated) == bool(y.terminated), t
    assert bool(x.terminated)


@pytest.mark.slow
def test_mirrored_rollouts_stay_mirrored(pure, pure_step):
    _check_mirror(*_mirror_errors(pure, pure_step, jax.random.PRNGKey(7), 10, 20), tol=1e-4)


@pytest.mark.slow
def test_mirrored_rollouts_stay_mirrored_with_dr():
    """DR on (per-env masses, COM, frictions, damping, kp_f/kd_f mirrored with the state);
    pushes and obs noise off (independent draws, not mirrored)."""
    env = E.make("stand_turn", randomize=True, push=False)
    env._noise = False
    _check_mirror(*_mirror_errors(env, jax.jit(env.step), jax.random.PRNGKey(8), 5, 10),
                  tol=1e-4)


_X64_SCRIPT = """
import jax
jax.config.update("jax_enable_x64", True)
import sys, numpy as np
sys.path.insert(0, {here!r})
import symmrl.envs as E
from test_stand_turn import _mirror_errors
pure = E.make("stand_turn", randomize=False)
err0, err, rerr, traj, mtraj = _mirror_errors(pure, jax.jit(pure.step), jax.random.PRNGKey(7),
                                              10, 20)
assert traj.critic_obs.dtype == np.float64
print("X64", err0, float(np.max(err)), float(np.max(rerr)))
"""


@pytest.mark.slow
def test_mirrored_rollouts_float64_exact():
    """float64 MJX (own process: x64 is global): symmetric to rounding for 20 steps."""
    import os
    import subprocess
    import sys
    here = os.path.dirname(os.path.abspath(__file__))
    out = subprocess.run([sys.executable, "-c", _X64_SCRIPT.format(here=here)],
                         capture_output=True, text=True, timeout=900, check=False)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("X64")]
    assert out.returncode == 0 and line, out.stderr[-3000:]
    err0, err, rerr = map(float, line[0].split()[1:])
    print("float64 mirror errors: initial", err0, "max obs", err, "max reward", rerr)
    assert err0 < 1e-12 and err < 1e-10 and rerr < 1e-10


@pytest.mark.slow
def test_step_torque_is_delayed_pd_law(pure, pure_reset, pure_step):
    """Replays one policy step with the PD law and the delay written out here in numpy.

    Physics is the same MJX step (on the nominal model with the gains written here), so
    the env's substep loop, delay buffer, lags, gains and ctrl assignment are compared
    alone; C MuJoCo checks at every substep that the servos' ``actuator_force`` is the
    law ``clip(Kp kp_f (target − q) − Kd kd_f q̇, ±12)`` at that substep's q, q̇.
    """
    s0 = pure_reset(jax.random.PRNGKey(3))
    acts = 0.3 * jax.random.normal(jax.random.PRNGKey(4), (6, 12))
    s, _ = _roll(pure_step, s0, acts[:5])
    kp, kd = np.linspace(0.8, 1.2, 12), np.linspace(1.2, 0.8, 12)[::-1].copy()
    kd = np.roll(kd, 5)  # not mirror-symmetric, not monotone
    s = s.replace(info={**s.info, "motor": {"kp_f": jnp.asarray(kp, jnp.float32),
                                            "kd_f": jnp.asarray(kd, jnp.float32)}})
    s1 = pure_step(s, acts[5])

    gain = np.array(pure._nominal_model.actuator_gainprm)
    bias = np.array(pure._nominal_model.actuator_biasprm)
    gain[:, 0], bias[:, 1], bias[:, 2] = 30.0 * kp, -30.0 * kp, -3.0 * kd
    model = pure._nominal_model.replace(actuator_gainprm=jnp.asarray(gain),
                                        actuator_biasprm=jnp.asarray(bias))
    mj = copy.deepcopy(pure.mj_model)
    mj.geom_friction[pure.ids.floor, 0] = lg.physx_friction(2.0, cd2.FLOOR_FRICTION)
    mj.actuator_gainprm[:], mj.actuator_biasprm[:] = gain, bias
    dc = mujoco.MjData(mj)
    mstep = jax.jit(mjx.step)

    d = s.data
    buf = np.asarray(s.info["delay"]["buf"]).copy()
    lag = np.asarray(s.info["delay"]["lag"]).copy()
    fz = np.asarray(s.info["feet_z"]).copy()
    a = np.asarray(acts[5])
    lags, taus = [], []
    for _ in range(4):
        buf = np.concatenate([buf[1:], a[None]])
        target_lag = np.repeat(np.where(fz > cd2.FOOT_RADIUS, 6, 1), 3)
        lag = np.minimum(target_lag, lag + 1)
        applied = buf[6 - lag, np.arange(12)]
        q, qd = np.asarray(d.qpos[pure.ids.qadr]), np.asarray(d.qvel[pure.ids.dadr])
        target = cd2.DEFAULT_ANGLES + 0.25 * applied
        tau = np.clip(30.0 * kp * (target - q) - 3.0 * kd * qd, -12.0, 12.0)
        dc.qpos[:], dc.qvel[:], dc.ctrl[:] = np.asarray(d.qpos), np.asarray(d.qvel), target
        mujoco.mj_forward(mj, dc)
        np.testing.assert_allclose(dc.actuator_force, tau, atol=1e-5)  # servo = law (f32 gains)
        d = mstep(model, d.replace(ctrl=jnp.asarray(target, jnp.float32)))
        np.testing.assert_allclose(d.actuator_force, tau, atol=2e-4)
        fz = np.asarray(d.xpos[pure.ids.feet, 2])
        lags.append(lag.copy())
        taus.append(tau)
    assert len({tuple(x) for x in lags}) > 1 or np.any(lags[-1] > 1)  # the delay matters here
    assert np.any(np.abs(taus[-1]) < 12.0)
    np.testing.assert_array_equal(np.asarray(s1.info["delay"]["lag"]), lag)
    np.testing.assert_allclose(np.asarray(s1.info["delay"]["buf"]), buf, atol=0)
    np.testing.assert_allclose(np.asarray(s1.data.ctrl), target, atol=1e-6)
    np.testing.assert_allclose(np.asarray(s1.data.actuator_force), taus[-1], atol=2e-4)
    np.testing.assert_allclose(s1.metrics["reward/torque_limits"] / (
        REWARD_SCALES.torque_limits * 0.02 * s.info["shared"]["cl"]), np.sum(np.maximum(np.abs(taus[-1]) - 6, 0)),
        rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(s1.data.qpos), np.asarray(d.qpos), atol=1e-5)
    np.testing.assert_allclose(np.asarray(s1.data.qvel), np.asarray(d.qvel), atol=1e-3)


# --------------------------------------------------------------------------- slow: VecEnv


@pytest.fixture(scope="module")
def vec():
    return E.make("stand_turn", num_envs=2, episode_length=40)


@pytest.fixture(scope="module")
def vec_roll(vec):
    def roll(key, scale, blow_at):
        s = vec.reset(key)

        def body(s, x):
            i, k = x
            qvel = s.data.qvel.at[0].set(jnp.where(i == blow_at, jnp.inf, s.data.qvel[0]))
            s = s.replace(data=s.data.replace(qvel=qvel))
            a = scale * jax.random.normal(k, (2, 12))
            s = vec.step(s, a)
            out = (s.obs, s.critic_obs, s.reward, s.terminated, s.truncated,
                   s.metrics["nan_resets"], s.info["episode_step"],
                   sum(v for n, v in s.metrics.items() if n.startswith("reward/")))
            return s, out
        n = 200
        return jax.lax.scan(body, s, (jnp.arange(n), jax.random.split(key, n)))
    return jax.jit(roll)


@pytest.mark.slow
def test_vec_rollout_finite_deterministic_truncation_nan_guard(vec_roll):
    key = jax.random.PRNGKey(0)
    _, out = vec_roll(key, 0.3, -1)
    obs, cobs, rew, term, trunc, _nan, ep, total = out
    assert obs.shape == (200, 2, 141) and cobs.shape == (200, 2, 176)
    assert bool(jnp.all(jnp.isfinite(cobs))) and bool(jnp.all(jnp.isfinite(rew)))
    # reward clipping at ≥ 0: reward = max(Σ scaled terms, 0)
    assert bool(jnp.all(rew >= 0))
    np.testing.assert_allclose(rew, jnp.maximum(total, 0.0), atol=1e-6)
    # truncation only at the limit, never together with termination
    assert bool(jnp.all(trunc * term == 0))
    assert bool(jnp.all(jnp.where(trunc > 0, ep == 0, True)))  # auto-reset restarted count
    # same key → same trajectory
    _, again = vec_roll(key, 0.3, -1)
    np.testing.assert_array_equal(again[1], cobs)
    # NaN guard: env 0 blows up at step 5, terminates and resets; env 1 is unaffected
    _, blown = vec_roll(key, 0.3, 5)
    assert float(blown[5][5, 0]) == 1.0 and float(blown[3][5, 0]) == 1.0
    assert bool(jnp.all(jnp.isfinite(blown[1])))
    np.testing.assert_array_equal(blown[1][:, 1], cobs[:, 1])


@pytest.mark.slow
def test_vec_truncates_at_limit_with_zero_actions(vec_roll):
    _, out = vec_roll(jax.random.PRNGKey(5), 0.0, -1)
    term, trunc, _ep = out[3], out[4], out[6]
    # an env that survives its first 40 steps is truncated exactly at step 40
    for e in range(2):
        first_end = int(jnp.argmax((term[:, e] + trunc[:, e]) > 0))
        if float(trunc[first_end, e]) > 0:
            assert first_end == 39
    assert float(jnp.sum(trunc)) > 0 or float(jnp.sum(term)) > 0


def test_command_rounding_is_vx_only():
    """Reference `_resample_commands`: only vx is discretized to 0.1; a widened vy range
    (``widen_vy``) gives continuous lateral commands."""
    env = E.make("stand_turn", randomize=False, widen_vy=True)
    v = env._vel_from_u(jnp.array([0.37, 0.37]), jnp.array([-0.5, 0.5, -0.2, 0.2]))
    assert float(v["vx"]) == pytest.approx(-0.1, abs=1e-6)  # −0.13 → −0.1
    assert float(v["vy"]) == pytest.approx(-0.2 + 0.37 * 0.4, abs=1e-6)  # not rounded


def test_reset_pose_on_floor_and_first_steps_sane(pure, pure_reset, pure_step):
    """Sit pose at z = 0.11 (reference): feet spheres 1–3 cm into the floor, nothing else
    touching; zero actions then stand the robot up on four feet within 10 steps without
    terminating (measured: z 0.11 → 0.216, front-foot flags on, rear feet loaded)."""
    s = pure_reset(jax.random.PRNGKey(0))
    mj, ids = pure.mj_model, pure.ids
    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = np.asarray(s.data.qpos), np.asarray(s.data.qvel)
    mujoco.mj_forward(mj, d)
    feet_z = d.xpos[ids.feet, 2]
    assert float(s.data.qpos[2]) == pytest.approx(0.11, abs=1e-6)
    assert np.all(feet_z - cd2.FOOT_RADIUS < -0.004) and np.all(feet_z - cd2.FOOT_RADIUS > -0.035)
    touching = {mj.geom(c.geom2).name for c in d.contact[:d.ncon] if c.dist < 0}
    assert touching <= set(cd2.FOOT_NAMES) and len(touching) >= 3
    z = []
    for _ in range(10):
        s = pure_step(s, jnp.zeros(12))
        assert float(s.terminated) == 0.0 and bool(jnp.isfinite(s.reward))
        z.append(float(s.data.qpos[2]))
    assert 0.18 < z[-1] < 0.26 and z[-1] > z[0]
    flags = dict(zip(CONTACT_BODIES, np.asarray(s.info["contacts"])))
    assert flags["FR_foot"] == 1 and flags["FL_foot"] == 1 and flags["base"] == 0
    assert float(s.metrics["reward/rear_air"]) == 0.0  # both rear feet carry load
    assert np.all(np.asarray(s.data.xpos[ids.feet, 2]) < 0.03)


def _rest_joint_speed(step, state, steps=100, settle=40) -> float:
    """Max |q̇| (rad/s) over steps settle..steps of zero actions from the sit start."""
    peak = 0.0
    for i in range(steps):
        state = step(state, jnp.zeros(12))
        if i >= settle:
            peak = max(peak, float(jnp.abs(state.data.qvel[6:]).max()))
    return peak


def test_default_solver_settles_at_rest(pure_reset, pure_step):
    """Zero actions: the robot stands on four feet and comes to rest (2 Newton iterations:
    max |q̇| 0.047 rad/s over steps 40-100, measured; 1 iteration chatters, see below)."""
    assert _rest_joint_speed(pure_step, pure_reset(jax.random.PRNGKey(0))) < 0.2


@pytest.mark.slow  # opt-in profile; compiles its own step (~25-45 s on 2 cores)
def test_fast_physics_comes_to_rest():
    """physics="fast": one CG iteration with rotor inertia (armature 0.005 kg m²,
    Playground Go1's value) settles; without the armature one iteration chatters (CG:
    median 2.1 rad/s over steps 40-100, 16 envs; Newton: 5.5; CPU, 2026-12-14,
    benchmarks/physics_transfer.py)."""
    env = E.make("stand_turn", randomize=False, physics="fast")
    assert _rest_joint_speed(jax.jit(env.step), jax.jit(env.reset)(jax.random.PRNGKey(0))) < 0.2


@pytest.mark.slow
def test_one_newton_iteration_chatters_at_rest():
    """Why the MJCF keeps iterations=2: with 1 the standing robot never settles (max |q̇|
    6.2 rad/s over steps 40-100, 8.99 with solver_contacts='all', 5.3 with 10 line-search
    steps; measured on the CPU, 2026-12-13), though it is 1.48x faster on an H100."""
    env = E.make("stand_turn", randomize=False, solver_iterations=1)
    assert _rest_joint_speed(jax.jit(env.step), jax.jit(env.reset)(jax.random.PRNGKey(0))) > 1.0


def test_holding_the_sit_pose_ends_by_the_joint_limit_rule(pure, pure_reset, pure_step):
    """The sit pose puts the calves (135°) near their 145° limit: a policy that holds it
    (a = (q − q0)/0.25) is ended at t = 4 by "joint within 5° of its limit (t > 3)", and
    ``term/*`` names that cause alone (measured with 64 randomised envs: all at t = 4)."""
    s = pure_reset(jax.random.PRNGKey(1))
    qadr = pure.ids.qadr
    for t in range(1, 5):
        hold = cd2.CYBERDOG2.action_for_targets(s.data.qpos[qadr])
        s = pure_step(s, hold)
        causes = {k: float(v) for k, v in s.metrics.items() if k.startswith("term/")}
        assert set(causes) == {"term/contact", "term/joint_limit", "term/stand_air",
                               "term/abrupt"}
        assert float(s.terminated) == float(any(causes.values()))
        if t < 4:
            assert float(s.terminated) == 0.0
    assert float(s.terminated) == 1.0
    assert causes == {"term/contact": 0.0, "term/joint_limit": 1.0, "term/stand_air": 0.0,
                      "term/abrupt": 0.0}
    end = {k.removeprefix("end/"): float(v) for k, v in s.metrics.items()
           if k.startswith("end/")}
    assert len(end) == 4 + len(sto.TERMINATE_BODIES) + 2
    assert {k for k, v in end.items() if v} == {"terminated_by/joint_limit", "terminated_early"}


def test_mirror_of_a_left_turn_start_is_a_right_turn_start_at_phase_half():
    """The gait clock's mirror is a half-period shift: the mirror image of a left-turn
    start (phase 0) is a right-turn start at phase 0.5, which the eval's mirrored start
    uses; the reference's phase 0 on both sides is not a mirror pair."""
    from symmrl.envs.stand_turn import FRAME_SPEC

    key = jax.random.PRNGKey(5)
    left = E.make("stand_turn", randomize=False, eval_turn=math.pi / 2)
    m = left.mirror_state(left.reset(key))
    right = E.make("stand_turn", randomize=False, eval_turn=-math.pi / 2, init_clock=0.5)
    r = right.reset(key)
    r0 = E.make("stand_turn", randomize=False, eval_turn=-math.pi / 2).reset(key)
    assert float(m.info["clock"]) == float(r.info["clock"]) == 0.5 and float(r0.info["clock"]) == 0
    np.testing.assert_allclose(m.info["cmd"]["heading"], r.info["cmd"]["heading"], atol=1e-6)
    # sin 2πg of phases 0 and 0.5 are both 0: the clock term tells them apart one step on
    clock, dphase = FRAME_SPEC.slice("clock"), 2.5 * right.dt  # the step's clock update

    def next_clock_obs(x):
        info = {**x.info, "clock": jnp.mod(x.info["clock"] + dphase, 1.0)}
        return right.observe(x.data, info)[0][clock]

    c_m, c_r, c_r0 = (next_clock_obs(x) for x in (m, r, r0))
    np.testing.assert_allclose(c_m, c_r, atol=1e-6)
    assert float(jnp.abs(c_m - c_r0).max()) > 0.5


def test_a_step_reads_only_the_integration_state_of_the_physics(pure, pure_reset, pure_step):
    """What a checkpoint with ``physics="integration"`` relies on: the rest of mjx.Data
    (kinematics, contacts, constraint rows, ...) from another state, here a fresh reset
    elsewhere, changes nothing of the next steps, bit for bit."""
    s = pure_reset(jax.random.PRNGKey(3))
    for k in jax.random.split(jax.random.PRNGKey(4), 6):  # mid-episode: in contact, moving
        s = pure_step(s, 0.5 * jax.random.normal(k, (pure.action_size,)))
    acts = 0.5 * jax.random.normal(jax.random.PRNGKey(5), (3, pure.action_size))
    assert_steps_read_only_the_integration_state(pure_step, s, pure_reset(jax.random.PRNGKey(99)),
                                                 acts)


def test_curriculum_metrics_read_the_shared_curricula(pure_reset):
    """PPO logs ``info["shared"]`` as ``curriculum/*`` (`symmrl.metrics`): the reward
    curriculum's factor and each command range, from the first env; not the step count."""
    from symmrl.metrics import curriculum_metrics

    s = jax.tree.map(lambda x: jnp.stack([x, x]), pure_reset(jax.random.PRNGKey(1)))
    s = s.replace(info={**s.info, "shared": {**s.info["shared"],
                                             "cl": jnp.array([0.6, 0.6])}})
    got = curriculum_metrics(s)
    rng = np.asarray(s.info["shared"]["cmd_range"][0])
    assert set(got) == {"curriculum/cl", *(f"curriculum/cmd_range_{i}" for i in range(4))}
    assert float(got["curriculum/cl"]) == pytest.approx(0.6)
    np.testing.assert_array_equal([float(got[f"curriculum/cmd_range_{i}"]) for i in range(4)],
                                  rng)
    assert curriculum_metrics(s.replace(info={"t": s.info["t"]})) == {}


def test_integration_checkpoint_keeps_the_integration_state_only(pure_reset, tmp_path):
    from symmrl.ppo.checkpoint import INTEGRATION_STATE, Checkpointer, derived_paths

    # 64 copies, made to differ (orbax compresses), so that the data and not the files'
    # metadata set the sizes
    rng = np.random.default_rng(0)

    def batch(x):
        x = np.stack([np.asarray(x)] * 64)
        return x + rng.normal(size=x.shape).astype(x.dtype) if x.dtype.kind == "f" else x

    s, target = (jax.tree.map(batch, pure_reset(jax.random.PRNGKey(k)))
                 for k in (1, 2))
    tree, into = {"env_state": s, "n": jnp.arange(3)}, {"env_state": target, "n": jnp.zeros(3, int)}
    drop = derived_paths(tree)
    assert "['env_state'].data.xpos" in drop and "['env_state'].data.qpos" not in drop
    assert any("_impl" in p for p in drop)
    sizes = {}
    for physics in ("none", "integration", "full"):
        ck = Checkpointer(str(tmp_path / physics), keep=1)
        ck.save(7, tree, physics=physics, keep_info=("dr", "shared"))
        assert ck.physics(7) == physics
        got = ck.restore(into)
        ck.close()
        np.testing.assert_array_equal(got["n"], np.arange(3))
        if physics == "none":  # the target's env state, with the checkpoint's kept info
            kept = {k: s.info[k] for k in ("dr", "shared")}
            want = target.replace(info={**target.info, **kept})
            for a, b in zip(jax.tree.leaves(got["env_state"]), jax.tree.leaves(want),
                            strict=True):
                np.testing.assert_array_equal(a, b)
            assert not np.array_equal(got["env_state"].info["dr"]["friction"],
                                      target.info["dr"]["friction"])
            sizes[physics] = sum(os.path.getsize(os.path.join(d, f))
                                 for d, _, fs in os.walk(tmp_path / physics) for f in fs)
            continue
        for f in ("qpos", "qvel", "ctrl", "qacc_warmstart", "time"):
            np.testing.assert_array_equal(getattr(got["env_state"].data, f), getattr(s.data, f))
        # derived fields: the checkpoint's (full) or the target's (integration)
        want = s if physics == "full" else target
        np.testing.assert_array_equal(got["env_state"].data.xpos, want.data.xpos)
        np.testing.assert_array_equal(got["env_state"].obs, s.obs)
        sizes[physics] = sum(os.path.getsize(os.path.join(d, f))
                             for d, _, fs in os.walk(tmp_path / physics) for f in fs)
    assert sizes["none"] < sizes["integration"] / 2 and sizes["integration"] < sizes["full"] / 3, sizes
    assert "qpos" in INTEGRATION_STATE
    with pytest.raises(ValueError, match="physics must be one of integration, full, none"):
        Checkpointer(str(tmp_path / "x")).save(1, tree, physics="some")
