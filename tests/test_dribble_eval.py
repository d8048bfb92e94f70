"""dribble's eval protocol: the reduction on hand-built episodes, the mirrored conditions
and their command sets; slow: the protocol run on a tiny CPU batch."""

import copy
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import symmrl.envs as E
from symmrl.envs import dribble_eval as de
from symmrl.envs.protocol import EpisodeRecords


def _records():
    """Two envs x two episodes; env 1's second episode incomplete (invalid)."""
    idx = {k: i for i, k in enumerate(de.PROTOCOL.metrics)}
    sums = np.zeros((2, 2, len(idx)))
    sums[..., idx["eval/ball_vel_error"]] = [[100.0, 50.0], [300.0, 7.0]]
    sums[..., idx["eval/ball_distance"]] = [[200.0, 100.0], [100.0, 9.0]]
    steps = np.array([[1000.0, 500.0], [1000.0, 3.0]])
    returns = np.array([[400.0, 200.0], [430.0, 1e6]])
    terminated = np.array([[0.0, 1.0], [0.0, 0.0]])
    valid = np.array([[1.0, 1.0], [1.0, 0.0]])
    return EpisodeRecords(sums, sums, steps, steps, returns, terminated, valid), idx


def test_reduce_on_hand_built_episodes():
    rec, idx = _records()
    out = de.PROTOCOL.reduce(de.DribbleEval(), rec, idx, 0.02)
    assert out["return"] == pytest.approx((400 + 200 + 430) / 3)
    assert out["ball_vel_error"] == pytest.approx((0.1 + 0.1 + 0.3) / 3)
    assert out["ball_distance"] == pytest.approx((0.2 + 0.2 + 0.1) / 3)
    assert out["terminated_frac"] == pytest.approx(1 / 3)
    assert out["episodes"] == 3 and out["mean_length"] == pytest.approx(2500 / 3)
    rows = de.combine(de.DribbleEval(), {"left": out, "right": {**out, "return": 2 * out["return"]}})
    assert rows["all"]["return"] == pytest.approx(1.5 * out["return"])
    assert rows["all"]["episodes"] == 6
    names = de.PROTOCOL.metric_names()
    assert {"left/return", "right/ball_vel_error", "rsi/return", "rsi/ball_vel_error",
            "all/return"} <= set(names)


def test_conditions_are_mirrored_command_sets():
    conds = de.conditions(de.DribbleEval(), {})
    assert conds == {"left": {"cmd_vy_sign": 1},
                     "right": {"cmd_vy_sign": -1, "init_clock": 0.5}}
    fixed = de.conditions(de.DribbleEval(vx=1.0, vy=0.5, mirrored_start=False), {})
    assert fixed == {"left": {"eval_cmd": (1.0, 0.5)}, "right": {"eval_cmd": (1.0, -0.5)}}
    assert de.conditions(de.DribbleEval(), {"init_clock": 0.75})["right"]["init_clock"] == 0.25
    with pytest.raises(ValueError, match="together"):
        de.DribbleEval(vx=1.0)
    with pytest.raises(ValueError, match="cmd_vy_sign"):
        E.make_config("dribble", cmd_vy_sign=2)


def test_command_sets_are_mirror_images():
    """From the same uniforms, the left and right samplers draw (vx, |vy|) and (vx, −|vy|);
    a fixed command is returned as given."""
    u = jax.random.uniform(jax.random.PRNGKey(0), (64, 6))
    env = E.make("dribble", randomize=False)

    def sample(**kw):
        e = copy.copy(env)
        e.config = dataclasses.replace(env.config, **kw)
        return jax.vmap(e._sample_cmd)(u)

    c = {s: sample(cmd_vy_sign=s) for s in (-1, 0, 1)}
    np.testing.assert_array_equal(c[1]["vx"], c[0]["vx"])
    np.testing.assert_array_equal(c[1]["vy"], jnp.abs(c[0]["vy"]))
    np.testing.assert_array_equal(c[-1]["vy"], -c[1]["vy"])
    assert float(c[0]["vy"].min()) < 0 < float(c[0]["vy"].max())
    fixed = sample(eval_cmd=(1.0, -0.5))
    np.testing.assert_array_equal(fixed["vx"], 1.0)
    np.testing.assert_array_equal(fixed["vy"], -0.5)


@pytest.mark.slow  # ~2.5 min on 2 cores: two conditions, each compiles the dribble step
def test_protocol_runs_on_a_tiny_batch():
    from symmrl.evaluation import evaluate_protocol

    def make_env(cond):
        return E.make("dribble", num_envs=2, episode_length=8, **cond)

    policy = lambda p, obs: (jnp.zeros(obs.shape[:-1] + (12,)) + p, jnp.zeros(12))
    res = evaluate_protocol(de.PROTOCOL, make_env, policy, jnp.asarray(0.0), episodes=2,
                            discard=1)
    s = res["summary"]
    right = make_env(de.conditions(de.DribbleEval(), {})["right"])
    assert np.all(np.asarray(jax.jit(right.reset)(jax.random.PRNGKey(0)).info["gait"]) == 0.5)
    assert set(s) == {"left", "right", "rsi", "all"}
    for side in ("left", "right"):
        assert s[side]["episodes"]["mean"] == 4 and s[side]["mean_length"]["mean"] == 8
        assert s[side]["return"]["mean"] > 0 and math.isfinite(s[side]["ball_vel_error"]["mean"])
    assert 0 <= s["rsi"]["return"]["mean"] < 2
    assert s["all"]["return"]["mean"] == pytest.approx(
        0.5 * (s["left"]["return"]["mean"] + s["right"]["return"]["mean"]))
