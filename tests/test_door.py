"""door: the door geometry against door.urdf's numbers, the observation layout against
the reference's index table, the mirror (a right-door state mirrored is a left-door
state; mirrored rollouts with DR on), the success rule and eval reduction, a door opened
by a scripted force. One jitted step (~20 s to compile on 2 CPU cores) is shared by every
rollout here; the VecEnv, eval and training smokes are slow-marked."""

import json
import math
import os

import golden_record
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from physics_state import assert_steps_read_only_the_integration_state

import symmrl.envs as E
from symmrl.envs import door_eval as de
from symmrl.envs import door_obs
from symmrl.envs import door_scene as ds
from symmrl.envs.door import EXTRAS_SPEC, FRAME_SPEC, success
from symmrl.envs.protocol import EpisodeRecords
from symmrl.envs.robots import cyberdog2 as cd2

# the session's compiled door step (tests/conftest.py) is built once, on one xdist worker
pytestmark = pytest.mark.xdist_group("door_step")

# door.urdf (SymmLoco legged_gym/resources/robots/cyberdog2/urdf/door.urdf), transcribed
URDF_PANEL = {"size": (0.9, 0.05, 2.8), "origin": (0.45, -0.025, 0.0)}
URDF_FRAME = {"size": (0.05, 0.06, 2.84)}
URDF_HINGE = {"origin": (0.025, 0.03, 0.0), "axis": (0.0, 0.0, 1.0), "limit": (0.0, 1.5708)}
URDF_LEFT_TO_RIGHT = (0.97, 0.0, 0.0)
M = np.diag([1.0, -1.0, 1.0])


@pytest.fixture(scope="module")
def env(door_env):
    """DR on; pushes and obs noise off (tests/conftest.py, shared with test_view_door)."""
    return door_env


@pytest.fixture(scope="module")
def step(door_step):
    return door_step


@pytest.fixture(scope="module")
def reset(door_reset):
    return door_reset


def _forward(env, data):
    """C MuJoCo forward kinematics of an (unbatched) mjx state."""
    mj = env.mj_model
    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = np.asarray(data.qpos), np.asarray(data.qvel)
    d.mocap_pos[:], d.mocap_quat[:] = np.asarray(data.mocap_pos), np.asarray(data.mocap_quat)
    mujoco.mj_forward(mj, d)
    return d


def _shape(mj, d, g):
    """World shape tensor R diag(size²) Rᵀ of a geom (invariant to its axis flips)."""
    size = np.array(mj.geom_size[g], float)
    if mj.geom_type[g] in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        size = np.array([size[0], size[0], size[1]])
    elif mj.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
        size = np.full(3, size[0])
    r = d.geom_xmat[g].reshape(3, 3)
    return r @ np.diag(size**2) @ r.T


# --------------------------------------------------------------------------- geometry


def test_door_geometry_matches_the_urdf(env):
    mj = env.mj_model
    panel, hinge = mj.geom("door_panel"), mj.joint("door_hinge")
    np.testing.assert_allclose(2 * mj.geom_size[panel.id], URDF_PANEL["size"], atol=1e-12)
    np.testing.assert_allclose(mj.geom_pos[panel.id], URDF_PANEL["origin"], atol=1e-12)
    np.testing.assert_allclose(mj.body_pos[mj.body("door_panel").id], URDF_HINGE["origin"])
    np.testing.assert_allclose(mj.jnt_axis[hinge.id], URDF_HINGE["axis"])
    np.testing.assert_allclose(mj.jnt_range[hinge.id], URDF_HINGE["limit"], atol=1e-4)
    assert mj.jnt_limited[hinge.id] and mj.jnt_type[hinge.id] == mujoco.mjtJoint.mjJNT_HINGE
    for name, pos in (("door_frame_hinge", (0, 0, 0)), ("door_frame_latch", URDF_LEFT_TO_RIGHT)):
        g = mj.geom(name).id
        np.testing.assert_allclose(2 * mj.geom_size[g], URDF_FRAME["size"], atol=1e-12)
        np.testing.assert_allclose(mj.geom_pos[g], pos, atol=1e-12)
        assert mj.geom_contype[g] == 0 and mj.geom_conaffinity[g] == 0
    # the panel touches only the robot's front, through the explicit pairs
    assert mj.geom_contype[panel.id] == 0 and mj.geom_conaffinity[panel.id] == 0
    pairs = {mj.geom(int(g)).name for g in mj.pair_geom1}
    assert set(mj.geom(int(g)).name for g in mj.pair_geom2) == {"door_panel"}
    assert pairs == {"FL_foot", "FR_foot", "FL_calf", "FR_calf", "FL_calf_rod", "FR_calf_rod",
                     "FL_thigh", "FR_thigh", "trunk", "head", "head_top"}
    assert np.all(mj.pair_dim == 3)
    # robot first: the free joint at qpos[0:7], the hinge last
    assert env.door.hinge_qadr == 19 and env.door.hinge_dadr == 18 and mj.nu == 12


def test_panel_mass_from_density_and_door_dr(env, reset):
    info = {"dr": reset(jax.random.PRNGKey(1)).info["dr"],
            "door": {"density": jnp.asarray(240.0), "damping": jnp.asarray(0.04),
                     "frictionloss": jnp.asarray(0.015)}}
    m = jax.jit(env.model)(info)
    b, dof = env.door.panel, env.door.hinge_dadr
    mass = 240.0 * 0.9 * 0.05 * 2.8
    assert float(m.body_mass[b]) == pytest.approx(mass, rel=1e-6)  # 30.24 kg
    a, bb, c = URDF_PANEL["size"]
    box = mass / 12 * np.array([bb**2 + c**2, a**2 + c**2, a**2 + bb**2])
    np.testing.assert_allclose(np.asarray(m.body_inertia[b]), box, rtol=1e-5)
    # about the hinge: m (a^2 + b^2)/12 + m d^2 with d the centre's distance, about 8.2
    i_hinge = box[2] + mass * (0.45**2 + 0.025**2)
    assert 8.0 < i_hinge < 8.4
    assert float(m.dof_damping[dof]) == pytest.approx(0.04)
    assert float(m.dof_frictionloss[dof]) == pytest.approx(0.015)
    np.testing.assert_allclose(np.asarray(m.pair_friction[:, :2]), float(info["dr"]["friction"]),
                               rtol=1e-6)
    lo = env.config
    d = ds.sample_door_dr(jax.random.PRNGKey(0), lo, True)
    assert 200 <= float(d["density"]) <= 250 and 0.01 <= float(d["damping"]) <= 0.05
    assert 0.005 <= float(d["frictionloss"]) <= 0.02


def test_placement_in_the_world(env, reset):
    """Right door: hinge on the robot's +y side at y = 0.425 + dy, panel face toward the
    robot at x = dx − 0.02, spanning y 0.425 + dy … −0.475 + dy; it opens toward +x."""
    s = reset(jax.random.PRNGKey(4))
    pos = np.asarray(s.data.mocap_pos[0])
    dx, dy = pos[0], pos[1] - 0.45
    assert 0.4 <= dx <= 0.6 and -0.2 <= dy <= 0.2 and pos[2] == pytest.approx(1.42)
    closed = s.data.replace(qpos=s.data.qpos.at[19].set(0.0))
    d = _forward(env, closed)
    mj = env.mj_model
    g = mj.geom("door_panel").id
    corners = d.geom_xpos[g] + np.array([[sx, sy, 0] for sx in (-1, 1) for sy in (-1, 1)]) @ (
        d.geom_xmat[g].reshape(3, 3) * mj.geom_size[g]).T
    np.testing.assert_allclose(corners[:, 0].min(), dx - 0.02, atol=1e-6)
    np.testing.assert_allclose([corners[:, 1].max(), corners[:, 1].min()],
                               [0.425 + dy, -0.475 + dy], atol=1e-6)
    np.testing.assert_allclose(d.xanchor[mj.joint("door_hinge").id], [dx + 0.03, 0.425 + dy, 1.42],
                               atol=1e-6)
    opened = _forward(env, s.data.replace(qpos=s.data.qpos.at[19].set(0.5)))
    assert opened.geom_xpos[g][0] > d.geom_xpos[g][0] + 0.1  # swings away, +x
    # at the start only feet touch the floor; nothing touches the door
    touching = {(mj.geom(c.geom1).name, mj.geom(c.geom2).name)
                for c in _forward(env, s.data).contact if c.dist < 0}
    assert touching and all(a == "floor" and b in cd2.FOOT_NAMES for a, b in touching)


# --------------------------------------------------------------------------- observation


def test_observation_layout_matches_the_reference_table():
    env = E.make("door", num_envs=2)
    assert (env.obs_size, env.critic_obs_size, env.action_size) == (215, 250, 12)
    starts = {"gravity": 0, "forward": 3, "joint_pos": 6, "last_action": 18, "phase": 30,
              "base_pos": 32, "door_corner": 35, "door_normal": 38, "side": 41}
    for name, i in starts.items():
        assert FRAME_SPEC.slice(name).start == i, name
    assert FRAME_SPEC.size == 43 and EXTRAS_SPEC.size == 35
    perm, sign = list(range(43)), [1] * 43
    for i in (1, 4, 33, 36, 39):
        sign[i] = -1
    for off in (6, 18):
        for i in range(12):
            perm[off + i], sign[off + i] = off + cd2.JOINT_REP.perm[i], cd2.JOINT_REP.sign[i]
    perm[30], perm[31], perm[41], perm[42] = 31, 30, 42, 41
    rep = env.symmetry.critic_obs.generators[0]
    for f in range(5):
        assert list(rep.perm[43 * f:43 * f + 43]) == [p + 43 * f for p in perm]
        assert list(rep.sign[43 * f:43 * f + 43]) == sign
    ext_perm, ext_sign = list(range(215, 250)), [1] * 35
    for i in (216, 218, 220, 236):
        ext_sign[i - 215] = -1
    swap = {223: 226, 226: 223, 229: 232, 232: 229}  # leg swap of the joint frictions
    for off, to in swap.items():
        for i in range(3):
            ext_perm[off + i - 215] = to + i
    for a in range(240, 248, 2):
        ext_perm[a - 215], ext_perm[a + 1 - 215] = a + 1, a
    assert list(rep.perm[215:]) == ext_perm and list(rep.sign[215:]) == ext_sign
    assert env.symmetry.action.generators[0] == cd2.JOINT_REP


def test_config_errors_name_the_allowed_values():
    with pytest.raises(ValueError, match=r"side must be one of \('right', 'left', 'both'\)"):
        E.make("door", side="middle")
    with pytest.raises(ValueError, match="door_dx must be a range"):
        E.make("door", door_dx=(0.6, 0.4))
    assert "door" in E.names()


def test_sides_and_reset_observation(env, reset):
    s = reset(jax.random.PRNGKey(2))
    assert s.obs.shape == (43,) and s.critic_obs.shape == (78,)
    np.testing.assert_array_equal(s.info["side"], [1.0, 0.0])
    np.testing.assert_allclose(s.data.mocap_quat[0], ds.QUAT_RIGHT, atol=1e-7)
    theta0 = float(s.data.qpos[19])
    assert 0.0 <= theta0 <= 0.2 and float(s.data.qvel[18]) == 0.0
    root = np.asarray(s.data.mocap_pos[0])
    corner, normal = np.asarray(s.info["door_corner"]), np.asarray(s.info["door_normal"])
    want = root[:2] + [0.03, -0.025] + 0.05 * np.array([-np.cos(theta0), -np.sin(theta0)])
    assert np.max(np.abs(corner[:2] - want)) <= 0.02 + 1e-6 and corner[2] == 0
    assert np.linalg.norm(normal) == pytest.approx(1.0, abs=1e-6) and normal[2] == 0
    assert np.max(np.abs(normal[:2] - [-np.cos(theta0), -np.sin(theta0)])) < 0.05
    np.testing.assert_allclose(s.obs[FRAME_SPEC.slice("side")], [1.0, 0.0])
    left = E.make("door", randomize=False, side="left").reset(jax.random.PRNGKey(2))
    np.testing.assert_array_equal(left.info["side"], [0.0, 1.0])
    np.testing.assert_allclose(left.data.mocap_quat[0], ds.QUAT_LEFT, atol=1e-7)
    assert float(left.data.mocap_pos[0, 1]) < -0.2
    both = E.make("door", randomize=False, side="both")  # left where the draw u < 1/2
    assert [float(both._side(jnp.asarray(u))) for u in (0.2, 0.7)] == [1.0, 0.0]
    assert [float(env._side(jnp.asarray(u))) for u in (0.2, 0.7)] == [0.0, 0.0]


# --------------------------------------------------------------------------- mirror


def test_a_right_door_state_mirrored_is_a_left_door_state(env, reset):
    """The mirrored state's door is where a left-door env puts it (dy → −dy), its world
    is the mirror image of the right one (every geom, robot and door), and its
    observation is ρ of the right state's."""
    s = reset(jax.random.PRNGKey(5))
    s = s.replace(data=s.data.replace(qpos=s.data.qpos.at[19].set(0.7)))  # half open
    m = env.mirror_state(s)
    np.testing.assert_array_equal(m.info["side"], [0.0, 1.0])
    pos = np.asarray(s.data.mocap_pos[0])
    lp, lq = ds.placement(jnp.asarray(1.0), jnp.asarray(pos[0]), jnp.asarray(-(pos[1] - 0.45)))
    np.testing.assert_allclose(m.data.mocap_pos[0], lp, atol=1e-6)
    np.testing.assert_allclose(m.data.mocap_quat[0], lq, atol=1e-7)
    dr, dm = _forward(env, s.data), _forward(env, m.data)
    mj = env.mj_model
    for g in range(mj.ngeom):
        if mj.geom_bodyid[g] == 0:
            continue
        partner = mj.geom(mj.geom(g).name.replace("FL", "@").replace("FR", "FL")
                          .replace("@", "FR").replace("RL", "@").replace("RR", "RL")
                          .replace("@", "RR")).id
        np.testing.assert_allclose(dm.geom_xpos[partner], M @ dr.geom_xpos[g], atol=1e-5)
        np.testing.assert_allclose(_shape(mj, dm, partner), M @ _shape(mj, dr, g) @ M,
                                   atol=1e-5)
    frame, extras = env.observe(m.data, m.info)
    rho = env.symmetry.critic_obs
    np.testing.assert_allclose(jnp.concatenate([frame, extras]), rho(s.critic_obs), atol=1e-6)
    back = env.mirror_state(m)
    for a, b in zip(jax.tree.leaves(back), jax.tree.leaves(s)):
        np.testing.assert_allclose(a, b, atol=1e-6)


def _roll(step, state, actions):
    out = []
    for a in actions:
        state = step(state, a)
        out.append(state)
    return state, jax.tree.map(lambda *x: np.stack(x), *jax.device_get(out))


def test_mirrored_rollouts_stay_mirrored_with_dr(env, reset, step):
    """DR on (robot and door). From a right-door start, the mirrored (left-door) state
    under mirrored actions: obs error < 1e-5 at reset, < 1e-4 over 10 steps."""
    ka, kb = jax.random.split(jax.random.PRNGKey(8))
    acts = 0.5 * jax.random.normal(kb, (13, 12))
    s, _ = _roll(step, reset(ka), acts[:3])
    # a door in motion: the mirror must carry the hinge angle and velocity too
    s = s.replace(data=s.data.replace(qvel=s.data.qvel.at[18].set(0.8)))
    s = s.replace(critic_obs=jnp.concatenate([s.obs, env.observe(s.data, s.info)[1]]))
    m = jax.jit(env.mirror_state)(s)
    rho, rho_a = env.symmetry.critic_obs, env.symmetry.action
    frame, extras = env.observe(m.data, m.info)
    err0 = float(jnp.max(jnp.abs(jnp.concatenate([frame, extras]) - rho(s.critic_obs))))
    _, traj = _roll(step, s, acts[3:])
    _, mtraj = _roll(step, m, jax.vmap(rho_a)(acts[3:]))
    err = np.max(np.abs(mtraj.critic_obs - jax.vmap(rho)(traj.critic_obs)), axis=-1)
    print("mirror obs error per step:", err, "initial", err0)
    assert err0 < 1e-5 and float(err.max()) < 1e-4
    assert float(np.max(np.abs(mtraj.reward - traj.reward))) < 1e-4
    np.testing.assert_array_equal(mtraj.terminated, traj.terminated)
    np.testing.assert_allclose(mtraj.data.qpos[:, 19], traj.data.qpos[:, 19], atol=1e-5)
    assert float(np.abs(traj.data.qpos[-1, 19] - traj.data.qpos[0, 19])) > 0.05  # it moved


# --------------------------------------------------------------------------- success


def test_success_rule_on_hand_built_states():
    t = jnp.array([151, 151, 151, 150, 151, 151, 1000])
    x = jnp.array([2.1, 2.1, 0.0, 3.0, 1.9, 0.0, 2.5])
    angle = jnp.array([1.1, 1.0, 1.48, 1.5, 1.2, 1.46, 1.05])
    # pi/3 = 1.047, pi/2 - 0.1 = 1.471
    np.testing.assert_array_equal(success(t, x, angle),
                                  [True, False, True, False, False, False, True])


def test_reduce_and_combine_give_the_paper_numbers():
    """Sums of the per-step increments are the end values; SR in %, RSI of the SRs."""
    idx = {k: i for i, k in enumerate(de.METRICS)}
    s = de.DoorEval()

    def rec(succ):
        n = len(succ)
        sums = np.zeros((1, n, 3))
        sums[0, :, 0] = np.asarray(succ) + 1e-7  # float32 sums of increments
        sums[0, :, 1] = 1.2
        return EpisodeRecords(sums, sums, np.full((1, n), 200.0), np.full((1, n), 200.0),
                              np.zeros((1, n)), np.zeros((1, n)), np.ones((1, n)))

    right = de.reduce(s, rec([1, 1, 1, 0]), idx, 0.02)
    left = de.reduce(s, rec([1, 0, 0, 0]), idx, 0.02)
    assert right["sr"] == pytest.approx(75.0) and left["sr"] == pytest.approx(25.0)
    assert right["door_angle"] == pytest.approx(1.2) and right["episodes"] == 4
    row = de.combine(s, {"right": right, "left": left, "ood_right": right,
                         "ood_left": right})["summary"]
    assert row["mean_sr"] == pytest.approx(50.0)
    assert row["rsi"] == pytest.approx(2 * 50 / 100 * 100)
    assert row["ood_rsi"] == 0.0
    assert set(de.conditions(s, {})) == {"right", "left", "ood_right", "ood_left"}
    assert de.conditions(s, {})["ood_left"] == {"side": "left", "test_mode": True,
                                                "randomize_rot": True,
                                                "rot_range": pytest.approx(math.pi / 12)}
    names = de.PROTOCOL.metric_names(de.DoorEval(ood=False))
    assert "summary/mean_sr" in names and "rsi/right-left/sr" in names
    assert not any("ood" in n for n in names)


@pytest.mark.slow  # a long rollout (25-55 s on 2 cores); the success rule itself is checked
# on hand-built states by default
def test_a_door_pushed_by_a_scripted_force_opens_and_succeeds(env, reset, step):
    """40 N along +x on the panel's centre of mass, zero actions, t held at 50 (so that
    hand_down, which needs the robot up by t = 80, does not end the episode). The door
    opens to its limit; the success rule's increments stay 0 while t ≤ 150 and sum to 1
    at t = 151: an episode ending there is a success."""
    s = reset(jax.random.PRNGKey(3))
    xf = s.data.xfrc_applied.at[env.door.panel, 0].set(40.0)
    s = s.replace(data=s.data.replace(xfrc_applied=xf))
    total, angles = 0.0, []
    for i in range(150):
        if i >= 20:
            s = s.replace(info={**s.info, "t": jnp.asarray(50, jnp.int32)})
        s = step(s, jnp.zeros(12))
        total += float(s.metrics["eval/success"])
        angles.append(float(s.data.qpos[19]))
        assert float(s.terminated) == 0.0, i
    assert angles[0] < 0.2 + 0.05 and max(angles) <= math.pi / 2 + 0.02  # the hinge limit
    assert angles[-1] > math.pi / 2 - 0.1 and total == 0.0
    s = step(s.replace(info={**s.info, "t": jnp.asarray(150, jnp.int32)}), jnp.zeros(12))
    total += float(s.metrics["eval/success"])
    assert total == pytest.approx(1.0)
    np.testing.assert_allclose(s.info["end"], [1.0, s.data.qpos[19], s.data.qpos[0]], atol=1e-6)
    without = reset(jax.random.PRNGKey(3))  # no force: the door stays where it was
    for _ in range(20):
        without = step(without, jnp.zeros(12))
    assert abs(float(without.data.qpos[19]) - angles[0]) < 0.05


def test_upright_metric_flags_the_rear_stand(env, reset, step):
    """``eval/upright`` (what the screen's "rose at" reads): 0 sitting at reset, 1 with
    the body x-axis near vertical on the rear feet (golden_record's standing pose)."""
    s = reset(jax.random.PRNGKey(5))
    assert float(s.metrics["eval/upright"]) == 0.0
    assert float(step(s, jnp.zeros(12)).metrics["eval/upright"]) == 0.0
    up = step(golden_record._standing(s), jnp.zeros(12))
    assert float(up.metrics["eval/upright"]) == 1.0


def test_how_an_episode_ended_names_hand_down(env, reset, step):
    """The ``end/`` metrics (``episode/terminated_by/...`` in metrics.csv): still sitting at
    t = 81 with the front feet down ends the episode by ``hand_down`` (and, in the sit
    pose, the calves' joint limit), late (t > 31); the first step ends nothing."""
    def ends(st):
        return {k.removeprefix("end/"): float(v) for k, v in st.metrics.items()
                if k.startswith("end/")}

    s = reset(jax.random.PRNGKey(5))
    assert len(ends(s)) == 5 + len(door_obs.TERMINATE_BODIES) + 2
    first = step(s, jnp.zeros(12))
    assert set(first.metrics) == set(s.metrics)  # the auto-reset swaps one for the other
    assert not any(ends(first).values())
    out = step(s.replace(info={**s.info, "t": jnp.full_like(s.info["t"], 80)}), jnp.zeros(12))
    assert float(out.terminated) == 1.0
    assert {k for k, v in ends(out).items() if v} == {
        "terminated_by/hand_down", "terminated_by/joint_limit", "terminated_late"}


# --------------------------------------------------------------------------- slow


@pytest.mark.slow
def test_eval_protocol_on_a_vec_env():
    """The protocol's collect on 2 envs × 1 episode of 40 steps (zero policy), right and
    left (each condition is one compile, ~3 min on 2 cores): no episode succeeds (t ≤
    150), and the rows are those of the settings."""
    from symmrl.evaluation import evaluate_protocol

    def make_env(over):
        return E.make("door", num_envs=2, episode_length=40, **over)

    policy = lambda p, obs: (jnp.zeros((obs.shape[0], 12)), jnp.zeros(12))
    res = evaluate_protocol(de.PROTOCOL, make_env, policy, jnp.zeros(1), episodes=1, discard=0,
                            settings=de.DoorEval(ood=False))
    assert set(res["summary"]) == {"right", "left", "rsi/right-left", "summary"}
    assert set(res["summary"]["summary"]) == {"mean_sr", "rsi"}
    assert res["summary"]["right"]["sr"]["mean"] == 0.0
    assert res["summary"]["right"]["episodes"]["mean"] == 2.0


@pytest.mark.slow
def test_train_cli_smoke_door_eqic(tmp_path):
    from symmrl import eval as ev
    from symmrl import train

    argv = ["--task", "door", "--variant", "eqic", "--total-steps", "128", "--out",
            str(tmp_path), "--name", "d", "--actor-hidden", "16", "--critic-hidden", "16",
            "--num-envs", "8", "--num-steps", "8", "--num-minibatches", "2", "--num-epochs",
            "1", "--no-progress", "--updates-per-call", "2"]
    assert train.main(argv) == 0
    run = tmp_path / "d"
    assert os.path.exists(run / "policy" / "policy.yaml")
    assert ev.main(["--run", str(run), "--num-envs", "2", "--episodes", "1", "--no-ood",
                    "--env", "episode_length=20"]) == 0
    res = json.loads((run / "eval.json").read_text())
    assert {"right", "left", "summary"} <= set(res["summary"])


def test_a_step_reads_only_the_integration_state_of_the_physics(env, reset, step):
    """With DR and the door (a mocap-free hinge body) in contact: what a checkpoint with
    ``physics="integration"`` keeps is all the next steps read (tests/physics_state.py)."""
    ka, kb = jax.random.split(jax.random.PRNGKey(21))
    acts = 0.5 * jax.random.normal(kb, (6, 12))
    s, _ = _roll(step, reset(ka), acts[:3])
    assert_steps_read_only_the_integration_state(step, s, reset(jax.random.PRNGKey(5)),
                                                 acts[3:])


def test_trajectory_is_golden(env, reset, step):
    """Two episodes of 5 steps (DR on), the mirror image of the last state and one step
    of it, and a carry-over agree bit for bit with tests/golden/door.npz
    (`golden_record.task`): the guard of refactors that must not change the numbers."""
    # bit-identical on this machine (max error 0); 1e-5 leaves room for another CPU's
    # rounding (CI), as the stand_turn float32 golden does. Compiled unoptimised (the
    # default suite) qvel is 7e-5 off after 10 steps: that mode compares door.O0.npz.
    golden_record.compare(golden_record.task(env, reset, step), "door.npz", rtol=1e-5,
                          atol=1e-5)
