"""dribble's ground tiles: the tile lookup, the grid's mirror, the reference's border
rings, the tiles (friction and restitution) in reset and in the model of the ball's
contact (slow: the step's friction is the tile's under the trunk). The ball's bounce
itself: test_dribble_bounce.py."""

import dataclasses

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


def test_border_rings_as_the_reference_lays_them():
    """The reference's terrain: a 10 x 10 square of tiles a robot spawns on, ringed by 5
    rings of friction 3.0. Tile (dx, dy) from the spawn tile is inside the square with
    probability p(dx)·p(dy), p(d) = (10 − |d|)/10 for a spawn tile drawn on the square."""
    n, inner = 21, 10
    masks = jax.jit(jax.vmap(lambda k: dr.border_mask(k, n, inner)))(
        jax.random.split(jax.random.PRNGKey(0), 4000))
    masks = np.asarray(masks).reshape(-1, n, n)
    inside = ~masks
    # each draw: one 10 x 10 block containing the spawn tile, the rest border
    assert (inside.sum((1, 2)) == inner * inner).all() and inside[:, n // 2, n // 2].all()
    rows, cols = inside.any(2), inside.any(1)
    assert (rows.sum(1) == inner).all() and (cols.sum(1) == inner).all()
    assert (inside == rows[:, :, None] & cols[:, None, :]).all()
    d = np.abs(np.arange(n) - n // 2)
    p = np.maximum(0, inner - d) / inner
    np.testing.assert_allclose(inside.mean(0), np.outer(p, p), atol=0.03)
    assert not np.asarray(dr.border_mask(jax.random.PRNGKey(1), 1, inner)).any()
    with pytest.raises(ValueError, match="spawn_tiles must be an int >= 1, got 0"):
        E.make_config("dribble", spawn_tiles=0)


def test_reset_draws_tiles_and_mirrors_them():
    """Per tile a friction and a restitution; the ball's contact takes the tile's under the
    ball (its friction, and the solref of PhysX's average of its 0 and the tile's
    restitution), restitution=False leaves MuJoCo's default (0.02, 1); the mirror flips
    both grids and keeps the ball's tile, which is the tile under the mirrored ball."""
    env = E.make("dribble")  # DR on: per-tile frictions and restitutions
    reset = jax.jit(env.reset)
    s = reset(jax.random.PRNGKey(0))
    tiles, rest = np.asarray(s.info["tiles"]), np.asarray(s.info["tile_restitution"])
    assert tiles.shape == rest.shape == (441,)
    grid = tiles.reshape(21, 21)
    inner = grid != 3.0  # the border rings' friction; U(0.7, 4.0) hits it with p 0
    assert inner.sum() == 100 and inner[10, 10]  # the spawn square, the spawn tile in it
    inner_tiles = grid[inner]
    assert 0.7 <= inner_tiles.min() < inner_tiles.max() <= 4.0 and 0.0 <= rest.min() < rest.max() <= 1.0
    assert abs(np.corrcoef(inner_tiles, rest[inner.reshape(-1)])[0, 1]) < 0.3  # independent
    no_border = dr.Dribble(dataclasses.replace(env.config, border=False))
    free = np.asarray(jax.jit(no_border.reset)(jax.random.PRNGKey(0)).info["tiles"])
    # the same draws: to float32 rounding (the two programs may fuse lo + u * (hi - lo)
    # differently; 1 ulp apart with XLA's CPU fusion emitters off); other draws differ by ~1
    np.testing.assert_allclose(free[inner.reshape(-1)], inner_tiles, rtol=1e-6, atol=0)
    assert 0.7 <= free.min() and (free != 3.0).all()
    assert float(s.info["ground_friction"]) == tiles[220]
    ball = s.data.qpos[env.ball_qpos:env.ball_qpos + 2]
    i = int(dr.tile_index(ball, 21, 5.0))
    assert float(s.info["ball_tile"]["friction"]) == tiles[i]
    assert float(s.info["ball_tile"]["restitution"]) == rest[i]
    m = env.model(s.info)
    mu = dr.lg.physx_friction(1.0, tiles[i])
    np.testing.assert_allclose(m.pair_friction[env.ball_pair, :2], [mu, mu], rtol=1e-6)
    np.testing.assert_allclose(m.pair_solref[env.ball_pair], dr.bounce.bounce_solref(
        jnp.float32(rest[i] / 2), dr.BALL_MASS * s.info["ball"]["mass"], mu, env.bounce),
        rtol=1e-6)
    assert float(m.pair_solref[env.ball_pair, 0]) < 0  # direct (−stiffness, −damping)
    off = dr.Dribble(dataclasses.replace(env.config, restitution=False)).model(s.info)
    np.testing.assert_allclose(off.pair_solref[env.ball_pair], [0.02, 1.0])
    np.testing.assert_array_equal(off.pair_solref[env.ball_pair], off.geom_solref[env.ids.floor])
    mir = jax.jit(env.mirror_state)(s)
    np.testing.assert_array_equal(np.asarray(mir.info["tiles"]).reshape(21, 21),
                                  tiles.reshape(21, 21)[:, ::-1])
    np.testing.assert_array_equal(np.asarray(mir.info["tile_restitution"]).reshape(21, 21),
                                  rest.reshape(21, 21)[:, ::-1])
    mball = mir.data.qpos[env.ball_qpos:env.ball_qpos + 2]
    np.testing.assert_allclose(mball, ball * jnp.array([1.0, -1.0]), atol=1e-7)
    j = int(dr.tile_index(mball, 21, 5.0))
    assert float(mir.info["tile_restitution"][j]) == float(mir.info["ball_tile"]["restitution"])
    assert mir.info["ball_tile"] == s.info["ball_tile"]
    np.testing.assert_array_equal(env.model(mir.info).pair_solref, m.pair_solref)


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
