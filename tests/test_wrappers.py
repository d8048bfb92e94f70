"""Tests of the env wrappers on the pure-JAX probe point mass (and one tiny MJX model)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl.envs import probe, wrappers
from symmrl.envs.wrappers import AutoReset, EpisodeLimit, NanGuard, ObsHistory
from symmrl.symmetry import SignedPerm

B = 4


F = 6  # probe frame: position, velocity, goal


def _venv(**kw):
    return wrappers.wrap(probe.Probe(probe.ProbeConfig(**kw)), B)


def _leaves(tree):
    """Leaves as numpy arrays (PRNG keys as their raw data)."""
    as_np = lambda x: np.asarray(
        jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x
    )
    return [as_np(x) for x in jax.tree.leaves(tree)]


def _roller(venv):
    """A jitted ``(key, actions[T, B, A]) -> (final state, per-step states)``."""

    def body(s, a):
        s = venv.step(s, a)
        return s, s

    return jax.jit(lambda k, a: jax.lax.scan(body, venv.reset(k), a))


def _rollout(venv, key, actions):
    return _roller(venv)(key, actions)


def test_shapes_and_jit():
    venv = _venv(history_length=3)
    s = jax.jit(venv.reset)(jax.random.key(0))
    assert venv.obs_size == 18 and venv.critic_obs_size == 20 and venv.action_size == 2
    assert s.obs.shape == (B, venv.obs_size) and s.critic_obs.shape == (B, venv.critic_obs_size)
    s2 = jax.jit(venv.step)(s, jnp.zeros((B, 2)))
    assert jax.tree.structure(s) == jax.tree.structure(s2)
    for a, b in zip(jax.tree.leaves(s), jax.tree.leaves(s2)):
        assert a.shape == b.shape and a.dtype == b.dtype and a.shape[0] == B
    assert venv.symmetry.obs.size == 18 and venv.symmetry.critic_obs.size == 20


def test_truncation_and_autoreset_keep_final_obs():
    venv = _venv(episode_length=5)
    _, traj = _rollout(venv, jax.random.key(1), jnp.zeros((6, B, 2)))
    trunc, term = np.asarray(traj.truncated), np.asarray(traj.terminated)
    assert (term == 0).all()
    np.testing.assert_array_equal(trunc[:, 0], [0, 0, 0, 0, 1, 0])
    np.testing.assert_array_equal(traj.info["episode_length"][4], [5] * B)
    # zero action, zero velocity: the point stays put, so the last obs is the first obs
    first = traj.info["final_obs"][0]
    np.testing.assert_allclose(traj.info["final_obs"][4], first)
    assert not np.allclose(traj.obs[4], first)  # already the new episode
    np.testing.assert_array_equal(traj.info["episode_step"][4], 0)
    # the episode return is the sum of the finished episode's rewards
    np.testing.assert_allclose(traj.info["episode_return"][4], traj.reward[:5].sum(0), rtol=1e-6)
    # and it restarts afterwards
    np.testing.assert_allclose(traj.info["episode_return"][5], traj.reward[5], rtol=1e-6)
    # DR parameters drawn at creation survive the reset
    np.testing.assert_array_equal(traj.info["dr"]["mass"][4], traj.info["dr"]["mass"][0])


def test_termination_path():
    venv = _venv(episode_length=100)
    push = jnp.zeros((30, B, 2)).at[:, 0, 0].set(50.0)  # env 0 leaves the disc fast
    _, traj = _rollout(venv, jax.random.key(2), push)
    term = np.asarray(traj.terminated[:, 0])
    t = int(np.argmax(term))
    assert term[t] == 1 and traj.truncated[t, 0] == 0
    assert np.linalg.norm(traj.info["final_obs"][t, 0, :2]) > 2.0
    assert np.linalg.norm(traj.obs[t, 0, :2]) <= np.sqrt(2.0)  # reset inside [-1, 1]^2
    assert (np.asarray(traj.terminated[:, 1:]) == 0).all()


def test_same_key_same_trajectory():
    venv = _venv(episode_length=7)
    acts = jax.random.normal(jax.random.key(3), (20, B, 2))
    roll = _roller(venv)
    _, a = roll(jax.random.key(4), acts)
    _, b = roll(jax.random.key(4), acts)
    _, c = roll(jax.random.key(5), acts)
    for x, y in zip(_leaves(a), _leaves(b)):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a.obs, c.obs)


def test_history_order_zeroing_and_symmetry():
    base = probe.Probe(probe.ProbeConfig(episode_length=3))
    env = AutoReset(EpisodeLimit(ObsHistory(base, 3)))
    step = jax.jit(env.step)
    s0 = jax.jit(env.reset)(jax.random.key(6))
    f = F
    np.testing.assert_array_equal(s0.obs[: 2 * f], 0.0)
    np.testing.assert_array_equal(s0.obs[2 * f :], s0.critic_obs[2 * f : 3 * f])
    frames = [s0.obs[2 * f :]]
    s = s0
    for _ in range(2):
        s = step(s, jnp.array([1.0, 0.5]))
        frames.append(s.obs[2 * f :])
    np.testing.assert_allclose(s.obs, jnp.concatenate(frames))  # oldest → newest
    np.testing.assert_allclose(s.critic_obs[-2], s.info["dr"]["mass"])
    s = step(s, jnp.array([1.0, 0.5]))  # truncated: history zeroed again
    assert s.truncated == 1
    np.testing.assert_array_equal(s.obs[: 2 * f], 0.0)
    # derived symmetry: frame rep tiled, extras appended
    sym = env.symmetry
    x = jnp.arange(3.0 * f + 2)
    expect = jnp.concatenate([base.symmetry.obs(x[i * f : (i + 1) * f]) for i in range(3)]
                             + [x[3 * f:]])
    np.testing.assert_array_equal(sym.critic_obs(x), expect)
    np.testing.assert_array_equal(sym.obs(x[:3 * f]), expect[:3 * f])


def test_nan_guard_isolates_the_blown_up_env():
    venv = _venv(episode_length=50)
    step = jax.jit(venv.step)
    s = jax.jit(venv.reset)(jax.random.key(7))
    act = jnp.ones((B, 2))
    clean = step(s, act)
    bad_v = s.data["v"].at[1].set(jnp.array([jnp.nan, jnp.inf]))
    forced = step(s.replace(data={**s.data, "v": bad_v}), act)
    others = np.array([0, 2, 3])
    for x, y in zip(_leaves(clean), _leaves(forced)):
        np.testing.assert_array_equal(x[others], y[others])
    assert forced.terminated[1] == 1 and forced.truncated[1] == 0
    np.testing.assert_array_equal(forced.metrics["nan_resets"], [0, 1, 0, 0])
    for leaf in _leaves(forced):
        assert np.isfinite(leaf.astype(np.float64)).all()
    again = step(forced, act)
    assert np.isfinite(np.asarray(again.obs)).all() and again.terminated[1] == 0


def test_nan_guard_alone_checks_obs():
    env = NanGuard(probe.Probe())
    s = env.reset(jax.random.key(8))
    s = s.replace(data={**s.data, "p": jnp.array([jnp.nan, 0.0])})
    out = env.step(s, jnp.zeros(2))
    assert out.terminated == 1 and out.metrics["nan_resets"] == 1
    assert np.isfinite(out.obs).all() and np.isfinite(out.reward)


class _Curriculum(probe.Probe):
    """Shared level = running batch mean of |p|, replicated over the batch."""

    def reset(self, key):
        s = super().reset(key)
        return s.replace(info={**s.info, "shared": {"level": jnp.zeros(())}})

    def update_shared(self, state):
        level = wrappers.replicated_mean(jnp.linalg.norm(state.data["p"], axis=-1))
        return state.replace(info={**state.info, "shared": {"level": level}})


def test_update_shared_and_carry_over():
    venv = wrappers.wrap(_Curriculum(probe.ProbeConfig(episode_length=2)), B)
    s, _ = _rollout(venv, jax.random.key(9), jnp.zeros((2, B, 2)))  # ends in truncation
    assert s.truncated.all()  # so the shared entry had to survive the reset
    level = np.asarray(s.info["shared"]["level"])
    assert level.shape == (B,) and np.all(level == level[0]) and level[0] > 0


def test_vecenv_rejects_bad_action_shape():
    venv = _venv()
    s = venv.reset(jax.random.key(0))
    with pytest.raises(ValueError, match=r"action must have shape \[4, 2\]"):
        venv.step(s, jnp.zeros((3, 2)))


def test_dr_params_change_mjx_physics():
    mujoco = pytest.importorskip("mujoco")
    from mujoco import mjx

    xml = """<mujoco><option timestep="0.01" gravity="0 0 0"/><worldbody>
      <body name="b"><joint name="x" type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.1" mass="1"/></body></worldbody>
      <actuator><motor joint="x"/></actuator></mujoco>"""
    model = mjx.put_model(mujoco.MjModel.from_xml_string(xml))
    data = mjx.make_data(model).replace(ctrl=jnp.ones(1))

    def step(dr, d):
        m = wrappers.with_params(model, {"body_mass": model.body_mass.at[1].set(dr["mass"])})
        return mjx.step(m, d)

    dr = {"mass": jnp.array([1.0, 2.0])}
    out = jax.jit(jax.vmap(step, in_axes=(0, None)))(dr, data)
    v = np.asarray(out.qvel[:, 0])
    assert v[0] > 0 and abs(v[0] / v[1] - 2.0) < 0.05


def test_mirror_state_through_the_stack():
    venv = _venv(history_length=2, episode_length=3)
    s = venv.reset(jax.random.key(10))
    s = venv.step(s, jnp.ones((B, 2)))
    m = venv.mirror_state(s)
    sym = venv.symmetry
    np.testing.assert_allclose(m.obs, sym.obs(s.obs))
    np.testing.assert_allclose(m.critic_obs, sym.critic_obs(s.critic_obs))
    np.testing.assert_allclose(m.info["final_obs"], sym.obs(s.info["final_obs"]))
    # stepping the mirrored state with the mirrored action mirrors the next state
    a = jax.random.normal(jax.random.key(11), (B, 2))
    np.testing.assert_allclose(
        venv.step(m, sym.action(a)).obs, sym.obs(venv.step(s, a).obs), atol=1e-6
    )


def test_history_needs_consistent_specs():
    class NoSpec(probe.Probe):
        obs_spec = None

    with pytest.raises(ValueError, match="must declare obs_spec"):
        ObsHistory(NoSpec(), 2)

    class WrongRep(probe.Probe):
        @property
        def symmetry(self):
            sym = super().symmetry  # an identity obs rep, disagreeing with obs_spec
            return type(sym)(SignedPerm.identity(6), SignedPerm.identity(8), sym.action)

    with pytest.raises(ValueError, match="differs from symmetry.obs"):
        ObsHistory(WrongRep(), 2)
