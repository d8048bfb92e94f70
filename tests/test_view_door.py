"""symmrl.view for door: the right-door and the left-door episode side by side (.rrd), the
hinge angle and base x of both against time with the success thresholds (the plot).

The default tests run `view_rollout.rollout` as a Python loop over the session's compiled
pure door step (tests/conftest.py; the left-door env's step is the same program, so the
session's persistent compilation cache loads it), each side a batch of one, with a
small policy of random parameters on the pure env's observation: an equivariant one
(eqic) drives both sides into mirror-image episodes, a plain MLP (ppo) does not (these
three are slow-marked, `RECORDED`). The command's own program (`view.record`, a jitted
scan of the two batched envs with auto-reset) is slow-marked.
"""

import math
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import symmrl.envs as E
from symmrl import view, view_plot, view_rollout
from symmrl.envs import door as dr
from symmrl.envs import door_scene as ds
from symmrl.nets import make_actor_critic

# shares the session's compiled door step (conftest `door_step`) with tests/test_door.py
pytestmark = pytest.mark.xdist_group("door_step")

STEPS = 15
HINGE_QVEL = 0.8
"""rad/s: the door swings from the start, so that the angle series are not constant
(the robot does not reach the door in 0.3 s)."""


class _BatchOfOne:
    """A pure env's compiled reset and step on states with a batch axis of 1."""

    def __init__(self, pure, reset, step):
        self.unwrapped, self._reset, self._step = pure, reset, step
        self.symmetry, self.action_size = pure.symmetry, pure.action_size
        self._mirror = jax.jit(pure.mirror_state)  # eager, it costs ~10 s of op dispatch

    def reset(self, key):
        s = self._reset(key)
        qvel = s.data.qvel.at[self.unwrapped.door.hinge_dadr].set(HINGE_QVEL)
        return jax.tree.map(lambda x: x[None], s.replace(data=s.data.replace(qvel=qvel)))

    def step(self, s, a):
        return jax.tree.map(lambda x: x[None], self._step(jax.tree.map(lambda x: x[0], s), a[0]))

    def mirror_state(self, s):
        return jax.tree.map(lambda x: x[None], self._mirror(jax.tree.map(lambda x: x[0], s)))


@pytest.fixture(scope="module")
def sides(door_env, door_reset, door_step):
    """`view_rollout.SidePair` of the right-door env and a left-door env (``side=left``,
    the same DR, pushes and noise off), each a batch of one over compiled steps."""
    left = E.make("door", randomize=True, push=False, side="left")
    left._noise = False
    return view_rollout.SidePair(_BatchOfOne(door_env, door_reset, door_step),
                                 _BatchOfOne(left, jax.jit(left.reset), jax.jit(left.step)))


RECORDED = pytest.mark.slow
"""The tests of `recorded` (~30 s on 2 cores: the left env's reset and step trace and
load, 2 x 2 x 15 host-loop steps) are `slow` since session 18, to keep the default suite
under CI's 10 minutes; the default suite keeps the door view's scene, twin env and
marks, and the door's mirrored rollouts (tests/test_door.py)."""


def _policy(kind, symmetry, seed):
    ac = make_actor_critic(kind, symmetry, (32, 32), (16,))
    params = jax.jit(ac.init)(jax.random.PRNGKey(seed))["actor"]  # eager: ~3x the time
    return jax.jit(lambda obs: ac.actor_apply(params, obs)[0])


@pytest.fixture(scope="module")
def recorded(sides):
    """``{kind: Recording}``: STEPS steps of a random-parameter policy driving each side
    on its own observation (``twin_policy``), from a right-door reset (DR on) and its
    mirror image, for kind eqic ("equivariant") and ppo ("mlp")."""
    out = {}
    for kind in ("equivariant", "mlp"):
        acts = view_rollout.make_actions(sides.symmetry, sides.action_size,
                                         _policy(kind, sides.symmetry, 1), twin_policy=True)
        s = view_rollout.start(sides, jax.random.PRNGKey(6), twin=True)
        keys = jax.random.split(jax.random.PRNGKey(7), STEPS)
        raw = view_rollout.rollout(sides, s, acts, keys, twin=True, scan=False)
        out[kind] = view_rollout.recording(sides.unwrapped, raw, ("right", "left"))
    return out


@RECORDED
def test_the_left_episode_is_a_left_door_episode(door_env, recorded):
    rec = recorded["equivariant"]
    assert rec.qpos.shape == (STEPS, 2, door_env.mj_model.nq) and rec.names == ("right", "left")
    np.testing.assert_allclose(rec.mocap_quat[:, 0, 0], np.broadcast_to(ds.QUAT_RIGHT, (STEPS, 4)),
                               atol=1e-6)
    np.testing.assert_allclose(rec.mocap_quat[:, 1, 0], np.broadcast_to(ds.QUAT_LEFT, (STEPS, 4)),
                               atol=1e-6)
    y = rec.mocap_pos[0, :, 0, 1]  # the doors' roots at ±0.45 + dy, mirror images
    assert y[0] > 0.2 and y[1] == pytest.approx(-y[0], abs=1e-6)
    assert not rec.done.any(), "an episode ended: the pure step does not reset"


@RECORDED
def test_plot_series_are_both_sides_and_equal_only_for_an_equivariant_policy(
        door_env, recorded):
    gaps = {}
    for kind, rec in recorded.items():
        tr = view.traces(door_env, rec)
        angle, x = tr["hinge angle, rad"], tr["base x, m"]
        assert angle.shape == x.shape == (STEPS, 2)
        np.testing.assert_array_equal(angle, rec.qpos[:, :, door_env.door.hinge_qadr])
        np.testing.assert_array_equal(x, rec.qpos[:, :, 0])
        assert float(np.ptp(angle[:, 0])) > 0.05, kind  # the door swings: not vacuous
        assert float(np.ptp(x[:, 0])) > 1e-3, kind  # the robot moves
        gaps[kind] = (float(np.abs(angle[:, 0] - angle[:, 1]).max()),
                      float(np.abs(x[:, 0] - x[:, 1]).max()), float(rec.mirror_error.max()))
    print("max |right - left| (angle, x) and mirror error:", gaps)
    assert max(gaps["equivariant"]) < 1e-4
    assert gaps["mlp"][1] > 1e-2 and gaps["mlp"][2] > 1e-2  # ppo walks each side its own way


def test_marks_are_the_success_rule(door_env):
    m = view_plot.marks(door_env)
    assert [v for v, _ in m["hinge angle, rad"]] == [pytest.approx(math.pi / 3),
                                                     pytest.approx(math.pi / 2 - 0.1)]
    assert [v for v, _ in m["base x, m"]] == [2.0]
    assert [v for v, _ in m[view_plot.TIME]] == [pytest.approx(150 * door_env.dt)]
    labels = [lab for lines in m.values() for _, lab in lines]
    assert labels == ["1.047 rad: success if also x > 2 m", "1.471 rad: success",
                      "2 m: success if also angle > 1.047 rad",
                      "success needs t > 150 steps"]  # written from the constants
    (a_x, _), (a_alone, _) = m["hinge angle, rad"]
    (x_min, _), = m["base x, m"]
    t = jnp.array([151, 151, 151, 151, 150])  # just past (or at) each threshold
    x = jnp.array([x_min + 0.01, x_min - 0.01, 0.0, 0.0, 3.0])
    angle = jnp.array([a_x + 0.01, a_x + 0.01, a_alone + 0.01, a_alone - 0.01, 1.5])
    np.testing.assert_array_equal(dr.success(t, x, angle), [True, False, True, False, False])


@RECORDED
def test_plot_and_rrd_hold_both_sides(door_env, recorded, tmp_path):
    rec = recorded["mlp"]
    png = tmp_path / "door.png"
    view.write_plot(door_env, rec, str(png))
    assert png.stat().st_size > 10_000
    rrd = tmp_path / "door.rrd"
    args = view.ViewCLI(task="door")
    view.write_rrd(door_env.mj_model, rec, str(rrd), view.twin_shift(door_env, args),
                   progress=False, traces=view.traces(door_env, rec))
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", str(rrd)],
                         capture_output=True, text=True, timeout=120).stdout
    for side in ("right", "left"):
        for entity in ("world/{}/boxes", "world/{}/capsules", "reward/{}",
                       "trace/hinge_angle_rad/{}", "trace/base_x_m/{}"):
            assert f"/{entity.format(side)} " in out, entity.format(side)
    assert "/world/env/" not in out and "/world/twin/" not in out


def test_the_left_scene_is_drawn_beside_the_right(door_env):
    shift = view.twin_shift(door_env, view.ViewCLI(task="door"))
    np.testing.assert_allclose(shift, [0.0, -2.5, 0.0])
    np.testing.assert_allclose(view.twin_shift(door_env, view.ViewCLI(twin_offset=4.0)),
                               [0.0, -4.0, 0.0])
    np.testing.assert_allclose(
        view.twin_shift(door_env, view.ViewCLI(twin_offset=4.0, twin_axis="x")), [4.0, 0, 0])
    # the two scenes (door frames at |y| < 0.75 m around each robot) do not overlap
    assert abs(shift[1]) > 2 * 0.75


def test_view_builds_a_left_door_env_for_the_twin():
    env, names = view.make_envs("door", {"door_dx": [0.45, 0.5]}, view.ViewCLI(task="door"))
    assert isinstance(env, view_rollout.SidePair) and names == ("right", "left")
    assert env.env.unwrapped.config.side == "right"
    assert env.twin.unwrapped.config.side == "left"
    assert env.twin.unwrapped.config.door_dx == (0.45, 0.5)  # the run's overrides carry over
    _, names = view.make_envs("door", {"side": "left"}, view.ViewCLI(task="door"))
    assert names == ("left", "right")
    env, names = view.make_envs("door", {"side": "both"}, view.ViewCLI(task="door"))
    assert not isinstance(env, view_rollout.SidePair) and env.num_envs == 2
    assert names == ("env", "twin")


@pytest.mark.slow  # ~60 s on 2 cores: compiles the two batched door steps (`view.record`)
def test_view_cli_door_records_both_sides_across_a_reset(tmp_path, capsys):
    """The command's program: the twin env is a left-door env, so after the episode
    limit resets both, the left env's new episode has a left door again."""
    png, rrd = tmp_path / "door.png", tmp_path / "door.rrd"
    argv = ["--task", "door", "--steps", "8", "--env", "episode_length=5", "--out", str(rrd),
            "--plot", str(png)]
    assert view.main(argv) == 0
    assert "wrote" in capsys.readouterr().out and png.stat().st_size > 10_000
    pure, rec = view.record(view.ViewCLI(task="door", steps=8, env=("episode_length=5",)))
    assert rec.names == ("right", "left")
    assert rec.done[4].all() and not rec.done[:4].any()
    np.testing.assert_allclose(rec.mocap_quat[:, 0, 0], np.broadcast_to(ds.QUAT_RIGHT, (8, 4)),
                               atol=1e-6)
    np.testing.assert_allclose(rec.mocap_quat[:, 1, 0], np.broadcast_to(ds.QUAT_LEFT, (8, 4)),
                               atol=1e-6)
    assert float(rec.mirror_error[:4].max()) < 1e-4
    y = rec.mocap_pos[:, :, 0, 1]  # a new placement after the reset, each on its side
    assert y[5, 0] != pytest.approx(y[0, 0]) and (y[:, 0] > 0.2).all() and (y[:, 1] < -0.2).all()
