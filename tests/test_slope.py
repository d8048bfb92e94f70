"""slope: terrain heights and geometry, the level curriculum, the mirror on an incline,
observation layout, the eval protocol's reduction, a CLI smoke (slow).

One jitted pure step of the slope env (~30 s to compile on 2 cores) is shared by the
rollouts of this file; the terrain checks use MuJoCo's C API (no MJX compile)."""

import functools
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
from symmrl.envs import slope_terrain as T
from symmrl.envs.base import State
from symmrl.envs.legged.contacts import plane_distance
from symmrl.envs.protocol import EpisodeRecords
from symmrl.envs.robots.cyberdog2 import CYBERDOG2
from symmrl.envs.slope_eval import PROTOCOL, SlopeEval
from symmrl.envs.stand_turn import EXTRAS_SPEC

# its module fixtures (compiled steps, trained runs) are built once, on one xdist worker
pytestmark = pytest.mark.xdist_group("slope_step")


@pytest.fixture(scope="module")
def slope():
    return E.make("slope", randomize=False)


@pytest.fixture(scope="module")
def slope_reset(slope):
    return jax.jit(slope.reset)


@pytest.fixture(scope="module")
def slope_step(slope):
    return jax.jit(slope.step)


@functools.partial(jax.jit, static_argnames=("level", "column", "x", "y"))
def _on_tile(state, level, column, x=None, y=None):
    """``state`` moved to tile (level, column), the base at (x, y) above the surface.
    Jitted: its outputs are then the same kind of array as the step's, and the step
    compiles once (eager outputs would make it compile again, ~30 s on 2 cores)."""
    info = {**state.info, "terrain": {**state.info["terrain"], "level": jnp.int32(level),
                                      "column": jnp.int32(column)}}
    qpos = state.data.qpos
    if x is not None:
        s = T.MAX_SLOPE * level / 5 if column < T.SLOPED_COLUMNS else 0.0
        qpos = qpos.at[0].set(x).at[2].add(max(0.0, s * (x - T.FLAT_LENGTH)))
    if y is not None:
        qpos = qpos.at[1].set(y)
    info["spawn"] = qpos[:2]
    return state.replace(data=state.data.replace(qpos=qpos), info=info)


# --------------------------------------------------------------------------- terrain


def test_levels_and_sampled_heights_follow_the_reference_formula():
    np.testing.assert_array_equal(T.LEVEL_UNITS, 64 * np.arange(6))
    for level in range(6):
        s = 0.2 * level / 5
        assert float(T.slope(level, 3)) == pytest.approx(s) and float(T.slope(level, 12)) == 0
        assert T.slope_degrees(5) == pytest.approx(11.3099, abs=1e-4)
        xs = np.array([0.0, 1.0, 1.99, 2.0, 2.05, 3.37, 5.0, 7.85], np.float32)
        got = np.asarray(T.sampled_height(jnp.asarray(xs), T.level_units(level, 3)))
        surface = np.asarray(T.surface_height(jnp.asarray(xs), s))
        for x, g, h in zip(xs, got, surface, strict=True):
            p = math.floor(float(x) / 0.1)
            # sloped_terrain: int16(max_h (p - 20) / 80), clipped at 0; min of cells p, p + 1
            cells = [max(0, int(64 * level * (q - 20) / 80)) for q in (p, p + 1)]
            want = min(cells) * 0.005
            assert g == pytest.approx(want, abs=1e-7)
            # the sample is at most one cell's rise (plus a 5 mm unit) below the surface
            exact = max(0.0, s * (float(x) - 2.0))
            assert h == pytest.approx(exact, abs=1e-6)
            assert exact - 0.1 * s - 0.005 - 1e-6 <= want <= exact + 1e-6
        assert float(T.sampled_height(jnp.float32(4.0), T.level_units(level, 15))) == 0.0
    # the top of level 5: 5.9 m of rise/run 0.2
    assert float(T.sampled_height(jnp.float32(7.9), T.level_units(5, 0))) == pytest.approx(1.18)


def _terrain_model(level: int, column: int) -> mujoco.MjModel:
    """The slope scene with the tile's incline pose (as `Slope.model` writes it)."""
    m = CYBERDOG2.load_model("slope")
    pos, quat = T.incline_pose(T.slope(level, column))
    g = m.geom("incline").id
    m.geom_pos[g], m.geom_quat[g] = np.asarray(pos), np.asarray(quat)
    return m


def test_simulated_surface_is_the_formula_by_ray_casts():
    for level, column in ((5, 0), (2, 9), (5, 10), (0, 4)):
        m = _terrain_model(level, column)
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        s = 0.2 * level / 5 if column < 10 else 0.0
        for x in (0.5, 1.9, 2.5, 4.0, 7.5):
            for y in (-3.0, 0.7):
                geomid = np.zeros(1, np.int32)
                # rays from 3 m up, robot excluded (geom group 3 collision, group 2 visual)
                dist = mujoco.mj_ray(m, d, np.array([x, y, 3.0]), np.array([0, 0, -1.0]),
                                     np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, geomid)
                assert 3.0 - dist == pytest.approx(max(0.0, s * (x - 2.0)), abs=1e-6)


def test_box_dropped_on_the_incline_rests_at_the_right_height():
    s, half = 0.2, (0.15, 0.1, 0.05)
    pos, quat = (np.asarray(a, np.float64) for a in T.incline_pose(jnp.float32(s)))
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.005
    for name, p, q in (("floor", [0, 0, 0], [1, 0, 0, 0]), ("incline", pos, quat)):
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
                                pos=list(p), quat=list(q), friction=[1.2, 0.005, 1e-4])
    x0 = 4.0
    # dropped from 2 cm, aligned with the incline (from higher it lands on an edge and
    # bounces down the slope a little before it rests)
    z0 = s * (x0 - 2) + half[2] / math.cos(math.atan(s)) + 0.02
    body = spec.worldbody.add_body(name="box", pos=[x0, 0.3, z0], quat=list(quat))
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), mass=1.0)
    m = spec.compile()
    d = mujoco.MjData(m)
    for _ in range(600):  # 3 s
        mujoco.mj_step(m, d)
    theta = math.atan(s)
    x, y, z = d.qpos[:3]
    assert abs(x - x0) < 0.01 and abs(y - 0.3) < 1e-6  # it stays put (mu 1.2 > tan 11.3°)
    # centre above the incline: the half height along the normal, 1 mm soft penetration
    assert z - s * (x - 2.0) == pytest.approx(half[2] / math.cos(theta), abs=1e-3)
    # and it lies flat on it: pitched by -atan(s) (quaternion about y)
    assert 2 * math.atan2(d.qpos[5], d.qpos[3]) == pytest.approx(-theta, abs=1e-3)
    # at rest, but for MuJoCo's soft friction: it creeps down the slope at ~1.2 mm/s
    assert np.abs(d.qvel).max() < 3e-3


def test_plane_distance_matches_mujoco_geom_distance():
    m = _terrain_model(5, 0)
    d = mujoco.MjData(m)
    d.qpos[:3] = [4.0, 0.2, 0.55]
    d.qpos[3:7] = [0.9, 0.1, 0.3, 0.2] / np.linalg.norm([0.9, 0.1, 0.3, 0.2])
    d.qpos[7:19] = np.tile([0.3, -1.2, 2.0], 4)
    mujoco.mj_forward(m, d)
    inc = m.geom("incline").id
    geoms = np.array([g for g in range(m.ngeom) if m.geom_conaffinity[g] > 0 and
                      m.geom_bodyid[g] > 0])
    got = np.asarray(plane_distance(m, geoms, jnp.asarray(d.geom_xpos),
                                    jnp.asarray(d.geom_xmat.reshape(-1, 3, 3)),
                                    jnp.asarray(d.geom_xpos[inc]),
                                    jnp.asarray(d.geom_xmat[inc].reshape(3, 3))))
    want = [mujoco.mj_geomDistance(m, d, int(g), inc, 10.0, None) for g in geoms]
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_env_model_writes_the_tile_incline(slope, slope_reset):
    s = _on_tile(slope_reset(jax.random.PRNGKey(0)), 3, 2)
    model = jax.jit(slope.model)
    m = model(s.info)
    g = slope.mj_model.geom("incline").id
    pos, quat = T.incline_pose(jnp.float32(0.12))
    np.testing.assert_allclose(m.geom_pos[g], pos, atol=1e-7)
    np.testing.assert_allclose(m.geom_quat[g], quat, atol=1e-7)
    floor = slope.ids.floor  # DR's PhysX-averaged friction on both planes
    assert float(m.geom_friction[g, 0]) == float(m.geom_friction[floor, 0])
    assert float(m.geom_friction[g, 0]) == pytest.approx(0.5 * (2 + 0.4))
    flat = model(_on_tile(s, 3, 14).info)
    assert float(flat.geom_pos[g, 2]) == T.BELOW


# --------------------------------------------------------------------------- curriculum


def _episode_end(slope, level, dist, t, vx=0.2, column=0):
    """A hand-built finished episode: the base ``dist`` m ahead of its spawn after t steps."""
    spawn = jnp.array([1.5, 0.7])
    qpos = jnp.zeros(19).at[:2].set(spawn + jnp.array([dist, 0.0]))
    info = {"terrain": {"level": jnp.int32(level), "column": jnp.int32(column),
                        "u": jnp.float32(0.5)},
            "spawn": spawn, "t": jnp.int32(t),
            "cmd": {"vx": jnp.float32(vx), "vy": jnp.float32(0.0)}}
    z = jnp.zeros(())
    return State(data=types.SimpleNamespace(qpos=qpos), obs=z, critic_obs=z, reward=z,
                 terminated=z, truncated=z, info=info)


@pytest.mark.parametrize("level, dist, t, vx, u, want", [
    (2, 1.6, 1000, 0.2, 0.5, 3),   # > 1.5 m: up
    (2, 1.6, 50, 0.2, 0.5, 3),     # up even when short
    (2, 1.4, 1000, 0.2, 0.5, 1),   # < 10 |cmd| = 2 m after > 100 steps: down
    (2, 1.4, 100, 0.2, 0.5, 2),    # not after 100 steps or fewer
    (2, 1.5, 1000, 0.1, 0.5, 2),   # neither (1 m <= 1.5 m <= 1.5 m)
    (0, 0.2, 500, 0.3, 0.5, 0),    # down from level 0 stays 0
    (5, 2.0, 1000, 0.3, 0.5, 3),   # up from the top: random U{0..5} from u (3)
    (5, 2.0, 1000, 0.3, 0.99, 5),
])
def test_level_curriculum_on_hand_built_episode_ends(slope, level, dist, t, vx, u, want):
    old = _episode_end(slope, level, dist, t, vx)
    assert int(slope.next_level(old, jnp.float32(u))) == want


def test_level_fixed_without_curriculum_and_in_test_mode():
    for env in (E.make("slope", terrain_curriculum=False), E.make("slope", eval_level=5)):
        for level, dist in ((2, 1.6), (2, 0.1)):
            old = _episode_end(env, level, dist, 1000)
            assert int(env.next_level(old, jnp.float32(0.5))) == level


def test_carry_over_keeps_the_column_and_moves_the_level(slope, slope_reset):
    old = _on_tile(slope_reset(jax.random.PRNGKey(1)), 4, 7)
    qpos = old.data.qpos.at[:2].add(jnp.array([2.0, 0.0]))
    old = old.replace(data=old.data.replace(qpos=qpos),
                      info={**old.info, "t": jnp.int32(800)})
    new = slope_reset(jax.random.PRNGKey(2))
    out = jax.jit(slope.carry_over)(old, new)
    assert int(out.info["terrain"]["column"]) == 7 and int(out.info["terrain"]["level"]) == 5
    np.testing.assert_array_equal(out.info["spawn"], new.info["spawn"])


def test_reset_spawn_levels_and_columns(slope, slope_reset):
    states = [slope_reset(k) for k in jax.random.split(jax.random.PRNGKey(0), 64)]
    s = jax.tree.map(lambda *x: np.stack(x), *jax.device_get(states))
    q = np.asarray(s.data.qpos)
    np.testing.assert_allclose(q[:, 0], 1.5)
    np.testing.assert_allclose(q[:, 2], 0.18)
    assert np.abs(q[:, 1]).max() <= 2.0 and q[:, 1].std() > 0.9  # U(±2)
    levels, cols = np.asarray(s.info["terrain"]["level"]), np.asarray(s.info["terrain"]["column"])
    assert set(levels) == {0, 1, 2}  # U{0, 1, 2}
    assert set(cols) <= set(range(20)) and len(set(cols)) > 12  # U{0..19}
    assert 0.3 < np.mean(cols < 10) < 0.7
    cmd = s.info["cmd"]
    hit = np.isclose(np.asarray(cmd["vx"])[:, None], [0.2, 0.3], atol=1e-6)
    assert hit.any(axis=1).all() and hit.any(axis=0).all()  # vx in {0.2, 0.3}, both drawn
    assert np.all(np.asarray(cmd["vy"]) == 0)
    heading_err = np.asarray(cmd["heading"])  # initial heading 0
    assert np.abs(heading_err).max() <= 0.1 * np.pi + 1e-6
    # test mode (the reset's pieces, uncompiled): level 5, no jitter, vx 0.3, heading kept
    test = E.make("slope", randomize=False, eval_level=5)
    u = jnp.array([0.9, 0.1, 0.7])
    data, info = test._reset_task(states[0].data, u)
    assert int(info["terrain"]["level"]) == 5 and int(info["terrain"]["column"]) == 14
    assert float(data.qpos[1]) == 0.0
    cmd = test._sample_cmd(u, jnp.float32(0.4), test._initial_cmd_range())
    assert float(cmd["vx"]) == pytest.approx(0.3) and float(cmd["heading"]) == pytest.approx(0.4)


# --------------------------------------------------------------------------- layout, config


def test_observation_layout_and_sizes_are_stand_turns():
    env, st = E.make("slope", num_envs=2), E.make("stand_turn", num_envs=2)
    assert (env.obs_size, env.critic_obs_size, env.action_size) == (141, 176, 12)
    assert env.symmetry == st.symmetry
    pure = env.unwrapped
    assert pure.obs_spec.names == st.unwrapped.obs_spec.names
    assert pure.obs_spec.slice("command") == slice(6, 9)
    assert pure.critic_extras_spec == EXTRAS_SPEC


def test_reset_observation_and_mirror(slope, slope_reset):
    s = slope_reset(jax.random.PRNGKey(3))
    assert s.obs.shape == (47,) and s.critic_obs.shape == (82,)
    cmd = s.obs[slope.obs_spec.slice("command")]
    np.testing.assert_allclose(cmd[:2], [0.0, 2.0 * float(s.info["cmd"]["vx"])], atol=1e-7)
    m = slope.mirror_state(s)
    np.testing.assert_allclose(m.info["spawn"], s.info["spawn"] * jnp.array([1.0, -1.0]))
    for k, v in s.info["terrain"].items():
        assert m.info["terrain"][k] == v
    frame, extras = slope.observe(m.data, m.info)
    np.testing.assert_allclose(jnp.concatenate([frame, extras]),
                               slope.symmetry.critic_obs(s.critic_obs), atol=1e-6)


def test_config_and_registry():
    assert "slope" in E.names()
    cfg = E.make_config("slope")
    assert cfg.base_z == 0.18 and cfg.upright_vec == (0.4, 0.0, 1.0)
    assert cfg.reward_scales.tracking_lin_vel == 1.2
    assert cfg.reward_scales.tracking_ang_vel == 0.5 and cfg.dr.floor_friction == 0.4
    assert cfg.heading_range == pytest.approx(0.1 * np.pi)
    with pytest.raises(ValueError, match=r"eval_level must be None or one of \(0, 1, 2, 3"):
        E.make("slope", eval_level=6)
    with pytest.raises(ValueError, match="init_level_max must be one of"):
        E.make("slope", init_level_max=-1)
    with pytest.raises(ValueError, match=r"level must be one of \(0, 1"):
        SlopeEval(level=7)


# --------------------------------------------------------------------------- mirrored rollouts


def _roll(step, state, actions):
    out = []
    for a in actions:
        state = step(state, a)
        out.append(state)
    return state, jax.tree.map(lambda *x: np.stack(x), *jax.device_get(out))


def _check_mirrored_on_incline(slope, slope_reset, slope_step):
    s = _on_tile(slope_reset(jax.random.PRNGKey(7)), 5, 2, x=4.0, y=0.6)
    acts = 0.5 * jax.random.normal(jax.random.PRNGKey(8), (8, 12))
    s, _ = _roll(slope_step, s, acts[:3])
    m = jax.jit(slope.mirror_state)(s)
    rho, rho_a = slope.symmetry.critic_obs, slope.symmetry.action
    _, traj = _roll(slope_step, s, acts[3:])
    _, mtraj = _roll(slope_step, m, jax.vmap(rho_a)(acts[3:]))
    err = np.abs(mtraj.critic_obs - jax.vmap(rho)(traj.critic_obs)).max()
    print("mirror obs error on the incline:", err)
    assert err < 1e-5
    np.testing.assert_allclose(mtraj.reward, traj.reward, atol=1e-5)
    np.testing.assert_allclose(mtraj.data.qpos[:, 1], -traj.data.qpos[:, 1], atol=1e-5)
    np.testing.assert_array_equal(mtraj.terminated, traj.terminated)
    rep = EXTRAS_SPEC.term("contacts").rep
    np.testing.assert_array_equal(mtraj.info["contacts"], jax.vmap(rep)(traj.info["contacts"]))
    # it is on the incline: the terrain under the feet is above z = 0, and a foot is
    # within 3 cm of it (feet_z: the heights above the terrain)
    hf = slope.terrain_height(s.info, s.data.xpos[slope.ids.feet, :2])
    assert float(hf.min()) > 0.3 and float(traj.info["feet_z"].min()) < 0.03
    assert np.all(traj.metrics["terrain/level_5"] == 1.0)
    return traj


def test_mirrored_rollouts_on_an_incline_stay_mirrored(slope, slope_reset, slope_step):
    """On level 5 (rise/run 0.2) at x = 4, y = 0.6: 3 warm-up steps, then the state and
    its mirror image (y -> -y about the tile's centre line) for 5 steps."""
    _check_mirrored_on_incline(slope, slope_reset, slope_step)


@pytest.mark.slow  # ~1 min on 2 cores: its own step compile
def test_fast_physics_on_an_incline_mirrored_and_geometric_contacts():
    """physics=fast (support contacts: the other geoms' contacts found against both
    planes): mirrored rollouts on the incline, and the trunk lying on the incline is a
    geometric contact (a flat-floor test would miss it: it is 0.4 m above z = 0)."""
    env = E.make("slope", randomize=False, physics="fast")
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    _check_mirrored_on_incline(env, reset, step)
    s = _on_tile(reset(jax.random.PRNGKey(1)), 5, 0, x=4.0)
    d = s.data
    # the trunk box (0.236 x 0.19 x 0.109) lies on the incline, 1 cm into it
    quat = T.incline_pose(jnp.float32(0.2))[1]
    z = 0.4 + 0.109 / 2 / math.cos(math.atan(0.2)) - 0.01
    d = d.replace(qpos=d.qpos.at[2].set(z).at[3:7].set(quat))
    import mujoco.mjx as mjx

    d = mjx.forward(env.model(s.info), d)
    _, fnorm = env.contacts(env.model(s.info), d)
    assert float(fnorm[env.tracked_index(["base"])[0]]) > 0
    d = mjx.forward(env.model(s.info), d.replace(qpos=d.qpos.at[2].add(0.03)))
    _, fnorm = env.contacts(env.model(s.info), d)
    assert float(fnorm[env.tracked_index(["base"])[0]]) == 0


# --------------------------------------------------------------------------- eval protocol


def test_eval_reduce_on_hand_built_episodes():
    idx = {k: i for i, k in enumerate(PROTOCOL.metrics)}
    sums = np.zeros((2, 1, len(idx)))
    sums[0, 0, idx["eval/dx"]], sums[1, 0, idx["eval/dx"]] = 2.0, 0.5
    sums[..., idx["eval/vel_error"]] = [[100.0], [50.0]]
    sums[..., idx["eval/speed"]] = [[200.0], [100.0]]
    sums[..., idx["eval/power"]] = [[-50.0], [25.0]]
    sums[..., idx["eval/power_pos"]] = [[100.0], [50.0]]
    steps = np.array([[1000.0], [500.0]])
    rec = EpisodeRecords(sums, sums, steps, steps, np.zeros((2, 1)), np.array([[0.0], [1.0]]),
                         np.ones((2, 1)))
    out = PROTOCOL.reduce(SlopeEval(), rec, idx, 0.02)
    assert out["success"] == 0.5 and out["distance"] == pytest.approx(1.25)
    assert out["vel_error"] == pytest.approx(0.1) and out["speed"] == pytest.approx(0.2)
    assert out["energy_per_m"] == pytest.approx((-0.5 + 1.0) / 2)
    assert out["pos_energy_per_m"] == pytest.approx((1.0 + 2.0) / 2)
    assert out["survival_s"] == pytest.approx(15.0) and out["terminated_frac"] == 0.5
    conds = PROTOCOL.conditions(SlopeEval(), {})
    assert conds == {"original": {"eval_level": 5, "eval_vx": 0.3},
                     "mirrored": {"eval_level": 5, "eval_vx": 0.3, "init_clock": 0.5}}
    assert "rsi/vel_error" in PROTOCOL.metric_names()


# --------------------------------------------------------------------------- slow


@pytest.mark.slow  # ~2 min on 2 cores (train compile, eval compile of two conditions)
def test_slope_cli_smoke(tmp_path):
    import json

    from symmrl import eval as ev
    from symmrl import train

    argv = ["--task", "slope", "--variant", "eqic", "--total-steps", "128",
            "--out", str(tmp_path), "--name", "sl", "--actor-hidden", "16", "--critic-hidden",
            "16", "--num-envs", "8", "--num-steps", "8", "--num-minibatches", "2",
            "--num-epochs", "1", "--no-progress", "--updates-per-call", "2"]
    assert train.main(argv) == 0
    run = tmp_path / "sl"
    header = (run / "metrics.csv").read_text().splitlines()[0]
    assert "terrain/level_5" in header
    assert ev.main(["--run", str(run), "--num-envs", "4", "--episodes", "1"]) == 0
    res = json.loads((run / "eval.json").read_text())
    assert set(res["summary"]) == {"original", "mirrored", "rsi"}


def test_a_step_reads_only_the_integration_state_of_the_physics(slope, slope_reset,
                                                                 slope_step):
    """On the incline (level 5): what a checkpoint with ``physics="integration"`` keeps
    is all the next steps read (tests/physics_state.py)."""
    s = _on_tile(slope_reset(jax.random.PRNGKey(2)), 5, 0, x=4.0, y=0.6)
    acts = 0.5 * jax.random.normal(jax.random.PRNGKey(3), (5, slope.action_size))
    for a in acts[:2]:
        s = slope_step(s, a)
    assert_steps_read_only_the_integration_state(slope_step, s,
                                                 slope_reset(jax.random.PRNGKey(9)), acts[2:])


def test_trajectory_is_golden(slope, slope_reset, slope_step):
    """Two episodes of 5 steps (DR off: this module's compiled step), the mirror image of
    the last state and one step of it, and a carry-over agree bit for bit with
    tests/golden/slope.npz (`golden_record.task`; with DR: tests/test_golden.py)."""
    got = golden_record.task(slope, slope_reset, slope_step)
    # bit-identical on this machine (max error 0); 1e-5 for another CPU's rounding (CI)
    golden_record.compare(got, "slope.npz", rtol=1e-5, atol=1e-5)


def test_test_mode_is_the_references_noise_on_com_zero():
    """slope's test mode is `test.py`'s: obs noise and DR on, the trunk COM offset 0;
    stand_turn's own protocol turns the noise off and keeps the DR's COM draw."""
    key = jax.random.PRNGKey(3)
    test, train = E.make("slope", eval_level=5), E.make("slope")
    assert test._noise and train._noise
    com_test = np.asarray(test.reset(key).info["dr"]["com"])
    com_train = np.asarray(train.reset(key).info["dr"]["com"])
    assert np.all(com_test == 0) and np.abs(com_train).max() > 0
    st = E.make("stand_turn", eval_turn=0.5 * np.pi)
    assert not st._noise
    assert np.abs(np.asarray(st.reset(key).info["dr"]["com"])).max() > 0
    # door's test mode shares the layer's mechanism (`LeggedEnv.reset_state`)
    assert np.all(np.asarray(E.make("door", test_mode=True).reset(key).info["dr"]["com"]) == 0)
