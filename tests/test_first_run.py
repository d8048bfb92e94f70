"""The first run on a CPU: device-aware defaults, compile message, time-bounded host calls,
signals and exit codes, eval's defaults and NaN reasons, --help."""

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import jax
import numpy as np
import pytest

from symmrl import eval as ev
from symmrl import train
from symmrl._threads import in_thread
from symmrl.ppo import logging as rlog
from symmrl.ppo.config import PPOConfig, TrainConfig

TINY = ["--num-envs", "8", "--num-steps", "4", "--num-minibatches", "2", "--num-epochs", "1",
        "--actor-hidden", "8", "--critic-hidden", "8", "--no-progress"]
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _flat(text):
    return " ".join(text.replace("│", " ").split())


# ------------------------------------------------------------------ train: defaults, --help


def test_cpu_defaults_are_a_small_first_run():
    assert jax.default_backend() == "cpu"
    cfg, _, note = train._parse(["--task", "stand_turn", "--variant", "eqic"])
    assert cfg.ppo.num_envs == 64 and cfg.num_updates == 100 and cfg.checkpoint_every == 50
    assert cfg.total_steps == 100 * 64 * 24
    # the full run it names is the task's preset (configs/stand_turn.yaml), not the reference
    assert "64 envs" in note and "--config stand_turn" in note and "300,000,000" in note
    assert cfg.ppo.init_std == 0.5
    # every task names its own preset (the note once said --config stand_turn for all)
    cfg, _, note = train._parse(["--task", "dribble", "--variant", "eqic"])
    assert "full run 3000" in note and "--config dribble on a GPU" in note, note
    assert "stand_turn" not in note
    # a flag keeps its say; the run length follows the given batch
    cfg, _, note = train._parse(["--task", "probe", "--num-envs", "8"])
    assert cfg.ppo.num_envs == 8 and cfg.total_steps == 100 * 8 * 24 and "envs" not in note
    cfg, _, note = train._parse(["--task", "probe", "--total-steps", "3072"])
    assert cfg.total_steps == 3072 and "--total-steps" not in note
    # a preset is an explicit choice: the full reference run, and no note
    cfg, _, note = train._parse(["--config", "stand_turn_reference"])
    assert cfg.ppo.num_envs == 8192 and cfg.total_steps == 5898240000 and note is None


def test_gpu_defaults_are_the_tasks_preset(monkeypatch):
    monkeypatch.setattr(train, "_platform", lambda: "gpu")
    cfg, _, note = train._parse(["--task", "stand_turn", "--variant", "eqic"])
    assert cfg.total_steps == 300_000_000 and cfg.checkpoint_every == 100
    assert cfg.ppo.num_envs == 8192 and cfg.ppo.init_std == 0.5 and cfg.variant == "eqic"
    assert "--config stand_turn" in note
    # a flag still wins over the preset, and --config another preset replaces it
    cfg, _, _ = train._parse(["--task", "stand_turn", "--total-steps", "1000000"])
    assert cfg.total_steps == 1_000_000 and cfg.ppo.init_std == 0.5
    cfg, _, note = train._parse(["--config", "stand_turn_reference"])
    assert cfg.ppo.init_std == 1.0 and note is None
    # door and slope take stand_turn's recipe; their _reference presets are the reference's
    for task, ref_steps in (("door", 3_932_160_000), ("slope", 5_898_240_000)):
        cfg, _, _ = train._parse(["--task", task, "--variant", "eqic"])
        assert cfg.total_steps == 300_000_000 and cfg.ppo.init_std == 0.5
        assert cfg.ppo.std_param == "log" and cfg.ppo.dual_clip == 3.0
        cfg, _, _ = train._parse(["--config", f"{task}_reference"])
        assert cfg.task == task and cfg.total_steps == ref_steps and cfg.ppo.init_std == 1.0
        assert cfg.ppo.std_param == "raw" and cfg.ppo.weight_init == "torch"
        assert not cfg.ppo.normalize_obs and cfg.ppo.dual_clip is None
        assert cfg.ppo.aug_mode == "reference"


def test_config_finds_a_preset_by_name_and_lists_them(capsys):
    cfg, _ = train.parse_args(["--config", "probe", "--variant", "ppo"])
    assert cfg.task == "probe" and cfg.ppo.num_envs == 64 and cfg.ppo.actor_hidden == (32, 32)
    assert train.main(["--config", "nope"]) == 2
    err = capsys.readouterr().err
    assert err == ("error: --config nope: no such file, and no preset of that name; presets: "
                   f"{', '.join(train._presets())}\n")
    assert {"probe", "stand_turn", "stand_turn_reference"} <= set(train._presets())


def test_help_lists_only_tasks_that_exist_and_the_exit_codes(capsys):
    assert train.main(["--help"]) == 0
    out = _flat(capsys.readouterr().out)
    from symmrl.envs import names

    assert f"tasks: {', '.join(names())}." in out and "stand_turn" in names()
    for planned in set(names(planned=True)) - set(names()):
        assert planned not in out
    assert "3 stopped early by SIGTERM, Ctrl-C or --time-limit" in out
    assert "--num-envs INT Parallel environments per seed. (default: 64)" in out


def test_bad_task_or_preset_is_one_line_and_exit_2(capsys, tmp_path, monkeypatch):
    from symmrl.envs import registry

    # a planned task (registered as None, as door and slope were before they were written)
    monkeypatch.setitem(registry._REGISTRY, "walk_on_hands", None)
    tasks = ", ".join(registry.names())
    assert "walk_on_hands" not in tasks and "stand_turn" in tasks
    preset = tmp_path / "hands.yaml"
    preset.write_text("task: walk_on_hands\n")
    presets = ", ".join(train._presets())
    assert "stand_turn" in presets
    for argv, message in [
        (["--task", "walk_on_hands"],
         f"error: task 'walk_on_hands' is not implemented yet; choose one of: {tasks}"),
        (["--task", "stand-turn"], f"error: unknown task 'stand-turn'; choose one of: {tasks}"),
        (["--config", str(preset)],
         f"error: task 'walk_on_hands' is not implemented yet; choose one of: {tasks}"),
        (["--config", "nope.yaml"], "error: --config nope.yaml: no such file, and no preset "
                                    f"of that name; presets: {presets}"),
    ]:
        assert train.main(argv) == 2, argv
        assert capsys.readouterr().err == message + "\n"


# ------------------------------------------------------------------ train: host calls


def _cfg(**kw):
    ppo = PPOConfig(num_envs=8, num_steps=4, num_minibatches=2, num_epochs=1,
                    actor_hidden=(8,), critic_hidden=(8,))
    return TrainConfig(task="probe", ppo=ppo, progress=False, **kw)


def test_updates_per_call_follow_the_wall_clock_target():
    cfg = _cfg(total_steps=32 * 100, updates_per_call=10, checkpoint_every=0)
    assert train.updates_this_call(0, cfg, None, None) == 1  # nothing measured yet
    assert train.updates_this_call(1, cfg, 0.01, None) == 10  # fast: the maximum
    assert train.updates_this_call(1, cfg, train.CALL_SECONDS / 3, None) == 3
    assert train.updates_this_call(1, cfg, 10 * train.CALL_SECONDS, None) == 1  # at least 1
    assert train.updates_this_call(1, cfg, 0.01, 0.035) == 3  # the time limit's rest
    assert train.updates_this_call(95, cfg, 0.01, None) == 5  # the run's rest
    cfg = _cfg(total_steps=32 * 100, updates_per_call=10, checkpoint_every=4)
    assert train.updates_this_call(2, cfg, 0.01, None) == 2  # up to the checkpoint


@pytest.mark.slow
def test_chunking_does_not_change_the_updates():
    """One program for any number of updates per call: 1 + 3 updates give the same state
    as 4 (so resume and adaptive call sizes stay bit-exact). About 17 s (two compiles)."""
    from symmrl.ppo import parallel

    cfg = _cfg(total_steps=32 * 4)
    _, trainer = train.build(cfg)
    mesh = parallel.make_mesh(1)
    state = trainer.init_seeds(0, 1)
    loop = parallel.sharded_loop(trainer, 4, mesh, state)
    a, ma = loop(jax.tree.map(np.copy, state), np.int32(4))
    b, mb1 = loop(jax.tree.map(np.copy, state), np.int32(1))
    b, mb2 = loop(b, np.int32(3))
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert int(a.update) == 4
    loss = np.asarray(ma["loss/value"])
    assert loss.shape == (4,) and np.isfinite(loss).all()
    np.testing.assert_array_equal(np.asarray(mb1["loss/value"])[1:], np.nan)  # unused rows
    np.testing.assert_array_equal(np.asarray(mb2["loss/value"])[:3], loss[1:])


def test_logged_rate_leaves_the_compile_out(tmp_path):
    t = [0.0]
    log = rlog.RunLogger(str(tmp_path), total_updates=4, steps_per_update=1000, seeds=1,
                         progress=False, clock=lambda: t[0])
    t[0] = 40.0  # compiling
    log.restart_clock()
    t[0] = 42.0
    log.log_updates(0, {"episode/return": np.array([1.0, 2.0])})
    log.close()
    row = (tmp_path / "metrics.csv").read_text().splitlines()[1].split(",")
    assert float(row[4]) == pytest.approx(1000.0)  # 2 updates x 1000 steps / 2 s, not / 42 s


def test_signal_handlers_run_during_a_long_call_and_a_second_exits_at_once(monkeypatch):
    """The first SIGINT is seen while the worker thread still runs (it is not held back
    until the call returns); the second one exits with 130, without waiting."""
    exits = []
    monkeypatch.setattr(os, "_exit", lambda code: exits.append(code))
    stop = train._StopFlag(0.0, "RUN")
    try:
        def work():
            time.sleep(1.0)
            return stop.signal

        threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()
        t0 = time.monotonic()
        during = in_thread(work)
        assert during == "SIGINT" and time.monotonic() - t0 < 5
        assert stop.reason() == "SIGINT" and exits == []
        stop.saved = 7
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert exits == [130]
    finally:
        stop.restore()


@pytest.mark.slow
def test_sigterm_then_second_sigint_in_a_real_process(tmp_path):
    """About 30 s: SIGTERM during training stops after the host call with exit 3 and a
    saved policy; two SIGINTs while compiling exit at once with 130."""
    env = {**os.environ, "PYTHONPATH": os.path.join(REPO, "src")}
    cmd = [sys.executable, "-m", "symmrl.train", "--config", "probe", "--out", str(tmp_path),
           "--compile-cache", "", "--total-steps", "10_000_000", *TINY]

    def start(name):
        return subprocess.Popen([*cmd, "--name", name], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)

    p = start("term")
    for line in p.stdout:
        if line.startswith("update "):
            break
    t0 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 3, err
    assert time.monotonic() - t0 < train.CALL_SECONDS + 20
    assert "stopped early (SIGTERM)" in out
    assert os.path.exists(tmp_path / "term" / "policy" / "policy.yaml")

    p = start("int")
    for line in p.stdout:
        if line.startswith("compiling"):
            break
    p.send_signal(signal.SIGINT)
    time.sleep(0.5)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130 and time.monotonic() - t0 < 5
    assert "SIGINT again: exiting now without saving (exit code 130)" in err


# ------------------------------------------------------------------ eval


def test_eval_defaults_follow_the_device():
    args = ev.EvalCLI(run="r")
    cpu, note = ev.protocol_size(args, "cpu")
    assert cpu == {"num_envs": 64, "episodes": 1, "discard": 0}
    assert "the CPU defaults" in note and "--num-envs 2000 --episodes 10 --discard 1" in note
    gpu, note = ev.protocol_size(args, "gpu")
    assert gpu == {"num_envs": 2000, "episodes": 10, "discard": 1} and note == ""
    given, note = ev.protocol_size(dataclasses.replace(args, num_envs=4), "gpu")
    assert given["num_envs"] == 4 and "the paper's is 2000 x 10" in note
    with pytest.raises(ValueError, match="num_envs must be >= 1, got 0"):
        ev.EvalCLI(run="r", num_envs=0)


def test_eval_nan_has_a_reason_and_json_is_strict():
    nan = math.nan
    summary = {"left": {"heading_error": {"mean": nan, "std": nan, "n": 0},
                        "cot": {"mean": 2.0, "std": 0.0, "n": 1}},
               "rsi": {"heading_error": {"mean": nan, "std": nan, "n": 0}}}
    notes = ev.nan_notes(summary, {"heading_error": "NaN: no episode lasted past settle_s"})
    assert notes == {"left/heading_error": "NaN: no episode lasted past settle_s",
                     "rsi/heading_error": "NaN: no episode lasted past settle_s"}
    res = {"task": "stand_turn", "variant": "eqic", "seeds": 1, "summary": summary,
           "notes": notes}
    table = ev.format_table(res)
    assert "left/heading_error: NaN: no episode lasted past settle_s" in table
    text = json.dumps(ev.to_json(res), allow_nan=False)
    assert "NaN" not in text.replace("NaN:", "")
    assert json.loads(text)["summary"]["left"]["heading_error"]["mean"] is None
