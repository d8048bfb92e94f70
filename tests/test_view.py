"""symmrl.view: the recorded twin is the mirror image, the .rrd file is valid Rerun data."""

import subprocess
import sys

import numpy as np
import pytest

from symmrl import view


@pytest.fixture(scope="module")
def recorded():
    return view.record(view.ViewCLI(task="stand_turn", steps=6, actions="random", seed=3))


def test_twin_is_the_mirror_image(recorded):
    pure, rec = recorded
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


def test_rrd_file_is_valid(recorded, tmp_path):
    pure, rec = recorded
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
