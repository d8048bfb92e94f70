"""GymVectorEnv: the Gymnasium vector API over a task, same numbers as the VecEnv, both
autoreset modes, Gymnasium's own wrappers on it, and the registered ids."""

import gymnasium as gym
import jax
import numpy as np
import pytest

from symmrl.envs import make, names
from symmrl.envs.gym_vector import GymVectorEnv, parse_autoreset_mode

NEXT, SAME = gym.vector.AutoresetMode.NEXT_STEP, gym.vector.AutoresetMode.SAME_STEP
# probe with a strong force and a small arena: an env pushed outward at full force
# leaves the arena (terminates) within 2 steps; one held still does not.
PUSHY = dict(force_gain=50.0, arena_radius=1.5, episode_length=6)


def test_matches_the_vec_env_and_reports_final_obs():
    genv = GymVectorEnv("probe", num_envs=4, episode_length=5)
    assert isinstance(genv, gym.vector.VectorEnv)
    assert genv.metadata["autoreset_mode"] == SAME
    obs, info = genv.reset(seed=3)
    assert obs.shape == (4, genv.single_observation_space.shape[0]) and obs.dtype == np.float32
    assert genv.observation_space.shape == obs.shape
    venv = make("probe", num_envs=4, episode_length=5)
    s, step = venv.reset(jax.random.PRNGKey(3)), jax.jit(venv.step)  # jitted like genv
    np.testing.assert_array_equal(obs, np.asarray(s.obs))
    np.testing.assert_array_equal(info["critic_obs"], np.asarray(s.critic_obs))
    rng = np.random.default_rng(0)
    for t in range(5):
        a = rng.normal(size=genv.action_space.shape).astype(np.float32)
        obs, reward, term, trunc, info = genv.step(a)
        s = step(s, a)
        np.testing.assert_array_equal(obs, np.asarray(s.obs))
        np.testing.assert_array_equal(reward, np.asarray(s.reward))
        np.testing.assert_array_equal(info["critic_obs"], np.asarray(s.critic_obs))
        assert term.dtype == bool and trunc.dtype == bool
    assert trunc.all(), "episode_length=5: every env is truncated at step 5"
    assert info["_final_obs"].all() and info["_final_info"].all()
    final = np.stack(info["final_obs"])
    np.testing.assert_array_equal(final, np.asarray(s.info["final_obs"]))
    np.testing.assert_array_equal(info["final_info"]["critic_obs"],
                                  np.asarray(s.info["final_critic_obs"]))
    assert not np.array_equal(final, obs)  # obs already belongs to the new episode
    assert genv.symmetry.obs.size == obs.shape[1]
    assert info["critic_obs"].shape == (4, genv.env.critic_obs_size)


def _outward(obs, push):
    """Full force away from the origin for the envs in ``push``, zero for the others."""
    a = np.sign(obs[:, :2]).astype(np.float32)  # probe obs[:2] is the position
    return a * np.asarray(push, np.float32)[:, None]


def test_next_step_mode_against_same_step():
    """NEXT_STEP = SAME_STEP with one extra (reset) step inserted after each episode end,
    env by env: env 0 terminates early, env 1 is truncated by the time limit."""
    same = GymVectorEnv("probe", num_envs=2, randomize=False, **PUSHY)
    nxt = GymVectorEnv("probe", num_envs=2, autoreset_mode="NextStep", randomize=False,
                       **PUSHY)
    assert nxt.metadata["autoreset_mode"] == NEXT
    o_s, _ = same.reset(seed=1)
    o_n, _ = nxt.reset(seed=1)
    np.testing.assert_array_equal(o_s, o_n)
    push = [1.0, 0.0]
    ended = []
    for t in range(8):
        a = _outward(o_s, push)
        o_s, r_s, te_s, tr_s, i_s = same.step(a)
        o_n, r_n, te_n, tr_n, i_n = nxt.step(a)
        done = te_s | tr_s
        # the step an episode ends: NEXT_STEP returns its last obs (SAME_STEP's final_obs)
        want = o_s.copy()
        for i in np.flatnonzero(done):
            want[i] = i_s["final_obs"][i]
        np.testing.assert_array_equal(o_n, want)
        np.testing.assert_array_equal(r_n, r_s)
        np.testing.assert_array_equal(te_n, te_s)
        np.testing.assert_array_equal(tr_n, tr_s)
        if done.any():
            ended.append((t, te_s.copy(), tr_s.copy()))
            # the next NEXT_STEP call resets the ended envs: their reward 0, not done, the
            # new episode's first obs; the others step with this action
            a2 = _outward(o_s, push)
            o_n2, r_n2, te_n2, tr_n2, i_n2 = nxt.step(np.where(done[:, None], 99.0, a2))
            np.testing.assert_array_equal(o_n2[done], o_s[done])
            np.testing.assert_array_equal(i_n2["critic_obs"][done], i_s["critic_obs"][done])
            assert (r_n2[done] == 0).all() and not (te_n2[done] | tr_n2[done]).any()
            if (~done).any():  # the others moved on: one step ahead of SAME_STEP now
                o_s, r_s, te_s, tr_s, i_s = same.step(a2)
                np.testing.assert_array_equal(o_n2[~done], o_s[~done])
                np.testing.assert_array_equal(r_n2[~done], r_s[~done])
                break
    assert ended and ended[0][1][0] and not ended[0][1][1], "env 0 terminates first"


def test_normalize_observation_wrapper_runs_on_next_step():
    """Gymnasium's NormalizeObservation refuses SAME_STEP and works on NEXT_STEP: its
    running mean and variance are those of the raw observations (a twin env, same seed
    and actions), and it returns (obs - mean) / std."""
    with pytest.raises(ValueError, match="NEXT_STEP"):
        gym.wrappers.vector.NormalizeObservation(GymVectorEnv("probe", num_envs=2))
    make_env = lambda: GymVectorEnv("probe", num_envs=3, autoreset_mode=NEXT,
                                    episode_length=3)
    env, twin = gym.wrappers.vector.NormalizeObservation(make_env()), make_env()
    obs, _ = env.reset(seed=0)
    raw = [twin.reset(seed=0)[0]]
    rng = np.random.default_rng(1)
    for _ in range(7):  # two episode ends and their reset steps
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, *_ = env.step(a)
        raw.append(twin.step(a)[0])
    raw = np.concatenate(raw)
    np.testing.assert_allclose(env.obs_rms.mean, raw.mean(0), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(env.obs_rms.var, raw.var(0), rtol=1e-3, atol=1e-5)
    np.testing.assert_allclose(obs, (raw[-3:] - env.obs_rms.mean) / np.sqrt(
        env.obs_rms.var + env.epsilon), rtol=1e-4, atol=1e-4)


def test_bounded_action_spaces_follow_the_task_clip():
    from symmrl.envs.legged.env import ACTION_CLIP, LeggedEnv
    from symmrl.envs.stand_turn import StandTurn

    genv = GymVectorEnv("probe", num_envs=2)
    assert (genv.single_action_space.high == 1.0).all()
    assert (genv.single_action_space.low == -1.0).all()
    assert genv.action_space.shape == (2, 2) and genv.action_space.is_bounded()
    assert LeggedEnv.action_limit == StandTurn.action_limit == ACTION_CLIP == 100.0
    from symmrl.envs.dribble import Dribble
    assert Dribble.action_limit == 10.0  # train_dribbling.py: clip_actions = 10


def test_registered_ids_make_vec():
    import symmrl.envs.gym_register as reg

    assert set(reg.IDS) == {reg.gym_id(n) for n in names()}
    assert reg.gym_id("stand_turn") == "symmrl/StandTurn-v0"
    for env_id in reg.IDS:
        assert gym.spec(env_id).kwargs["task"] in names()
    env = gym.make_vec("symmrl/Probe-v0", num_envs=2, autoreset_mode="NextStep",
                       episode_length=5)
    assert isinstance(env.unwrapped, GymVectorEnv) and env.num_envs == 2
    assert env.metadata["autoreset_mode"] == NEXT
    obs, info = env.reset(seed=0)
    assert obs.shape == (2, 6) and info["critic_obs"].shape == (2, 8)


def test_errors():
    genv = GymVectorEnv("probe", num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        genv.step(np.zeros((2, 2), np.float32))
    genv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        genv.step(np.zeros((3, 2), np.float32))
    with pytest.raises((ValueError, KeyError), match="probe"):
        GymVectorEnv("nope", num_envs=2)
    with pytest.raises(ValueError, match="NextStep, SameStep|SameStep, NextStep"):
        parse_autoreset_mode("Disabled")
    assert parse_autoreset_mode("next_step") == NEXT == parse_autoreset_mode("NextStep")
