"""dribble's ground tiles: the tile lookup, the grid's mirror, the tiles in reset and
step (slow: the step's friction is the tile's under the trunk)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import symmrl.envs as E
from symmrl.envs import dribble as dr


def test_tile_lookup_and_its_mirror():
    n, size = 21, 5.0
    idx = lambda x, y: int(dr.tile_index(jnp.array([x, y]), n, size))
    mid = n * n // 2
    assert idx(0.0, 0.0) == mid == idx(2.4, -2.4)  # the spawn: the middle tile's centre
    assert idx(2.6, 0.0) == mid + n and idx(0.0, -2.6) == mid - 1
    assert idx(1e3, -1e3) == (n - 1) * n and idx(-1e3, 1e3) == n - 1  # edges extend
    rng = np.random.default_rng(0)
    tiles = jnp.asarray(rng.uniform(0.7, 4.0, n * n))
    mirrored = dr.tile_mirror(n)(tiles)
    for x, y in rng.uniform(-60, 60, (50, 2)):
        assert mirrored[idx(x, -y)] == tiles[idx(x, y)]
    assert dr.tile_mirror(1)(jnp.ones(1)) == 1.0
    with pytest.raises(ValueError, match="odd"):
        E.make_config("dribble", ground_tiles=20)


def test_reset_draws_tiles_and_mirrors_them():
    env = E.make("dribble")  # DR on: per-tile frictions
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    tiles = np.asarray(s.info["tiles"])
    assert tiles.shape == (441,) and 0.7 <= tiles.min() < tiles.max() <= 4.0
    assert float(s.info["ground_friction"]) == tiles[220]
    m = jax.jit(env.mirror_state)(s)
    np.testing.assert_array_equal(np.asarray(m.info["tiles"]).reshape(21, 21),
                                  tiles.reshape(21, 21)[:, ::-1])


@pytest.mark.slow  # ~1 min on 2 cores: compiles the dribble step
def test_step_takes_the_friction_of_the_tile_under_the_trunk():
    env = E.make("dribble")
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    qpos = s.data.qpos.at[0:2].set(jnp.array([7.0, -3.0]))  # tile ix 11, iy 9
    s = s.replace(data=s.data.replace(qpos=qpos))
    s2 = jax.jit(env.step)(s, jnp.zeros(12))
    want = s.info["tiles"][dr.tile_index(s2.data.qpos[0:2], 21, 5.0)]
    assert int(dr.tile_index(s2.data.qpos[0:2], 21, 5.0)) == 11 * 21 + 9
    assert float(s2.info["ground_friction"]) == float(want)
    assert float(want) != float(s.info["ground_friction"])
    # the next step's model has the PhysX average of the robot's 1.0 and that tile's
    floor = env.ids.floor
    np.testing.assert_allclose(env.model(s2.info).geom_friction[floor, 0],
                               dr.lg.physx_friction(dr.ROBOT_FRICTION, want), rtol=1e-6)
