"""Records the golden numbers that `tests/test_golden.py` compares against.

* ``python tests/golden_record.py trajectory OUT.npz``: 50 float64 steps of stand_turn
  (2 envs in the full wrapper stack; DR, obs noise and pushes on; auto-resets by
  termination and truncation; command resampling) under fixed pseudo-random actions.
  Saves every observation, reward, done flag and metric, qpos and qvel, the final
  info, and the mirror image of the final state (and one step of it).
* `pure` (float32, in the test process): 50 steps of the pure stand_turn env without DR
  (the suite's shared ``pure_step``), its mirror image and a `carry_over`.
* `probe`: the probe training runs of ``tests/test_ppo.py`` (each variant, 60 updates):
  parameters and normalisers after 10 and 60 updates.

The committed files under ``tests/golden/`` were written by this script before the
legged-robot layer was built (issue 14).
"""

from __future__ import annotations

import sys

import numpy as np

STEPS = 50
TRAJECTORY_ENV = {"episode_length": 25, "push_interval": 10, "resample_steps": 20}


def flat(prefix: str, tree) -> dict[str, np.ndarray]:
    """``{prefix + keystr(path): leaf}`` (PRNG keys as their raw data)."""
    import jax

    out = {}
    for path, x in jax.tree_util.tree_leaves_with_path(jax.device_get(tree)):
        if jax.numpy.issubdtype(x.dtype, jax.dtypes.prng_key):
            x = jax.random.key_data(x)
        out[prefix + jax.tree_util.keystr(path)] = np.asarray(x)
    return out


def _record(step, state, actions) -> tuple[object, dict[str, np.ndarray]]:
    import jax

    rec: dict[str, list] = {}
    for a in actions:
        state = step(state, jax.numpy.asarray(a))
        row = {"obs": state.obs, "critic_obs": state.critic_obs, "reward": state.reward,
               "terminated": state.terminated, "truncated": state.truncated,
               "qpos": state.data.qpos, "qvel": state.data.qvel,
               **{f"metrics/{k}": v for k, v in state.metrics.items()}}
        for k, v in jax.device_get(row).items():
            rec.setdefault(k, []).append(np.asarray(v))
    return state, {k: np.stack(v) for k, v in rec.items()}


def _mirror(env, step, state, action) -> dict[str, np.ndarray]:
    """The mirror image of ``state`` (obs, physics inputs, info) and one step of it."""
    import jax

    m = jax.jit(env.mirror_state)(state)
    out = flat("mirror.info", m.info)
    out.update({f"mirror.{k}": np.asarray(getattr(m, k)) for k in ("obs", "critic_obs")})
    out.update({f"mirror.data.{k}": np.asarray(getattr(m.data, k))
                for k in ("qpos", "qvel", "qacc_warmstart")})
    m1 = step(m, env.symmetry.action(jax.numpy.asarray(action)))
    out["mirror.step.critic_obs"] = np.asarray(m1.critic_obs)
    out["mirror.step.reward"] = np.asarray(m1.reward)
    return out


def trajectory() -> dict[str, np.ndarray]:
    import jax

    jax.config.update("jax_enable_x64", True)
    import symmrl.envs as E

    env = E.make("stand_turn", num_envs=2, **TRAJECTORY_ENV)
    actions = 0.3 * np.random.default_rng(0).normal(size=(STEPS + 1, 2, env.action_size))
    step = jax.jit(env.step)
    s, out = _record(step, jax.jit(env.reset)(jax.random.PRNGKey(0)), actions[:STEPS])
    assert out["critic_obs"].dtype == np.float64
    out.update(flat("final.info", s.info))
    out.update(_mirror(env, step, s, actions[STEPS]))
    return out


def pure(env, reset, step) -> dict[str, np.ndarray]:
    """The float32 pure-env golden; ``env`` is ``make("stand_turn", randomize=False)``
    and ``reset``, ``step`` its jitted functions."""
    import jax

    actions = 0.3 * np.random.default_rng(1).normal(size=(STEPS + 1, env.action_size))
    s, out = _record(step, reset(jax.random.PRNGKey(3)), actions[:STEPS].astype(np.float32))
    out.update(flat("final.info", s.info))
    out.update(_mirror(env, step, s, actions[STEPS].astype(np.float32)))
    fresh = jax.jit(env.carry_over)(s, reset(jax.random.PRNGKey(4)))
    out.update(flat("carry.info", fresh.info))
    out.update({f"carry.{k}": np.asarray(getattr(fresh, k)) for k in ("obs", "critic_obs")})
    out["carry.data.qpos"] = np.asarray(fresh.data.qpos)
    return out


PROBE_CASES = {"ppo": ("ppo", {}), "aug": ("aug", {}), "eqic": ("eqic", {}),
               "aug-self-normalised": ("aug", {"aug_weight_norm": True})}
"""The probe training runs of ``tests/test_ppo.py``: id -> (variant, PPOConfig overrides)."""
PROBE_CALLS, PROBE_UPDATES_PER_CALL = 6, 10


def probe_run(case: str):
    """Trains one `PROBE_CASES` entry as tests/test_ppo.py does (64 envs, (32, 32) nets,
    6 jitted calls of 10 updates). Returns (per-update episode returns, {updates:
    {params, obs_stats, critic_stats}} after the first and the last call)."""
    import jax

    from symmrl.envs import make
    from symmrl.ppo.config import PPOConfig
    from symmrl.ppo.train import Trainer

    variant, overrides = PROBE_CASES[case]
    cfg = PPOConfig(num_envs=64, num_steps=24, learning_rate=1e-3, actor_hidden=(32, 32),
                    critic_hidden=(32, 32), **overrides)
    tr = Trainer(make("probe", num_envs=cfg.num_envs), cfg, variant)
    st = tr.init_seeds(0, 1)
    run = tr.runner(PROBE_UPDATES_PER_CALL)
    returns, states = [], {}
    for call in range(PROBE_CALLS):
        st, m = run(st)
        returns.append(np.asarray(m["episode/return"]))
        if call in (0, PROBE_CALLS - 1):
            # host copies: the runner donates (deletes) its input state
            states[(call + 1) * PROBE_UPDATES_PER_CALL] = jax.device_get(
                {k: getattr(st, k) for k in ("params", "obs_stats", "critic_stats")})
    return np.concatenate(returns), states


def probe_record(case: str, states: dict) -> dict[str, np.ndarray]:
    """The golden entries of a `probe_run`: parameters and normalisers after each call."""
    out = {}
    for updates, st in states.items():
        for part, tree in st.items():
            out.update(flat(f"{case}.{updates}.{part}", tree))
    return out


def probe() -> dict[str, np.ndarray]:
    out = {}
    for case in PROBE_CASES:
        out.update(probe_record(case, probe_run(case)[1]))
    return out


def pure_from_scratch() -> dict[str, np.ndarray]:
    import jax

    import symmrl.envs as E

    env = E.make("stand_turn", randomize=False)
    return pure(env, jax.jit(env.reset), jax.jit(env.step))


if __name__ == "__main__":
    which, path = sys.argv[1], sys.argv[2]
    data = {"trajectory": trajectory, "probe": probe, "pure": pure_from_scratch}[which]()
    np.savez_compressed(path, **data)
    print(f"wrote {len(data)} arrays to {path}")
