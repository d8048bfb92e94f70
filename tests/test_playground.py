"""The MuJoCo Playground bridge (`symmrl.envs.playground`) and the Go1 joystick symmetry.

The bridge is tested on a symmrl-made Playground-style env (a point mass on two slide
joints, written here as an ``MjxEnv`` subclass when ``mujoco_playground`` is installed,
else with the same interface), so it runs offline and without the extra. The Go1 tests
need ``mujoco_playground`` and its Menagerie assets and skip, saying why, without them.
"""

import types

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from flax import struct
from mujoco import mjx

from symmrl import symmetry as sym
from symmrl.cli import check_task
from symmrl.envs import from_playground, spec, wrap
from symmrl.envs.info_spec import InfoSpec, InfoTerm
from symmrl.envs.playground import StateMirror, menagerie_missing
from symmrl.envs.registry import is_task

try:
    from ml_collections import config_dict
    from mujoco_playground import MjxEnv as _Base
    from mujoco_playground import State as PGState

    _config = lambda **kw: config_dict.create(**kw)
except ImportError:  # the same interface, without the extra
    _Base = object
    _config = lambda **kw: types.SimpleNamespace(**kw)

    @struct.dataclass
    class PGState:
        data: mjx.Data
        obs: dict
        reward: jax.Array
        done: jax.Array
        metrics: dict
        info: dict

XML = """
<mujoco>
  <option timestep="0.04"/>
  <worldbody>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0" damping="0.5"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0.5"/>
      <geom type="sphere" size="0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x" gear="50"/>
    <motor joint="y" gear="50"/>
  </actuator>
</mujoco>
"""
XY = sym.SignedPerm([0, 1], [1, -1])  # a planar polar vector under y → −y


class PointMass(_Base):
    """Drive a point mass to a goal; done when it leaves the unit disc."""

    def __init__(self):
        if _Base is not object:
            super().__init__(_config(ctrl_dt=0.04, sim_dt=0.04, episode_length=8))
        else:
            self._config = _config(ctrl_dt=0.04, sim_dt=0.04, episode_length=8)
        self._mj_model = mujoco.MjModel.from_xml_string(XML)
        self._mjx_model = mjx.put_model(self._mj_model)

    xml_path = property(lambda self: "<string>")
    action_size = property(lambda self: 2)
    mj_model = property(lambda self: self._mj_model)
    mjx_model = property(lambda self: self._mjx_model)
    dt = property(lambda self: 0.04)

    def _obs(self, data, info):
        state = jnp.concatenate([data.qpos, data.qvel])
        return {"state": state, "privileged_state": jnp.concatenate([state, info["goal"]])}

    def reset(self, rng):
        k1, k2 = jax.random.split(rng)
        data = mjx.make_data(self.mj_model).replace(
            qpos=jax.random.uniform(k1, (2,), minval=-0.5, maxval=0.5))
        info = {"goal": jax.random.uniform(k2, (2,), minval=-0.5, maxval=0.5),
                "steps": jnp.zeros((), jnp.int32)}
        return PGState(data, self._obs(data, info), jnp.zeros(()), jnp.zeros(()),
                       {"dist": jnp.zeros(())}, info)

    def step(self, state, action):
        data = state.data.replace(ctrl=action)
        data = mjx.step(self.mjx_model, data)
        state.info["steps"] += 1  # in place, as Playground's envs do
        dist = jnp.linalg.norm(data.qpos - state.info["goal"])
        done = (jnp.linalg.norm(data.qpos) > 1.0).astype(jnp.float32)
        return state.replace(data=data, obs=self._obs(data, state.info),
                             reward=jnp.exp(-dist), done=done, metrics={"dist": dist})


SYMMETRY = sym.MDPSymmetry(sym.SignedPerm.concat([XY, XY]),
                           sym.SignedPerm.concat([XY, XY, XY]), XY)
MIRROR = StateMirror(qpos=XY, qvel=XY, ctrl=XY,
                     info=InfoSpec((InfoTerm("goal", XY), InfoTerm("steps", None))))


def mass_dr(model, rng):
    """A Playground-style randomiser: the mass's body_mass × U(0.5, 2) per env."""
    scale = jax.vmap(lambda k: jax.random.uniform(k, minval=0.5, maxval=2.0))(rng)
    mass = model.body_mass[None] * jnp.stack([jnp.ones_like(scale), scale], axis=1)
    in_axes = jax.tree.map(lambda x: None, model).tree_replace({"body_mass": 0})
    return model.tree_replace({"body_mass": mass}), in_axes


@pytest.fixture(scope="module")
def rollout():
    """A 4-env batch of the bridged point mass (with DR) and its compiled step."""
    env = from_playground(PointMass(), SYMMETRY, mirror=MIRROR, randomization_fn=mass_dr)
    venv = wrap(env, 4)
    return env, venv, jax.jit(venv.reset), jax.jit(venv.step)


def test_bridge_maps_obs_done_truncation_and_dr(rollout):
    env, venv, reset, step = rollout
    assert (env.obs_size, env.critic_obs_size, env.action_size) == (4, 6, 2)
    assert env.episode_length == 8  # from the Playground config
    s = reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(s.obs, s.info["pg_obs"]["state"])
    np.testing.assert_array_equal(s.critic_obs[:, 4:], s.info["pg"]["goal"])
    mass = np.asarray(s.info["dr"]["body_mass"])
    assert mass.shape == (4, 2) and len(np.unique(mass[:, 1])) == 4  # one draw per env
    # same push on every env: heavier masses move less (the DR model is the one stepped)
    a = jnp.tile(jnp.array([[0.3, 0.0]]), (4, 1))
    s1 = step(s, a)
    dv = np.asarray(s1.data.qvel[:, 0] - s.data.qvel[:, 0])
    assert np.all(np.diff(dv[np.argsort(mass[:, 1])]) < 0), (mass, dv)
    terminated = truncated = 0
    for _ in range(9):
        s = step(s, jnp.full((4, 2), 1.0))  # pushed out of the disc: done from Playground
        terminated += np.asarray(s.terminated)
        truncated += np.asarray(s.truncated)
        np.testing.assert_array_equal(s.info["dr"]["body_mass"], mass)  # kept on reset
    assert terminated.sum() > 0 and np.all(np.asarray(s.info["pg"]["steps"]) < 9)
    s = reset(jax.random.PRNGKey(1))
    for _ in range(8):  # held still: only the time limit ends the episode, as truncation
        s = step(s, jnp.zeros((4, 2)))
    assert np.all(s.truncated == 1) and np.all(s.terminated == 0)


def test_mirrored_rollout_is_the_mirror_image(rollout):
    """The twin from `mirror_state`, fed mirrored actions, stays the mirror image (the DR
    mass is mirror invariant, so the DR'd batch can be mirrored as it is)."""
    env, venv, reset, step = rollout
    s = reset(jax.random.PRNGKey(3))
    t = venv.mirror_state(s)
    rng = np.random.default_rng(0)
    for _ in range(6):
        a = jnp.asarray(rng.uniform(-0.2, 0.2, (4, 2)), jnp.float32)
        s, t = step(s, a), step(t, XY(a))
        assert not np.any(np.asarray(s.terminated))
        np.testing.assert_allclose(t.obs, SYMMETRY.obs(s.obs), atol=1e-6)
        np.testing.assert_allclose(t.critic_obs, SYMMETRY.critic_obs(s.critic_obs), atol=1e-6)
        np.testing.assert_allclose(t.reward, s.reward, atol=1e-6)
    assert np.abs(np.asarray(s.obs[:, 1])).max() > 1e-2  # off the mirror plane: not trivial


def test_errors_and_registry_names():
    with pytest.raises(ValueError, match=r"\(4, 6, 2\)"):
        from_playground(PointMass(), sym.MDPSymmetry(XY, XY, XY))
    with pytest.raises(NotImplementedError, match="StateMirror"):
        from_playground(PointMass(), SYMMETRY).mirror_state(None)
    assert is_task("playground:Go1JoystickFlatTerrain") and not is_task("playground:Nope")
    check_task("playground:Go1JoystickFlatTerrain")  # accepted by the CLIs
    with pytest.raises(KeyError, match="playground:Go1JoystickFlatTerrain"):
        spec("playground:Nope")
    assert spec("playground:Go1JoystickFlatTerrain").config_cls().impl == "jax"


def test_go1_symmetry_is_declared_consistently():
    from symmrl.envs import playground_go1 as pg

    assert pg.STATE_SPEC.size == 48 and pg.STATE_SPEC.size + pg.PRIVILEGED_SPEC.size == 123
    for rep in (pg.GO1_JOYSTICK.obs, pg.GO1_JOYSTICK.critic_obs, pg.GO1_JOYSTICK.action):
        assert rep.elements[1].is_involution() and not rep.elements[1].is_identity()
    m = pg.GO1_JOYSTICK_MIRROR
    assert m.qpos.size == 19 and m.qvel.size == 18 and m.ctrl == sym.quadruped_joints()


# --------------------------------------------------------------------------- real Go1

needs_menagerie = pytest.mark.skipif(menagerie_missing() is not None,
                                     reason=str(menagerie_missing()))


@pytest.fixture(scope="module")
def go1():
    from symmrl.envs import playground_go1 as pg

    overrides = {"noise_config.level": 0.0}
    return (pg.make_env(randomize=False, config_overrides=overrides),
            pg.make_env(randomize=False, config_overrides=overrides, symmetric=True))


@needs_menagerie
def test_go1_mirror_check(go1):
    from symmrl.envs.mirror_check import check_mirror, free_joint_reps
    from symmrl.envs.playground_go1 import GO1_JOYSTICK_MIRROR as M

    raw, fixed = go1
    report = check_mirror(raw.pg_env.mj_model)
    assert report.joint_rep == sym.quadruped_joints(), str(report)
    qpos, qvel = free_joint_reps(raw.pg_env.mj_model)
    assert sym.SignedPerm.concat([qpos, sym.quadruped_joints()]) == M.qpos
    assert sym.SignedPerm.concat([qvel, sym.quadruped_joints()]) == M.qvel
    assert any(i.kind == "body" and i.quantity == "com" and "trunk" in i.name
               for i in report.issues), str(report)
    bodies = [i for i in check_mirror(fixed.pg_env.mj_model).issues
              if i.kind in ("body", "joint", "actuator")]
    assert not bodies, "\n".join(map(str, bodies))


@pytest.mark.slow  # ~110 s on 2 CPU cores (the Go1 MJX compile)
@needs_menagerie
def test_go1_mirrored_rollout(go1):
    _, env = go1  # symmetrized, no noise, nominal model
    step = jax.jit(env.step)
    s = env.reset(jax.random.PRNGKey(0))
    s = s.replace(info={**s.info, "pg": {**s.info["pg"], "steps_until_next_cmd": 10**6}})
    t = env.mirror_state(s)
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = jnp.asarray(rng.uniform(-0.5, 0.5, 12), jnp.float32)
        s, t = step(s, a), step(t, env.symmetry.action(a))
    err = np.abs(np.asarray(t.critic_obs) - np.asarray(env.symmetry.critic_obs(s.critic_obs)))
    assert err.max() < 1e-3, err.max()
