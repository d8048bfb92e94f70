"""Golden numbers: restructuring must not change them (issue 14, the legged-robot layer).

* float64 stand_turn (slow, ~40 s on 2 cores: x64 is global in JAX, so it runs in its
  own process and compiles its own step): 2 envs in the full wrapper stack, DR, obs
  noise and pushes on, auto-resets, command resampling, 50 steps of fixed
  pseudo-random actions. Every observation, reward, done flag and metric, qpos, qvel,
  the final info and the mirror image of the final state (stepped once) agree with
  ``tests/golden/stand_turn_f64.npz`` to 1e-9 of each array's scale (bit for bit on
  the recording machine; 1.2e-10 apart on another CPU).
* float32 pure stand_turn (default suite; the session's compiled ``pure_step``): the
  same records without DR, plus a `carry_over`, against ``stand_turn_f32_pure.npz``
  (its ``.O0`` twin when compiled unoptimised, as the suite is: `golden_record.path`).
* The probe training runs of ``tests/test_ppo.py`` check their parameters against
  ``probe_train.npz`` there (no extra compile).
* door, slope, dribble in the full wrapper stack (slow, ~30 s each on 2 cores: one
  batched step compile each): 2 envs, DR, obs noise and pushes on, auto-resets every 4
  steps at the latest, 2 stacked frames, 205 steps (past the reward curriculum's first
  update), against ``tests/golden/<task>_vec.npz`` to 1e-4 of each array's scale plus
  1e-5 (bit for bit on the recording machine). Their pure envs' goldens
  are in tests/test_door.py, test_slope.py and test_dribble.py (default suite, on those
  modules' compiled functions).

The files were written by ``tests/golden_record.py`` (stand_turn, probe: before the
layer was built; door, slope, dribble: before the tasks' shared code moved into it);
regenerate them only for a change that is meant to change the numbers
(``SYMMRL_WRITE_GOLDEN=<file>``, `golden_record.compare`).
"""

import os
import subprocess
import sys

import golden_record  # tests/golden_record.py (tests/ is on sys.path under pytest)
import numpy as np
import pytest

# shares the session's compiled stand_turn step (conftest `pure_step`) on one xdist worker
pytestmark = pytest.mark.xdist_group("stand_turn_pure")

HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.mark.slow
def test_stand_turn_float64_trajectory_is_golden(tmp_path):
    out = tmp_path / "trajectory.npz"
    run = subprocess.run([sys.executable, os.path.join(HERE, "golden_record.py"),
                          "trajectory", str(out)], capture_output=True, text=True,
                         timeout=900, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    got = dict(np.load(out))
    np.testing.assert_array_equal(got["obs"], got["critic_obs"][..., :got["obs"].shape[-1]])
    assert got["terminated"].any() and got["truncated"].any()  # both kinds of reset happen
    # bit-identical on the recording machine. On an AVX2-only CPU (session 18) 1.2e-10
    # apart (4.9e-12 relative), and 1.3e-12 compiled unoptimised (the suite's default)
    # there: 1e-9 of each array's largest magnitude leaves room for both.
    golden_record.compare(got, "stand_turn_f64.npz", of_max=1e-9)


def test_stand_turn_float32_pure_is_golden(pure, pure_reset, pure_step):
    # bit-identical on the recording machine. On an AVX2-only CPU (session 17) XLA's
    # rounding differs: after 50 steps every array is within 7.4e-6 of its largest
    # magnitude (qacc_warmstart 7.2e-3 of 980, qvel 6.1e-5 of 10.3), while elementwise
    # relative errors of small entries reach 2e-3; so the bound is 3e-5 of each array's
    # scale (qacc_warmstart: `golden_record.WARMSTART_OF_MAX`, as on an AVX-512 CPU it is
    # 3.9e-5 of it off). A change of the physics or the task moves them by far more.
    golden_record.compare(golden_record.pure(pure, pure_reset, pure_step),
                          "stand_turn_f32_pure.npz", of_max=3e-5)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["door", "slope", "dribble"])
def test_task_in_the_wrapper_stack_is_golden(task):
    # bit-identical on the recording machine. On an AVX2-only CPU (session 18), after 205
    # steps, door, slope and dribble are 2.8e-6, 6.2e-5 and 4.3e-7 apart (optimised; of a
    # small array, slope's feet_slip reward, 7.4e-7 of 3.2e-3): 1e-4 of each array's
    # largest magnitude plus 1e-5 (the pure float32 golden allows 3e-5 after 50 steps).
    # Compiled unoptimised, slope's observations grow 3e-4 apart (0.475 against 0.4751),
    # so it has an .O0 twin.
    golden_record.compare(golden_record.vec(task), f"{task}_vec.npz", of_max=1e-4, atol=1e-5)
