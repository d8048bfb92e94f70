"""dribble's ball bounce (`symmrl.envs.dribble_bounce`): the calibration table and its
inverse, and in MJX the ball dropped on the floor of the task's scene (its 5 ms step and
solver, without the robot) bounces with the coefficient asked for, whatever the ball's
mass and the tile's friction; slow: the same in the env's step, by the tile under the
ball. The env's tiles (draws, mirror, the contact's model) are in test_dribble_tiles.py.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import symmrl.envs as E
from symmrl.envs import dribble as dr
from symmrl.envs import dribble_bounce as bounce

TARGETS = (0.0, 0.25, 0.5, 0.75, 0.9)
NOMINAL = (0.207, 1.675)
"""The nominal ball's mass (kg) and its contact friction (the mean tile's)."""
EXTREMES = ((0.159, 0.85), (0.159, 2.5), (0.254, 0.85), (0.254, 2.5))
"""The task's lightest and heaviest ball on the most and least slippery tiles."""


@pytest.fixture(scope="module")
def env():
    return E.make("dribble")


def test_damping_ratio_inverts_the_calibration():
    z = bounce.damping_ratio(jnp.asarray(bounce.BOUNCE_KNOTS))
    np.testing.assert_allclose(z, bounce.ZETA_KNOTS, atol=1e-6)
    e = jnp.linspace(-0.5, 1.5, 201)
    z = np.asarray(bounce.damping_ratio(e))
    assert np.all(np.diff(z) <= 0) and z[0] == 1.0 and z[-1] == 0.0
    assert float(bounce.physx_restitution(0.0, 0.8)) == pytest.approx(0.4)


def test_normal_impedance_falls_with_the_pyramid_friction(env):
    c = env.bounce
    assert c.pyramidal and c.dmax == 0.95
    lo, hi = (float(bounce.normal_impedance(0.207, mu, c)) for mu in (0.85, 2.5))
    assert 0.9 < lo < 1.0 and 0.4 < hi < 0.7
    ell = bounce.BounceContact(c.dmax, c.invweight, False, c.impratio)
    assert float(bounce.normal_impedance(0.207, 0.85, ell)) == float(
        bounce.normal_impedance(0.207, 2.5, ell))


def test_the_ball_bounces_as_asked_in_mjx(env):
    """Dropped from 0.5 m (3.1 m/s): the measured e is the target's within 0.02 for the
    nominal ball and within 0.03 for the task's extreme masses and frictions (measured:
    0.000, 0.254, 0.503, 0.752, 0.897; extremes 0.495-0.507 at 0.5); it grows with the
    target; MuJoCo's default solref (0.02, 1), the contact before restitution, is
    inelastic; a solref left uncompensated for the pyramid's impedance bounces higher on
    the grippiest tile (the compensation is needed)."""
    mj = bounce.drop_model(env.robot.scene_path("ball"), "trunk", env.mj_model)
    radius = float(mj.geom_size[mj.geom("ball").id, 0])
    rows = [(e, *NOMINAL) for e in TARGETS] + [(0.5, m, mu) for m, mu in EXTREMES]
    solref = [bounce.bounce_solref(jnp.float32(e), m, mu, env.bounce) for e, m, mu in rows]
    solref += [jnp.array([0.02, 1.0]),
               jnp.array([-bounce.STIFFNESS, -2 * 0.23 * bounce.STIFFNESS ** 0.5])]
    rows += [(None, *NOMINAL), (None, 0.254, 2.5)]
    mass, mu = (np.array([r[i] for r in rows]) for i in (1, 2))
    z, vz = bounce.drop(mj, np.stack(solref), mass, mu, np.full(len(rows), 0.5), seconds=0.8)
    e = np.array([bounce.bounce_coefficient(z[i], vz[i], radius)[0] for i in range(len(rows))])
    print("measured e:", np.round(e, 3))
    n = len(TARGETS)
    np.testing.assert_allclose(e[:n], TARGETS, atol=0.02)
    assert np.all(np.diff(e[:n]) > 0.1)
    np.testing.assert_allclose(e[n:n + 4], 0.5, atol=0.03)
    assert e[-2] == 0.0  # the old inelastic contact
    assert e[-1] > 0.55  # ζ 0.23 uncompensated at μ 2.5: bounces as ζ ≈ 0.18 would


def _drop_state(env, state, xy, height, restitution):
    """``state`` with the ball at rest ``height`` m above tile ``xy`` of the given
    restitution (the tile's friction left), its random jumps off."""
    i = dr.tile_index(jnp.asarray(xy), env.config.ground_tiles, env.config.tile_size)
    info = {**state.info, "tile_restitution": state.info["tile_restitution"].at[i].set(
        restitution)}
    info["ball_tile"] = {"friction": info["tiles"][i], "restitution": jnp.float32(restitution)}
    bq, bd = env.ball_qpos, env.ball_dof
    qpos = state.data.qpos.at[bq:bq + 3].set(jnp.array([*xy, 0.0889 + height]))
    qvel = state.data.qvel.at[bd:bd + 6].set(0.0)
    return state.replace(data=state.data.replace(qpos=qpos, qvel=qvel), info=info)


@pytest.mark.slow  # ~1 min on 2 cores: compiles the dribble step
def test_step_bounces_the_ball_by_the_tile_under_it():
    """The ball dropped 0.5 m onto a tile 7 m from the robot bounces (policy-step samples)
    with the contact coefficient, PhysX's average of its 0 and the tile's: 0.5 on a tile
    of 1, 0 on a tile of 0; the pair takes that tile's friction, the floor the trunk's."""
    env = E.make("dribble", ball_pos_reset_prob=0.0, ball_vel_reset_prob=0.0)
    step = jax.jit(env.step)
    s0 = jax.jit(env.reset)(jax.random.PRNGKey(3))
    radius = 0.0889
    out = {}
    for tile_e in (1.0, 0.0):
        s = _drop_state(env, s0, (7.0, -3.0), 0.5, tile_e)
        assert float(env.ball_restitution(s.info)) == 0.5 * tile_e
        zs, vs = [], []
        for _ in range(30):  # 0.6 s: the impact at ~0.32 s, the rebound's apex at ~0.5 s
            s = step(s, jnp.zeros(12))
            zs.append(float(s.data.qpos[env.ball_qpos + 2]))
            vs.append(float(s.data.qvel[env.ball_dof + 2]))
        out[tile_e] = bounce.bounce_coefficient(np.array(zs), np.array(vs), radius)[0]
        i = int(dr.tile_index(jnp.array([7.0, -3.0]), 21, 5.0))
        m = env.model(s.info)
        np.testing.assert_allclose(m.pair_friction[env.ball_pair, 0],
                                   dr.lg.physx_friction(1.0, s.info["tiles"][i]), rtol=1e-6)
        np.testing.assert_allclose(m.geom_friction[env.ids.floor, 0],
                                   dr.lg.physx_friction(1.0, s.info["ground_friction"]),
                                   rtol=1e-6)
    print("bounce in the env:", out)
    assert out[1.0] == pytest.approx(0.5, abs=0.04) and out[0.0] == 0.0
