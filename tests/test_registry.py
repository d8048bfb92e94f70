"""Tests of the task registry and checked config overrides."""

import dataclasses

import pytest

from symmrl import envs
from symmrl.envs import registry, toy
from symmrl.envs.config import ConfigError, replace_checked


def test_names_and_make_toy():
    assert {"probe", "stand_turn", "toy"} <= set(envs.names())
    # tasks not written yet are listed only on request (and make() says so)
    assert not {"door", "dribble", "slope"} & set(envs.names())
    assert {"door", "dribble", "slope"} <= set(envs.names(planned=True))
    env = envs.make("toy", episode_length=7)
    assert isinstance(env, toy.PointMass) and env.episode_length == 7
    venv = envs.make("toy", num_envs=2, randomize=False)
    assert isinstance(venv, envs.VecEnv) and venv.num_envs == 2
    assert venv.unwrapped.randomize is False


def test_unknown_task_lists_names():
    with pytest.raises(KeyError, match=r"unknown task 'stand-turn'; choose one of: probe, "):
        envs.make("stand-turn")


def test_unimplemented_task():
    with pytest.raises(NotImplementedError, match="task 'door' is not implemented yet"):
        envs.make("door")


def test_unknown_override_lists_keys():
    with pytest.raises(ConfigError, match=r"'epsiode_length'.*valid keys: episode_length, dt"):
        envs.make("toy", epsiode_length=3)


def test_wrong_type():
    with pytest.raises(ConfigError, match=r"ToyConfig.episode_length must be int; got 'ten'"):
        envs.make("toy", episode_length="ten")
    with pytest.raises(ConfigError, match="must be float"):
        envs.make("toy", dt=True)


def test_replace_checked_coercions():
    cfg = replace_checked(toy.ToyConfig(), {"dt": 1, "mass_range": [1, 2]})
    assert cfg.dt == 1.0 and isinstance(cfg.dt, float) and cfg.mass_range == (1.0, 2.0)

    @dataclasses.dataclass(frozen=True)
    class Outer:
        inner: toy.ToyConfig = dataclasses.field(default_factory=toy.ToyConfig)
        mode: str | None = None

    out = replace_checked(Outer(), {"inner": {"dt": 0.5}, "mode": "a"})
    assert out.inner.dt == 0.5 and out.inner.episode_length == 50 and out.mode == "a"
    with pytest.raises(ConfigError, match="inner: unknown config key"):
        replace_checked(Outer(), {"inner": {"nope": 1}})


def test_temporary_registry_restores():
    before = envs.names()
    with envs.temporary_registry():
        envs.register("tmp_task", toy.make_env, toy.ToyConfig)
        assert envs.make("tmp_task").episode_length == 50
        with pytest.raises(ValueError, match="already registered"):
            envs.register("toy", toy.make_env, toy.ToyConfig)
    assert envs.names() == before
    with pytest.raises(KeyError):
        registry._spec("tmp_task")
