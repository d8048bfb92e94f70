"""symmrl.view: the recorded twin is the mirror image, the .rrd file is valid Rerun data.

`view.record` jits a scan of the batched env (with auto-reset), a program of its own:
~55 s to compile on 2 CPU cores, so its test is `slow`. The default tests draw and write
a recording of the session's compiled pure env (tests/conftest.py) and its mirror twin,
stepped with mirrored actions as `view.record` steps them.
"""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl import view

# shares the session's compiled stand_turn step (conftest `pure_step`) on one xdist worker
pytestmark = pytest.mark.xdist_group("stand_turn_pure")


@pytest.fixture(scope="module")
def recorded():
    return view.record(view.ViewCLI(task="stand_turn", steps=6, actions="random", seed=3))


@pytest.fixture(scope="module")
def pure_recorded(pure, pure_reset, pure_step):
    """``(pure env, Recording)``: 6 steps of 0.5·N(0, 1) actions from a reset, and the
    mirror image of that reset stepped with the mirrored actions (the twin)."""
    sym = pure.symmetry
    s = pure_reset(jax.random.PRNGKey(3))
    m = jax.jit(pure.mirror_state)(s)
    qpos, reward, done, err = [], [], [], []
    for a in 0.5 * jax.random.normal(jax.random.PRNGKey(4), (6, pure.action_size)):
        s, m = pure_step(s, a), pure_step(m, sym.action(a))
        qpos.append(np.stack([s.data.qpos, m.data.qpos]))
        reward.append([float(s.reward), float(m.reward)])
        done.append([float(jnp.maximum(s.terminated, s.truncated)),
                     float(jnp.maximum(m.terminated, m.truncated))])
        err.append(float(jnp.max(jnp.abs(m.obs - sym.obs(s.obs)))))
    rec = view.Recording(np.asarray(qpos), np.asarray(reward), np.asarray(done),
                         np.asarray(err), float(pure.dt))
    return pure, rec


def _check_twin_is_the_mirror_image(pure, rec):
    assert rec.qpos.shape == (6, 2, pure.mj_model.nq)
    n = rec.first_episode()
    assert n >= 2, "episode ended before the check could run"
    assert float(np.max(rec.mirror_error[:n])) < 1e-4  # float32 rounding, see test_stand_turn
    flip = np.array([1.0, -1.0, 1.0])
    for t in range(n):
        pos, _ = view.geom_poses(pure.mj_model, rec.qpos[t, 0])
        tpos, _ = view.geom_poses(pure.mj_model, rec.qpos[t, 1])
        # every drawn geom of the env has a twin geom at its reflected position
        d = np.linalg.norm(pos[:, None, :] - (tpos * flip)[None, :, :], axis=-1)
        assert float(np.max(np.min(d, axis=1))) < 1e-4
    moved = np.abs(rec.qpos[n - 1, 0] - rec.qpos[0, 0]).max()
    assert moved > 1e-3, "the rollout did not move; the check would be vacuous"


@pytest.mark.slow  # ~55 s on 2 cores; test_pure_twin_is_the_mirror_image checks the same
def test_twin_is_the_mirror_image(recorded):  # geometry on the session's compiled env
    _check_twin_is_the_mirror_image(*recorded)


def test_pure_twin_is_the_mirror_image(pure_recorded):
    _check_twin_is_the_mirror_image(*pure_recorded)


def test_rrd_file_is_valid(pure_recorded, tmp_path):
    pure, rec = pure_recorded
    path = tmp_path / "r.rrd"
    view.write_rrd(pure.mj_model, rec, str(path), progress=False)
    ok = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(path)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", str(path)],
                         capture_output=True, text=True, timeout=120).stdout
    for entity in ("world/env/capsules", "world/twin/capsules", "mirror_error", "reward/env"):
        assert entity in out, entity


def test_view_rejects_a_task_without_a_model(capsys):
    assert view.main(["--task", "probe", "--steps", "2"]) == 2
    assert "no MuJoCo model" in capsys.readouterr().err


def test_view_rejects_bad_settings():
    with pytest.raises(ValueError, match="steps must be >= 1"):
        view.ViewCLI(steps=0)
    with pytest.raises(ValueError, match="--twin-policy needs --run"):
        view.ViewCLI(twin_policy=True)
