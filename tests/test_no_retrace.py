"""A jitted step's output must have its input's avals (dtype, shape and weak type), or
the next call with that output retraces and compiles again. This happened once: a
weak-typed ``nan_resets`` metric recompiled every env scan and PPO runner on its second
call (benchmarks then timed a compile). Checked by tracing only (`jax.eval_shape`)."""

import jax
import pytest

import symmrl.envs as E
from symmrl.ppo.config import PPOConfig
from symmrl.ppo.train import Trainer


def _avals(tree):
    leaves = jax.tree_util.tree_leaves_with_path(jax.eval_shape(lambda t: t, tree))
    return {jax.tree_util.keystr(p): (x.shape, x.dtype, x.weak_type) for p, x in leaves}


def _assert_same(before, after):
    assert before.keys() == after.keys()
    diff = {k: (before[k], after[k]) for k in before if before[k] != after[k]}
    assert not diff, f"avals change across a step (shape, dtype, weak_type): {diff}"


@pytest.mark.parametrize("task", ["stand_turn", "probe"])
def test_vec_env_step_keeps_avals(task):
    env = E.make(task, num_envs=2)
    state = jax.eval_shape(env.reset, jax.random.PRNGKey(0))  # reset's avals, no compile
    action = jax.numpy.zeros((2, env.action_size))
    _assert_same(_avals(state), _avals(jax.eval_shape(env.step, state, action)))


def test_ppo_runner_keeps_avals():
    cfg = PPOConfig(num_envs=4, num_steps=2, num_minibatches=2, num_epochs=1,
                    actor_hidden=(8,), critic_hidden=(8,))
    trainer = Trainer(E.make("stand_turn", num_envs=4), cfg, "aug")
    state = jax.eval_shape(lambda: trainer.init_seeds(0, 1))
    out, _ = jax.eval_shape(trainer.runner(1), state)
    _assert_same(_avals(state), _avals(out))


@pytest.mark.parametrize("randomize", [False, True])
def test_mirror_state_keeps_avals(randomize):
    """A mirrored state steps with the same compiled program as the original (it once
    had a strong-typed DR COM where reset's was weak, with randomize=False)."""
    env = E.make("stand_turn", randomize=randomize)
    state = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    _assert_same(_avals(state), _avals(jax.eval_shape(env.mirror_state, state)))
    stepped = jax.eval_shape(env.step, state, jax.numpy.zeros(env.action_size))
    _assert_same(_avals(state), _avals(stepped))
