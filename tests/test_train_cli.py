"""The train and eval commands: --help, error messages, smoke runs (probe; stand_turn slow)."""

import csv
import glob
import json
import os
import sys
import types

import jax
import numpy as np
import pytest
import yaml

from symmrl import eval as ev
from symmrl import train, view

# The programs of tests/test_export.py's runs (same sizes, configs/probe.yaml): with the
# session's compile cache (tests/conftest.py) the smoke and time-limit runs load them.
TINY = ["--num-envs", "8", "--num-steps", "4", "--num-minibatches", "2", "--num-epochs", "1",
        "--actor-hidden", "8", "6", "--critic-hidden", "8", "--no-progress",
        "--updates-per-call", "2"]


def _flat(text):
    """Error text without tyro's box drawing and line wrapping."""
    return " ".join(text.replace("│", " ").split())


def test_help_lists_tasks_variants_and_options(capsys):
    assert train.main(["--help"]) == 0
    out = capsys.readouterr().out
    for word in ("probe", "stand_turn", "ppo", "aug", "eqic", "mirror", "--mirror-loss-coef",
                 "--num-envs", "--total-steps",
                 "--seeds", "--resume", "--config", "--learning-rate", "--max-grad-global-norm",
                 "--env"):
        assert word in out, word
    # the task's --env keys, with their docs (the default task: stand_turn)
    flat = _flat(out)
    for words in ("task settings of stand_turn", "physics (str, default reference)",
                  "reward_scales.upright (float, default 1.0)", "dr.friction",
                  "push_interval (int, default 250): steps between pushes"):
        assert words in flat, words
    assert train.main(["--task", "probe", "--help"]) == 0
    assert "reward_width (float, default 0.5): reward length scale" in _flat(
        capsys.readouterr().out)


def test_reward_scales_are_config_overrides(tmp_path):
    from symmrl.envs import make_config

    p = tmp_path / "preset.yaml"
    p.write_text(yaml.safe_dump({"task": "stand_turn",
                                 "env": {"reward_scales": {"collision": -1.0}}}))
    cfg, _ = train.parse_args(["--config", str(p), "--env", "reward_scales.upright=2",
                               "physics=fast"])
    assert cfg.env_overrides == {"physics": "fast",
                                 "reward_scales": {"collision": -1.0, "upright": 2}}
    st = make_config("stand_turn", **cfg.env_overrides)
    assert st.reward_scales.upright == 2.0 and st.reward_scales.collision == -1.0
    assert st.reward_scales.feet_slip == -0.4 and st.physics == "fast"
    with pytest.raises(ValueError, match="unknown config key.*'uprite'.*valid keys: feet_slip"):
        make_config("stand_turn", **train.cli.parse_overrides(["reward_scales.uprite=1"]))


def test_eval_help_lists_the_task_protocol_settings(tmp_path, capsys):
    (tmp_path / "policy").mkdir()
    (tmp_path / "policy" / "policy.yaml").write_text(yaml.safe_dump({"task": "stand_turn"}))
    assert ev.main(["--run", str(tmp_path), "--help"]) == 0
    out = capsys.readouterr().out
    assert "--settle-s" in out and "--mirrored-start" in out and "--num-envs" in out
    assert ev.main(["--help"]) == 0
    assert "--settle-s" not in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--task", "stand-turn"], "unknown task 'stand-turn'; choose one of:"),
    (["--task", "probe", "--num-envs", "-3"], "num_envs must be a positive integer"),
    (["--task", "probe", "--num-envs", "5", "--num-steps", "3", "--num-minibatches", "4"],
     "not divisible by num_minibatches"),
    (["--task", "probe", "--gamma", "1.5"], "gamma must lie in [0, 1]"),
    (["--task", "probe", "--dual-clip", "0.5"], "dual_clip must be > 1 or null (off)"),
    (["--task", "probe", "--aug-weight-max", "0"], "aug_weight_max must be > 0 or null (off)"),
    (["--config", "nope.yaml"], "no such file"),
])
def test_bad_values_are_clear_errors(argv, message, capsys):
    assert train.main(argv) == 2
    assert message in _flat(capsys.readouterr().err)


def test_unknown_variant_names_choices(capsys):
    assert train.main(["--variant", "eqi"]) == 2
    err = _flat(capsys.readouterr().err)
    assert "ppo" in err and "eqic" in err
    assert train.main(["--variant", "bogus"]) == 2
    err = _flat(capsys.readouterr().err)
    assert "bogus" in err and all(v in err for v in ("ppo", "aug", "eqic", "mirror")), err


def test_unknown_yaml_key(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump({"task": "probe", "ppo": {"learning_rat": 1e-3}}))
    assert train.main(["--config", str(p)]) == 2
    err = _flat(capsys.readouterr().err)
    assert "learning_rat" in err and "learning_rate" in err


def test_unknown_env_override(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump({"task": "probe", "env": {"episode_lenght": 5}}))
    assert train.main(["--config", str(p), *TINY]) == 2
    assert "episode_lenght" in _flat(capsys.readouterr().err)


def test_env_overrides_on_the_command_line(tmp_path, capsys):
    p = tmp_path / "preset.yaml"
    p.write_text(yaml.safe_dump({"task": "probe", "env": {"episode_length": 5}}))
    cfg, _ = train.parse_args(["--config", str(p), "--env", "dt=0.05", "episode_length=7"])
    assert cfg.env_overrides == {"episode_length": 7, "dt": 0.05}
    with pytest.raises(ValueError, match="an override must be KEY=VALUE, got 'dt'"):
        train.parse_args(["--task", "probe", "--env", "dt"])
    assert train.main(["--task", "probe", *TINY, "--env", "episode_lenght=5"]) == 2
    err = _flat(capsys.readouterr().err)
    assert "episode_lenght" in err and "valid keys: episode_length" in err
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump(train.to_dict(cfg)))
    with pytest.raises(ValueError, match="cannot change env when resuming"):
        train.parse_args(["--resume", str(run), "--env", "dt=0.1"])


def test_presets_parse():
    for path in sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "configs",
                                              "*.yaml"))):
        cfg = train.load_yaml_config(path)
        assert cfg.ppo.batch_size % cfg.ppo.num_minibatches == 0


def test_a_preset_extends_another(tmp_path, capsys):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(
        {"task": "probe", "seed": 3, "ppo": {"num_envs": 16, "learning_rate": 0.01},
         "env": {"episode_length": 9, "dt": 0.05}}))
    (tmp_path / "child.yaml").write_text(yaml.safe_dump(
        {"extends": "base", "seed": 4, "ppo": {"learning_rate": 0.02},
         "env": {"episode_length": 11}}))
    cfg = train.load_yaml_config(str(tmp_path / "child.yaml"))
    # the child's keys on top, nested sections merged key by key
    assert (cfg.task, cfg.seed, cfg.ppo.num_envs, cfg.ppo.learning_rate) == ("probe", 4, 16, 0.02)
    assert cfg.env_overrides == {"episode_length": 11, "dt": 0.05}
    # a shipped preset by name: door_reference is door with the reference's PPO settings
    door, ref = (train.load_yaml_config(train.assets.preset(n)) for n in ("door", "door_reference"))
    assert ref.ppo.actor_hidden == door.ppo.actor_hidden and ref.env_overrides == door.env_overrides
    assert (ref.ppo.std_param, ref.ppo.init_std, door.ppo.init_std) == ("raw", 1.0, 0.5)
    (tmp_path / "a.yaml").write_text("extends: b.yaml\nseed: 1\n")
    (tmp_path / "b.yaml").write_text("extends: a\nseed: 2\n")
    with pytest.raises(ValueError, match="extends makes a cycle: a.yaml -> b.yaml -> a.yaml"):
        train.load_yaml_config(str(tmp_path / "a.yaml"))
    (tmp_path / "orphan.yaml").write_text("extends: nosuch\n")
    with pytest.raises(ValueError, match="extends 'nosuch': no such file.*presets: door"):
        train.load_yaml_config(str(tmp_path / "orphan.yaml"))
    (tmp_path / "bad.yaml").write_text("extends: [a, b]\n")
    assert train.main(["--config", str(tmp_path / "bad.yaml"), *TINY]) == 2
    assert "extends must be a preset name or a YAML file" in _flat(capsys.readouterr().err)


def test_probe_cli_smoke_and_eval(tmp_path, capsys):
    cfg_path = os.path.join(os.path.dirname(__file__), "..", "configs", "probe.yaml")
    argv = ["--config", cfg_path, "--variant", "eqic", "--total-steps", "128", "--seeds", "2",
            "--out", str(tmp_path), "--name", "run", *TINY]
    assert train.main(argv) == 0
    run = tmp_path / "run"
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["task"] == "probe" and cfg["ppo"]["num_envs"] == 8 and cfg["seeds"] == 2
    rows = (run / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4 * 2  # header + 4 updates x 2 seeds
    assert os.path.exists(run / "policy" / "policy.yaml")
    assert glob.glob(str(run / "tb" / "events*"))
    capsys.readouterr()
    # two conditions, compiled side by side first (the GPU default) or each when it first
    # runs: the same numbers
    import dataclasses

    from symmrl import envs, evaluation

    two = dataclasses.replace(envs.protocol("probe"), conditions=lambda s, run: {
        "a": {}, "b": {"episode_length": 30}})
    got = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(envs, "protocol", lambda task: two)
        for flag in ("1", "0"):
            mp.setenv(evaluation.PRECOMPILE_EVAL_ENV, flag)
            assert ev.main(["--run", str(run), "--num-envs", "4", "--episodes", "1"]) == 0
            cap = capsys.readouterr()
            assert "return" in cap.out
            assert "the first compiles" in cap.err and "b seed 1:" in cap.err  # progress
            assert ("2 conditions compiled side by side" in cap.err) == (flag == "1"), cap.err
            text = (run / "eval.json").read_text()
            assert "NaN" not in text  # strict JSON: null where a metric cannot be computed
            res = json.loads(text)
            assert res["summary"]["a"]["return"]["n"] == 2 and res["notes"] == {}
            got[flag] = res["per_seed"]
    assert set(got["1"]) == {"a", "b"} and got["1"] == got["0"]
    assert got["1"]["a"] != got["1"]["b"]
    # the saved policy acts as a plain function of the observation (Brax's inference_fn)
    from symmrl.envs import make
    from symmrl.ppo.policy_io import load

    policy, env = load(str(run)), make("probe", num_envs=2)
    obs = env.reset(jax.random.PRNGKey(0)).obs
    act = policy.inference_fn(env.symmetry, seed=1)(obs)
    np.testing.assert_array_equal(act, policy.apply_fn(env.symmetry)(policy.seed_params(1),
                                                                     obs)[0])
    assert act.shape == (2, env.action_size)
    # physics/task overrides at evaluation: a bad key names the valid ones
    assert ev.main(["--run", str(run), "--num-envs", "4", "--env", "bogus=1"]) == 2
    assert "bogus" in _flat(capsys.readouterr().err)
    # resuming with a changed hyperparameter is refused (--learning-rate is an override)
    assert train.main(["--resume", str(run), "--gamma", "0.5"]) == 2
    assert "cannot change ppo.gamma" in _flat(capsys.readouterr().err)


@pytest.mark.slow
def test_stand_turn_cli_smoke(tmp_path):
    argv = ["--task", "stand_turn", "--variant", "eqic", "--total-steps", "192",
            "--out", str(tmp_path), "--name", "st", "--actor-hidden", "16", "--critic-hidden",
            "16", "--num-envs", "8", "--num-steps", "8", "--num-minibatches", "2",
            "--num-epochs", "1", "--no-progress", "--updates-per-call", "3"]
    assert train.main(argv) == 0
    run = tmp_path / "st"
    assert os.path.exists(run / "policy" / "policy.yaml")
    # the shared curricula are logged: the reward curriculum's factor and command ranges
    cols = next(csv.reader(open(run / "metrics.csv")))
    assert {"curriculum/cl", "curriculum/cmd_range_1"} <= set(cols), cols
    assert ev.main(["--run", str(run), "--num-envs", "4", "--episodes", "1",
                    "--settle-s", "0", "--env", "armature=0.005"]) == 0
    res = json.loads((run / "eval.json").read_text())
    assert set(res["summary"]) == {"left", "right", "rsi"}
    assert res["env"]["armature"] == 0.005
    rrd = tmp_path / "st.rrd"
    assert view.main(["--run", str(run), "--steps", "3", "--out", str(rrd)]) == 0
    assert rrd.stat().st_size > 0
    # closed loop: the twin acts with the (equivariant) policy on its own observation
    _, rec = view.record(view.ViewCLI(run=str(run), steps=5, twin_policy=True))
    n = rec.first_episode()
    assert n >= 2 and float(np.max(rec.mirror_error[:n])) < 1e-4


def test_time_limit_stops_with_checkpoint_and_policy_then_resumes(tmp_path, capsys):
    cfg_path = os.path.join(os.path.dirname(__file__), "..", "configs", "probe.yaml")
    argv = ["--config", cfg_path, "--variant", "ppo", "--total-steps", "256", "--out",
            str(tmp_path), "--name", "run", "--time-limit", "1e-6", *TINY]
    # stops after the first host call (1 of 8 updates: the first call does one), exit 3
    assert train.main(argv) == train.EXIT_STOPPED == 3
    run = tmp_path / "run"
    out = capsys.readouterr().out
    assert "stopped early (time limit) at update 1/8" in out and "(exit code 3)" in out
    # the session's compile cache is on (tests/conftest.py)
    assert "compiling (≈10 s; cached next time) ...\ncompiled in " in out
    assert os.path.exists(run / "policy" / "policy.yaml")
    assert len((run / "metrics.csv").read_text().strip().splitlines()) == 1 + 1
    assert sorted(os.listdir(run / "checkpoints")) == ["1"]
    assert train.main(["--resume", str(run), "--time-limit", "0"]) == 0
    assert len((run / "metrics.csv").read_text().strip().splitlines()) == 1 + 8


def test_time_limit_must_be_non_negative(capsys):
    assert train.main(["--task", "probe", "--time-limit", "-1"]) == 2
    assert "time_limit must be >= 0" in capsys.readouterr().err


def test_diverged_parameters_stop_the_run_without_saving_them(tmp_path, capsys):
    """Parameters poisoned with NaN from update 3 on: the run stops after the host call of
    updates 2-3 (the first call does 1), names the seed, writes no policy, and the command
    exits with 1."""
    import jax
    import jax.numpy as jnp

    cfg_path = os.path.join(os.path.dirname(__file__), "..", "configs", "probe.yaml")
    cfg, _ = train.parse_args(["--config", cfg_path, "--variant", "aug", "--total-steps",
                               "256", "--out", str(tmp_path), "--name", "run", *TINY])
    env, trainer = train.build(cfg)
    update = trainer.update

    def poisoned(state, key):
        new, m = update(state, key)
        nan = jnp.where(new.update >= 3, jnp.nan, 1.0)
        return new.replace(params=jax.tree.map(lambda x: x * nan, new.params)), m

    trainer.update = poisoned
    with pytest.raises(train.TrainingDiverged, match=r"seed\(s\) \[13\] became non-finite "
                       r"during updates 2-3"):
        train.run(cfg, built=(env, trainer))
    run = tmp_path / "run"
    assert not os.path.exists(run / "policy")
    assert len((run / "metrics.csv").read_text().strip().splitlines()) == 1 + 3
    np.testing.assert_array_equal(train.finite_seeds({"w": jnp.array([[1.0], [np.inf]])}, 2),
                                  [True, False])


def test_diverged_run_exits_with_1(monkeypatch, capsys):
    def boom(*a, **k):
        raise train.TrainingDiverged("the parameters of seed(s) [13] became non-finite")
    monkeypatch.setattr(train, "run_status", boom)
    assert train.main(["--task", "probe", *TINY]) == 1
    assert "error: the parameters of seed(s) [13] became non-finite" in capsys.readouterr().err


def test_wandb_project_syncs_tensorboard_and_resumes_the_same_wandb_run(tmp_path, monkeypatch,
                                                                         capsys):
    """--wandb-project: wandb.init(sync_tensorboard=True) before the TensorBoard writer
    exists, the run's config, its name, an id kept in the run dir for --resume, finish at
    the end. A stand-in module records the calls (CI installs no wandb; the real one was
    checked by hand with WANDB_MODE=offline, docs/interfaces.md)."""
    import tensorboardX

    events = []

    class FakeRun:
        def finish(self):
            events.append("finish")

    fake = types.ModuleType("wandb")
    fake.util = types.SimpleNamespace(generate_id=lambda: f"id{len(events)}")
    fake.init = lambda **kw: events.append(("init", kw)) or FakeRun()
    monkeypatch.setitem(sys.modules, "wandb", fake)
    writer = tensorboardX.SummaryWriter

    def recording_writer(*a, **k):
        events.append("writer")
        return writer(*a, **k)

    monkeypatch.setattr(tensorboardX, "SummaryWriter", recording_writer)
    cfg_path = os.path.join(os.path.dirname(__file__), "..", "configs", "probe.yaml")
    argv = ["--config", cfg_path, "--variant", "ppo", "--total-steps", "256", "--out",
            str(tmp_path), "--name", "run", "--time-limit", "1e-6", "--wandb-project", "proj",
            *TINY]
    assert train.main(argv) == train.EXIT_STOPPED
    assert train.main(["--resume", str(tmp_path / "run"), "--time-limit", "0"]) == 0
    assert [e if isinstance(e, str) else e[0] for e in events] == [
        "init", "writer", "finish", "init", "writer", "finish"]
    first, again = events[0][1], events[3][1]
    assert first["project"] == again["project"] == "proj" and first["name"] == "run"
    assert first["sync_tensorboard"] and first["resume"] == "allow"
    assert first["id"] == again["id"] == "id0"  # the resumed run continues the W&B run
    assert (tmp_path / "run" / "wandb_id").read_text().strip() == "id0"
    assert first["config"]["task"] == "probe" and first["config"]["wandb_project"] == "proj"


def test_wandb_project_without_wandb_names_the_extra(tmp_path, monkeypatch):
    from symmrl.ppo import wandb_sync

    monkeypatch.setitem(sys.modules, "wandb", None)  # import wandb raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'symmrl\[wandb\]'"):
        wandb_sync.start("proj", str(tmp_path), {})
