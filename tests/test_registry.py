"""Tests of the task registry and checked config overrides."""

import dataclasses

import pytest

from symmrl import envs
from symmrl.config import ConfigError, merge_overrides, replace_checked
from symmrl.envs import probe, registry


def test_names_and_make_probe():
    assert {"door", "dribble", "probe", "slope", "stand_turn"} <= set(envs.names())
    env = envs.make("probe", episode_length=7)
    assert isinstance(env, probe.Probe) and env.episode_length == 7
    venv = envs.make("probe", num_envs=2, randomize=False)
    assert isinstance(venv, envs.VecEnv) and venv.num_envs == 2
    assert venv.unwrapped.randomize is False


def test_unknown_task_lists_names():
    names = ", ".join(envs.names())
    assert names.startswith("door, dribble, probe")
    with pytest.raises(KeyError, match=rf"unknown task 'stand-turn'; choose one of: {names}"):
        envs.make("stand-turn")


def test_unimplemented_task(monkeypatch):
    # a built-in task not written yet (registered as None) is listed only on request,
    # and make() says so
    monkeypatch.setitem(registry._REGISTRY, "walk_on_hands", None)
    assert "walk_on_hands" not in envs.names()
    assert "walk_on_hands" in envs.names(planned=True)
    with pytest.raises(NotImplementedError, match="task 'walk_on_hands' is not implemented yet"):
        envs.make("walk_on_hands")


def test_unknown_override_lists_keys():
    with pytest.raises(ConfigError, match=r"'epsiode_length'.*valid keys: episode_length, dt"):
        envs.make("probe", epsiode_length=3)


def test_wrong_type():
    with pytest.raises(ConfigError, match=r"ProbeConfig.episode_length must be int; got 'ten'"):
        envs.make("probe", episode_length="ten")
    with pytest.raises(ConfigError, match="must be float"):
        envs.make("probe", dt=True)


def test_replace_checked_coercions():
    cfg = replace_checked(probe.ProbeConfig(), {"dt": 1, "mass_range": [1, 2]})
    assert cfg.dt == 1.0 and isinstance(cfg.dt, float) and cfg.mass_range == (1.0, 2.0)

    @dataclasses.dataclass(frozen=True)
    class Outer:
        inner: probe.ProbeConfig = dataclasses.field(default_factory=probe.ProbeConfig)
        mode: str | None = None

    out = replace_checked(Outer(), {"inner": {"dt": 0.5}, "mode": "a"})
    assert out.inner.dt == 0.5 and out.inner.episode_length == 50 and out.mode == "a"
    with pytest.raises(ConfigError, match="inner: unknown config key"):
        replace_checked(Outer(), {"inner": {"nope": 1}})


def test_temporary_registry_restores():
    before = envs.names()
    with envs.temporary_registry():
        envs.register("tmp_task", probe.make_env, probe.ProbeConfig)
        assert envs.make("tmp_task").episode_length == 50
        assert envs.protocol("tmp_task") is envs.protocol("probe")  # the mean return
        with pytest.raises(ValueError, match="already registered"):
            envs.register("probe", probe.make_env, probe.ProbeConfig)
    assert envs.names() == before
    with pytest.raises(KeyError):
        registry.spec("tmp_task")


def test_merge_overrides_is_deep():
    a = {"physics": "fast", "reward_scales": {"upright": 2.0, "collision": -1.0}}
    b = {"reward_scales": {"upright": 3.0}, "push": False}
    assert merge_overrides(a, b) == {"physics": "fast", "push": False,
                                     "reward_scales": {"upright": 3.0, "collision": -1.0}}
    assert a["reward_scales"]["upright"] == 2.0  # inputs untouched


@pytest.mark.parametrize("name", envs.names())
def test_step_keeps_the_state_structure_of_reset(name):
    """A rollout is a `lax.scan` over the env state, so `step` must return exactly the
    pytree `reset` does (every info entry and metric present from the start). Traced
    only (`jax.eval_shape`), nothing is compiled."""
    import jax
    import jax.numpy as jnp

    env = envs.make(name)
    s = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    out = jax.eval_shape(env.step, s, jax.ShapeDtypeStruct((env.action_size,), jnp.float32))
    assert set(out.metrics) == set(s.metrics), set(out.metrics) ^ set(s.metrics)
    assert set(out.info) == set(s.info), set(out.info) ^ set(s.info)
    assert jax.tree.structure(out) == jax.tree.structure(s)
    assert jax.tree.map(lambda x: (x.shape, x.dtype), out) == \
        jax.tree.map(lambda x: (x.shape, x.dtype), s)
