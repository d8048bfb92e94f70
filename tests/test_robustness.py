"""When things go wrong (issue 19): bad input, dead-end and shared run directories,
unreadable checkpoints, kills while files are rewritten, resume overrides.

Tiny probe runs on the CPU; the runs share one `build` (so one compiled program, see
`symmrl.train.run_status`). Every bad input is one case of
`test_bad_input_is_one_line_and_exit_2`.
"""

import csv
import glob
import os
import shutil
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp
import pytest
import yaml
from flax import struct

from symmrl import compile_cache, train
from symmrl import eval as ev
from symmrl.ppo import logging as run_logging
from symmrl.ppo import policy_io
from symmrl.ppo.checkpoint import Checkpointer, CheckpointMismatch
from symmrl.ppo.config import PPOConfig, TrainConfig, to_dict

# its module fixtures (compiled steps, trained runs) are built once, on one xdist worker
pytestmark = pytest.mark.xdist_group("robustness_run")

TINY = PPOConfig(num_envs=4, num_steps=4, num_minibatches=2, num_epochs=1,
                 actor_hidden=(8,), critic_hidden=(8,), learning_rate=1e-3)
FLAGS = ["--task", "probe", "--variant", "ppo", "--num-envs", "4", "--num-steps", "4",
         "--num-minibatches", "2", "--num-epochs", "1", "--actor-hidden", "8",
         "--critic-hidden", "8", "--total-steps", "32", "--no-progress"]


def _cfg(out, name, updates, **kw):
    return TrainConfig(task="probe", variant="ppo", total_steps=updates * TINY.batch_size,
                       seed=5, updates_per_call=2, checkpoint_every=2, keep_checkpoints=2,
                       out=str(out), name=name, progress=False, ppo=TINY, **kw)


@pytest.fixture(scope="module")
def built():
    return train.build(_cfg("runs", "x", 1))


@pytest.fixture(scope="module")
def trained(built, tmp_path_factory):
    """A finished 4-update run: checkpoints 2 and 4, a policy (not to be modified)."""
    return train.run(_cfg(tmp_path_factory.mktemp("trained"), "run", 4), built=built)


def _copy(run_dir, tmp_path, name="run"):
    dest = str(tmp_path / name)
    shutil.copytree(run_dir, dest)
    return dest


def _rows(run_dir):
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        return [{k: v for k, v in r.items() if k not in ("wall_time", "sps")}
                for r in csv.DictReader(f)]


def _leaves_equal(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


# ----------------------------------------------------------------------- bad input

def _yaml(tmp, data, name="preset.yaml"):
    path = tmp / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return str(path)


def _run_dir(tmp, policy=False, **changes):
    """A run directory with config.yaml (and an empty policy/), no checkpoint."""
    d = tmp / "old"
    d.mkdir()
    (d / "config.yaml").write_text(yaml.safe_dump(to_dict(_cfg(tmp, "old", 2, **changes))))
    if policy:
        (d / "policy").mkdir()
    return str(d)


def _edited(tmp, trained):
    d = _copy(trained, tmp)
    cfg = yaml.safe_load(open(os.path.join(d, "config.yaml")))
    cfg["ppo"]["gamma"] = 0.9
    yaml.safe_dump(cfg, open(os.path.join(d, "config.yaml"), "w"))
    return d


CASES = {
    # 6. tracebacks before: wrong YAML, a bad --out, a missing checkpoint
    "yaml syntax": (lambda t, _: ["--config", _yaml(t, "task: probe\nppo: {num_envs: [\n")],
                    "is not valid YAML"),
    "yaml bool for int": (lambda t, _: ["--config", _yaml(t, {"task": "probe",
                                                             "ppo": {"num_envs": True}})],
                          "PPOConfig.num_envs must be int; got True"),
    "yaml float for int": (lambda t, _: ["--config", _yaml(t, {"checkpoint_every": 2.5}),
                                         *FLAGS], "checkpoint_every must be int; got 2.5"),
    "env num_envs": (lambda t, _: ["--config", _yaml(t, {"env": {"num_envs": 8}}), *FLAGS],
                     "num_envs is not a task setting"),
    "out is a file": (lambda t, _: [*FLAGS, "--out", _yaml(t, "x")],
                      "cannot create the run directory"),
    "policy, no checkpoint": (lambda t, _: ["--resume", _run_dir(t, policy=True)],
                              "holds a policy but no checkpoint to continue from"),
    # 7. partial type checks
    "cli bool for int": (lambda t, _: [*FLAGS, "--num-envs", "true"], "--num-envs INT"),
    "history_length 0": (lambda t, _: [*FLAGS, "--env", "history_length=0"],
                         "history_length must be >= 1"),
    "push_interval 0": (lambda t, _: ["--task", "stand_turn", "--num-envs", "4", "--env",
                                      "push_interval=0"], "push_interval must be >= 1"),
    "push_vel nan": (lambda t, _: ["--task", "stand_turn", "--num-envs", "4", "--env",
                                   "push_vel=.nan"], "push_vel must be a finite speed"),
    "unknown flag": (lambda t, _: [*FLAGS, "--nmu-envs", "3"], "perhaps you meant --num-envs"),
    # 8. paths
    "absolute name": (lambda t, _: [*FLAGS, "--out", str(t), "--name", str(t / "abs")],
                      "name must be a relative path under --out without '..'"),
    "dotdot name": (lambda t, _: [*FLAGS, "--out", str(t), "--name", "../x"],
                    "name must be a relative path under --out without '..'"),
    # 9. silent ignores on resume
    "resume with config": (lambda t, _: ["--resume", _run_dir(t), "--config", "probe"],
                           "--config cannot be combined with --resume"),
    "resume changes gamma": (lambda t, _: ["--resume", _run_dir(t), "--gamma", "0.5"],
                             "cannot change ppo.gamma when resuming"),
    "edited config.yaml": (lambda t, r: ["--resume", _edited(t, r())],
                           "config.yaml differs from the settings checkpoint 4 was trained "
                           "with (ppo.gamma: 0.99 there, 0.9 now)"),
    # 2. a run directory in use
    "locked run dir": (lambda t, _: [*FLAGS, "--out", str(t), "--name", "busy"],
                       "is in use by another training process (pid "),
    # eval
    "eval --out outside": (lambda t, r: ["eval", "--run", r(), "--out", "../x.json"],
                           "leaves the run directory"),
    "eval --out no dir": (lambda t, r: ["eval", "--run", r(), "--out", str(t / "no/x.json")],
                          "no directory"),
    "eval --run missing": (lambda t, _: ["eval", "--run", str(t / "nope")],
                           "no such run directory"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_and_exit_2(case, tmp_path, capsys, request):
    argv_of, message = CASES[case]
    argv = argv_of(tmp_path, lambda: request.getfixturevalue("trained"))
    lock = None
    if case == "locked run dir":
        (tmp_path / "busy").mkdir()
        lock = train.RunLock(str(tmp_path / "busy"))  # as a second process would hold it
    try:
        code = ev.main(argv[1:]) if argv[0] == "eval" else train.main(argv)
    finally:
        if lock is not None:
            lock.release()
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert message in lines[0], lines[0]
    if case == "locked run dir":  # the lock is gone with its holder
        train.RunLock(str(tmp_path / "busy")).release()
        assert f"(pid {os.getpid()})" in lines[0]
    if case == "absolute name":
        assert not os.path.exists(tmp_path / "abs")


def test_eval_says_where_it_writes(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    at = lambda out: ev.out_path(ev.EvalCLI(run=str(run), out=out))
    assert at("eval.json") == str(run / "eval.json")
    assert at("sub/../phys.json") == str(run / "phys.json")
    assert at(str(tmp_path / "elsewhere.json")) == str(tmp_path / "elsewhere.json")


def test_numbers_pyyaml_reads_as_strings_and_unchecked_types(tmp_path):
    cfg, _ = train.parse_args(["--config", _yaml(tmp_path, {"task": "probe", "ppo": {
        "learning_rate": "1e-4"}})])
    assert cfg.ppo.learning_rate == 1e-4 and isinstance(cfg.ppo.learning_rate, float)
    assert yaml.safe_load("x: 1e-4")["x"] == "1e-4"  # why: PyYAML reads YAML 1.1
    with pytest.raises(ValueError, match="num_envs must be int; got True"):
        PPOConfig(num_envs=True)
    with pytest.raises(ValueError, match="checkpoint_every must be int; got 2.5"):
        TrainConfig(checkpoint_every=2.5)
    assert PPOConfig(learning_rate=1).learning_rate == 1.0


# ------------------------------------------------------------------ run directories

def test_a_run_that_died_before_its_first_checkpoint_is_no_dead_end(built, tmp_path, capsys,
                                                                     monkeypatch):
    cfg = _cfg(tmp_path, "dead", 2)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # the process dies at its first checkpoint

    monkeypatch.setattr(Checkpointer, "save", killed)
    with pytest.raises(KeyboardInterrupt):
        train.run(cfg, built=built)
    monkeypatch.undo()
    run_dir = str(tmp_path / "dead")
    assert os.path.exists(os.path.join(run_dir, "config.yaml")) and len(_rows(run_dir)) == 2
    assert not os.listdir(os.path.join(run_dir, "checkpoints"))
    capsys.readouterr()
    # the same name again: the new run starts afresh there, and says so
    assert train.run(cfg, built=built) == run_dir
    assert "ended before its first checkpoint; starting the new run afresh" in (
        capsys.readouterr().out)
    assert [r["update"] for r in _rows(run_dir)] == ["1", "2"]
    assert len(glob.glob(os.path.join(run_dir, "tb", "events*"))) == 1
    # --resume of such a directory starts it from update 0
    shutil.rmtree(os.path.join(run_dir, "checkpoints"))
    shutil.rmtree(os.path.join(run_dir, "policy"))
    train.run(cfg, resume=run_dir, built=built)
    assert "no checkpoint yet (the run ended before its first one): starting it again" in (
        capsys.readouterr().out)
    assert [r["update"] for r in _rows(run_dir)] == ["1", "2"]
    # a directory that holds a run is still refused for a new one
    with pytest.raises(train.RunDirError, match="already holds a run .checkpoints up to "
                       "update 2.; --resume"):
        train.run(cfg, built=built)


def _corrupt(step_dir):
    """Truncates every data file of an orbax step (a disk full or a kill mid-copy)."""
    files = [f for f in glob.glob(os.path.join(step_dir, "default", "**", "d", "*"),
                                  recursive=True) if os.path.isfile(f)]
    assert files
    for f in files:
        open(f, "r+b").truncate(0)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # orbax's loop
def test_unreadable_newest_checkpoint_falls_back_to_the_previous(built, trained, tmp_path,
                                                                 capsys):
    run_dir = _copy(trained, tmp_path)
    ckdir = os.path.join(run_dir, "checkpoints")
    _corrupt(os.path.join(ckdir, "4"))
    target = built[1].init_seeds(0, 1)
    with pytest.raises(Exception):  # noqa: B017 - orbax's / tensorstore's read error
        Checkpointer(ckdir).restore(target, 4)
    capsys.readouterr()
    train.run(_cfg(tmp_path, "run", 4), resume=run_dir, built=built)
    out = capsys.readouterr().out
    assert f"warning: checkpoint 4 in {os.path.abspath(ckdir)} cannot be read" in out
    assert "falling back to checkpoint 2" in out
    assert os.listdir(ckdir + "-unreadable") == ["4"]
    # updates 3-4 redone from checkpoint 2: the same as the first time, bit for bit
    _leaves_equal(Checkpointer(ckdir).restore(target, 4),
                  Checkpointer(os.path.join(trained, "checkpoints")).restore(target, 4))
    assert _rows(run_dir) == _rows(trained)


def test_learning_rate_on_resume_is_a_logged_override(built, trained, tmp_path, capsys):
    run_dir = _copy(trained, tmp_path)
    cfg, resume = train.parse_args(["--resume", run_dir, "--learning-rate", "5e-4",
                                    "--total-steps", str(6 * TINY.batch_size)])
    assert cfg.ppo.learning_rate == 5e-4 and resume == run_dir
    capsys.readouterr()
    train.run(cfg, resume=run_dir, built=built)
    out = capsys.readouterr().out
    assert "override: learning rate 0.001 -> 0.0005 from update 4" in out
    assert yaml.safe_load(open(os.path.join(run_dir, "overrides.yaml"))) == [
        {"update": 4, "ppo.learning_rate": [1e-3, 5e-4]}]
    lr = {r["update"]: float(r["opt/learning_rate"]) for r in _rows(run_dir)}
    assert lr["4"] == pytest.approx(1e-3) and lr["5"] == lr["6"] == pytest.approx(5e-4)
    assert Checkpointer(os.path.join(run_dir, "checkpoints")).config(6)["ppo"][
        "learning_rate"] == 5e-4
    # the next resume keeps it, without a new override
    cfg, _ = train.parse_args(["--resume", run_dir])
    train.run(cfg, resume=run_dir, built=built)
    assert "override" not in capsys.readouterr().out


def test_resume_takes_no_compile_cache_dir_from_the_run(tmp_path):
    d = _run_dir(tmp_path, compile_cache=str(tmp_path / "planted"))
    cfg, _ = train.parse_args(["--resume", d])
    assert cfg.compile_cache == compile_cache.DEFAULT
    cfg, _ = train.parse_args(["--resume", d, "--compile-cache", ""])
    assert cfg.compile_cache == ""


# ------------------------------------------------------------ kills during rewrites

def test_metrics_csv_survives_a_kill_during_the_resume_rewrite(tmp_path, monkeypatch):
    path = tmp_path / "metrics.csv"
    path.write_text("update,x\n1,0.5\n2,0.25\n3,0.125\n4,0.0625\n5,0.0")  # 5: cut short
    before = path.read_text()

    writer = csv.writer

    class KilledWriter:
        def __init__(self, f):
            self.w = writer(f)

        def writerow(self, row):
            self.w.writerow(row)

        def writerows(self, rows):
            raise KeyboardInterrupt

    monkeypatch.setattr(run_logging.csv, "writer", KilledWriter)
    with pytest.raises(KeyboardInterrupt):
        run_logging._truncate_csv(str(path), 2)
    monkeypatch.undo()
    assert path.read_text() == before and os.listdir(tmp_path) == ["metrics.csv"]
    run_logging._truncate_csv(str(path), 4)
    assert path.read_text().splitlines() == ["update,x", "1,0.5", "2,0.25", "3,0.125",
                                             "4,0.0625"]


def test_a_kill_while_saving_the_policy_leaves_a_complete_one(built, tmp_path, monkeypatch):
    _, trainer = built
    meta = policy_io.policy_meta(_cfg(tmp_path, "p", 1), trainer)
    old, new = trainer.init_seeds(0, 1), trainer.init_seeds(1, 1)
    directory = str(tmp_path / "policy")
    policy_io.save(directory, trainer, old, meta)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(policy_io.yaml, "safe_dump", killed)
    with pytest.raises(KeyboardInterrupt):
        policy_io.save(directory, trainer, new, meta)
    monkeypatch.undo()
    _leaves_equal(policy_io.load(str(tmp_path)).tree["actor"], old.params["actor"])
    # killed between the two renames of the swap: the old one is found, then put back
    os.replace(directory, directory + ".old")
    _leaves_equal(policy_io.load(str(tmp_path)).tree["actor"], old.params["actor"])
    policy_io.save(directory, trainer, new, meta)
    _leaves_equal(policy_io.load(str(tmp_path)).tree["actor"], new.params["actor"])
    assert sorted(os.listdir(tmp_path)) == ["policy"]


# --------------------------------------------------------------------- checkpoints

@struct.dataclass
class _PQ:
    p: jax.Array
    q: jax.Array


@struct.dataclass
class _QP:  # the same fields, declared in the other order
    q: jax.Array
    p: jax.Array


@struct.dataclass
class _OnlyP:
    p: jax.Array


def test_checkpoints_are_keyed_by_tree_path(tmp_path):
    ck = Checkpointer(str(tmp_path / "ck"))
    ck.save(1, _PQ(p=jnp.ones(3), q=jnp.full(3, 2.0)))
    out = ck.restore(_QP(q=jnp.zeros(3), p=jnp.zeros(3)))
    np.testing.assert_array_equal(out.p, np.ones(3))  # by name, not by position
    np.testing.assert_array_equal(out.q, np.full(3, 2.0))
    with pytest.raises(CheckpointMismatch, match=r"\.q has shape \(3,\) there, \(4,\) here"):
        ck.restore(_PQ(p=jnp.zeros(3), q=jnp.zeros(4)))
    with pytest.raises(CheckpointMismatch, match=r"it has no \['r'\] \(3,\)"):
        ck.restore({"r": jnp.zeros(3)})
    with pytest.raises(CheckpointMismatch, match=r"it has \.q \(3,\), which this train state"):
        ck.restore(_OnlyP(p=jnp.zeros(3)))
    # the earlier format (leaf index keys) still restores, by position, shapes checked
    legacy = ocp.CheckpointManager(str(tmp_path / "old"), options=ocp.CheckpointManagerOptions(
        create=True, enable_async_checkpointing=False))
    legacy.save(1, args=ocp.args.StandardSave({"00000": jnp.ones(3), "00001": jnp.full(3, 2.0)}))
    legacy.wait_until_finished()
    out = Checkpointer(str(tmp_path / "old")).restore(_PQ(p=jnp.zeros(3), q=jnp.zeros(3)))
    np.testing.assert_array_equal(out.q, np.full(3, 2.0))
    with pytest.raises(CheckpointMismatch, match=r"leaf 00001 \(\.q\) has shape \(3,\) there"):
        Checkpointer(str(tmp_path / "old")).restore(_PQ(p=jnp.zeros(3), q=jnp.zeros(2)))


# ---------------------------------------------------------------- console warnings

def test_nan_resets_reach_the_console(tmp_path, capsys):
    log = run_logging.RunLogger(str(tmp_path), 4, 16, 1, progress=False)
    log.log_updates(0, {"episode/return": np.ones(2), "env/nan_resets": np.zeros(2)})
    assert "warning" not in capsys.readouterr().out
    log.log_updates(2, {"episode/return": np.ones(2), "env/nan_resets": np.array([0.0, 0.15])})
    log.close()
    assert ("warning: env/nan_resets 0.15 in updates 3-4: envs were reset after a "
            "non-finite physics state") in capsys.readouterr().out


# ------------------------------------------------------------------------- kill -9

def _train(*args):
    new = [] if "--resume" in args else ["--config", "probe", "--variant", "ppo"]
    return [sys.executable, "-m", "symmrl.train", *new, "--checkpoint-every", "20",
            "--no-progress", "--compile-cache", "", *args]


@pytest.mark.slow
def test_kill_9_then_resume_is_bit_exact_and_the_lock_keeps_a_second_process_out(tmp_path):
    """About 60 s: a real training process, a second one refused while it runs, SIGKILL,
    then --resume: the result is the uninterrupted run's, bit for bit."""
    out = str(tmp_path)
    run_dir = os.path.join(out, "k")
    first = subprocess.Popen(_train("--total-steps", str(5000 * 64 * 24), "--out", out,
                                    "--name", "k"), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while not os.path.isdir(os.path.join(run_dir, "checkpoints", "20")):
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
        second = subprocess.run(_train("--resume", run_dir), capture_output=True, text=True,
                                timeout=240)
        assert first.poll() is None  # still training: the refusal was the lock's
        assert second.returncode == 2, second.stderr
        assert f"is in use by another training process (pid {first.pid})" in second.stderr
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    saved = max(int(n) for n in os.listdir(os.path.join(run_dir, "checkpoints")) if n.isdigit())
    total = (saved + 30) * 64 * 24
    resumed = subprocess.run(_train("--resume", run_dir, "--total-steps", str(total)),
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    whole = subprocess.run(_train("--total-steps", str(total), "--out", out, "--name", "w"),
                           capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr[-2000:]
    cfg, _ = train.parse_args(["--config", "probe", "--variant", "ppo"])
    target = train.build(cfg)[1].init_seeds(0, 1)
    step = saved + 30
    _leaves_equal(Checkpointer(os.path.join(run_dir, "checkpoints")).restore(target, step),
                  Checkpointer(os.path.join(out, "w", "checkpoints")).restore(target, step))
    rows = _rows(run_dir)
    assert [int(r["update"]) for r in rows] == list(range(1, step + 1))  # contiguous
    assert rows == _rows(os.path.join(out, "w"))
