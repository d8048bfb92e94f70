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
* `task` (float32, in the test process, door, slope, dribble): two episodes of
  `TASK_STEPS` steps of the pure env through the jitted ``reset`` and ``step`` of a
  task's test module, the mirror image of the last state (and one step of it) and a
  `carry_over`. ``python tests/golden_record.py task:<name> OUT.npz`` rebuilds the
  module's env (`TASK_ENVS`).
* `vec` (float32, door, slope, dribble): `VEC_STEPS` steps of 2 envs in the full
  wrapper stack (DR, obs noise and pushes on, auto-resets, a short history), then
  `VEC_LONG_STEPS` more (rewards and done flags only) past the reward curriculum's
  first update; ``python tests/golden_record.py vec:<name> OUT.npz``.
* `dribble_parts`: the dribble reset and reward terms (`tests/test_dribble.py`'s
  compiled functions).

`compare` checks a record against a committed file. The committed files under
``tests/golden/`` were written by this script before the legged-robot layer was built
(issue 14: stand_turn, probe) and before the tasks' shared code moved into that layer
(door, slope, dribble, and the ``*_vec`` files). The ``*.O0.npz`` twins were recorded in
session 18 by the code that reproduced those files (commit 9cb1c97), compiled without
XLA's backend optimisations as the test suite now compiles (tests/conftest.py, `path`):
``stand_turn_f32_pure``, ``door``, ``slope``, ``probe_train`` (the 10-update records)
and ``slope_vec``, whose unoptimised float32 rounding grows past their tolerances
(door, slope, probe_train and slope_vec re-recorded once the suite also turned XLA's CPU
fusion emitters off).
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

STEPS = 50
TRAJECTORY_ENV = {"episode_length": 25, "push_interval": 10, "resample_steps": 20}
GOLDEN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "golden")

TASK_STEPS = 5
"""Steps of each episode of a `task` golden."""
TASK_ENVS = {"door": ({"randomize": True, "push": False}, False),
             "slope": ({"randomize": False}, None)}
"""The pure env of each task's test module: ``(make kwargs, obs noise)`` (None: the
env's own); door: DR on, pushes and obs noise off (tests/test_door.py); slope: DR off
(tests/test_slope.py)."""
VEC_STEPS, VEC_LONG_STEPS = 10, 195
VEC_ENV = {"episode_length": 4, "push": True, "push_interval": 3, "history_length": 2}
"""The `vec` goldens' settings: an episode ends every 4 steps at the latest, pushes
every 3 steps, 2 stacked frames; DR and obs noise on (the default)."""


def flat(prefix: str, tree) -> dict[str, np.ndarray]:
    """``{prefix + keystr(path): leaf}`` (PRNG keys as their raw data)."""
    import jax

    out = {}
    for path, x in jax.tree_util.tree_leaves_with_path(jax.device_get(tree)):
        if jax.numpy.issubdtype(x.dtype, jax.dtypes.prng_key):
            x = jax.random.key_data(x)
        out[prefix + jax.tree_util.keystr(path)] = np.asarray(x)
    return out


def pack(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``arrays`` as a few npz members: one blob per dtype and a JSON manifest of each
    array's name, dtype, shape and offset (an npz member costs ~300 bytes of headers,
    more than most of these arrays)."""
    manifest, blobs = [], {}
    for name in sorted(arrays):
        a = np.asarray(arrays[name])
        parts = blobs.setdefault(a.dtype.str, [])
        offset = sum(p.size for p in parts)
        parts.append(a.ravel())
        manifest.append([name, a.dtype.str, list(a.shape), offset])
    out = {f"blob{dt}": np.concatenate(parts) for dt, parts in blobs.items()}
    out["manifest"] = np.array(json.dumps(manifest))
    return out


COMPILE_MODE_ENV = "SYMMRL_TEST_COMPILE_MODE"

WARMSTART_OF_MAX = 3e-4
"""The bound on ``qacc_warmstart`` arrays, as a fraction of their largest magnitude, when a
golden is compared to a tolerance. The warm start is the constraint solver's last iterate,
whose float32 rounding grows with the iterations and depends on the CPU's vector ISA: on an
AVX-512 CPU (session 20) the stand_turn float32 and door trajectories were 3.9e-5 and 3e-7
of that magnitude off at one entry, against 7.4e-6 on AVX2 (session 17), while qpos, qvel,
observations and rewards stayed within their goldens' tolerances, which still apply to them."""


def unoptimized() -> bool:
    """Whether this process compiles in the mode the ``.O0`` twins were recorded in: the
    test suite's default, set by tests/conftest.py in ``SYMMRL_TEST_COMPILE_MODE`` ("O0":
    ``JAX_DISABLE_MOST_OPTIMIZATIONS=1`` and ``--xla_cpu_use_fusion_emitters=false`` on
    jaxlib 0.10). Anything else, this script run on its own included, is optimised."""
    return os.environ.get(COMPILE_MODE_ENV) == "O0"


def path(name: str, write: bool = False) -> str:
    """The file of golden ``name`` for this process's compile mode: unoptimised, its
    ``<stem>.O0.npz`` twin where one exists (or is being written); else ``name``. A twin
    exists only where the last-bit rounding of unoptimised code, grown over a trajectory
    or a training run, exceeds the golden's tolerance; it was recorded by the same code
    that reproduced ``name`` optimised (the commit that added it says which)."""
    stem, ext = os.path.splitext(name)
    twin = f"{stem}.O0{ext}"
    if unoptimized() and (write or os.path.exists(os.path.join(GOLDEN, twin))):
        return os.path.join(GOLDEN, twin)
    return os.path.join(GOLDEN, name)


def load(name: str) -> dict[str, np.ndarray]:
    """The arrays of ``tests/golden/<name>`` (a `pack`-ed file or a plain npz; `path`)."""
    with np.load(path(name)) as f:
        files = {k: f[k] for k in f.files}
    if "manifest" not in files:
        return files
    out = {}
    for key, dt, shape, offset in json.loads(str(files["manifest"])):
        n = int(np.prod(shape, dtype=np.int64))
        out[key] = files[f"blob{dt}"][offset:offset + n].reshape(shape)
    return out


def compare(got: dict, name: str, rtol: float = 0.0, atol: float = 0.0,
            of_max: float = 0.0) -> float:
    """Asserts every array stored in ``tests/golden/<name>`` is reproduced (to ``rtol``,
    ``atol``, and ``of_max`` times the array's largest magnitude, e.g. float32 rounding
    grown over a trajectory; all 0: bit for bit, NaN where it was NaN); returns the
    largest absolute error. With ``SYMMRL_WRITE_GOLDEN=<name>`` in the environment it (re)writes the file
    (`path`: the ``.O0`` twin when unoptimised) from ``got`` instead (`pack`-ed): only for
    a change meant to change the numbers, or to add a twin."""
    if os.environ.get("SYMMRL_WRITE_GOLDEN") == name:
        target = path(name, write=True)
        np.savez_compressed(target, **pack(got))
        print(f"wrote {len(got)} arrays to {os.path.relpath(target)}")
        return 0.0
    want = load(name)
    assert set(want) <= set(got), sorted(set(want) - set(got))
    worst = 0.0
    for k, b in want.items():
        a = np.asarray(got[k])
        assert a.shape == b.shape and a.dtype == b.dtype, (k, a.shape, b.shape, a.dtype, b.dtype)
        if np.issubdtype(b.dtype, np.inexact) and (rtol or atol or of_max):
            scale = float(np.nanmax(np.abs(b), initial=0.0))
            frac = max(of_max, WARMSTART_OF_MAX) if k.endswith("qacc_warmstart") else of_max
            np.testing.assert_allclose(a, b, rtol=rtol, atol=atol + frac * scale, err_msg=k)
        else:
            np.testing.assert_array_equal(a, b, err_msg=k)
        if np.issubdtype(b.dtype, np.inexact):
            diff = np.abs(a.astype(np.float64) - b)
            worst = max(worst, float(np.max(np.where(np.isnan(diff), 0.0, diff), initial=0.0)))
    print(f"{name}: {len(want)} arrays, max abs error {worst:.3g}")
    return worst


def _state(prefix: str, state) -> dict[str, np.ndarray]:
    """A state's observations, physics (qpos, qvel), info and metrics."""
    out = {f"{prefix}.{k}": np.asarray(getattr(state, k))
           for k in ("obs", "critic_obs", "reward", "terminated", "truncated")}
    out.update({f"{prefix}.data.{k}": np.asarray(getattr(state.data, k))
                for k in ("qpos", "qvel", "mocap_pos", "mocap_quat")})
    out.update(flat(f"{prefix}.info", state.info))
    out.update(flat(f"{prefix}.metrics", state.metrics))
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


def task(env, reset, step, seed: int = 0) -> dict[str, np.ndarray]:
    """The float32 golden of a task's pure env: two episodes (reset keys ``seed``,
    ``seed + 1``) of `TASK_STEPS` steps of fixed pseudo-random actions (every record of
    `_record` and the reset and last states), the mirror image of the second episode's
    last state and one step of it, and its `carry_over` onto a fresh reset. ``reset``,
    ``step``: the env's jitted functions (the test module's)."""
    import jax

    rng = np.random.default_rng(seed)
    actions = (0.3 * rng.normal(size=(2, TASK_STEPS + 1, env.action_size))).astype(np.float32)
    out = {}
    for ep in range(2):
        s0 = reset(jax.random.PRNGKey(seed + ep))
        out.update(_state(f"ep{ep}.reset", s0))
        s, rec = _record(step, s0, actions[ep, :TASK_STEPS])
        out.update({f"ep{ep}.{k}": v for k, v in rec.items()})
        out.update(_state(f"ep{ep}.final", s))
    out.update(_mirror(env, step, s, actions[1, TASK_STEPS]))
    fresh = jax.jit(env.carry_over)(s, reset(jax.random.PRNGKey(seed + 2)))
    out.update(_state("carry", fresh))
    # a third episode from a hand-built late, upright state: the terms that are 0 in the
    # first steps (after t > 30, gated by the height and the upright cosine) are not
    s = _standing(reset(jax.random.PRNGKey(seed + 3)))
    out.update(_state("stand.start", s))
    s, rec = _record(step, s, actions[0, :3])
    out.update({f"stand.{k}": v for k, v in rec.items()})
    return out


def _standing(state):
    """``state`` (a CyberDog2 task's) at t = 100 standing on its rear feet: base 0.38 m
    high, the body x-axis 0.03 rad from vertical. Jitted, so that the step sees the
    same kind of arrays as its own outputs and does not compile again."""
    import jax
    import jax.numpy as jnp

    @jax.jit
    def build(s):
        a = -(jnp.pi / 2 - 0.03)
        quat = jnp.stack([jnp.cos(a / 2), 0.0, jnp.sin(a / 2), 0.0]).astype(s.data.qpos.dtype)
        qpos = s.data.qpos.at[2].set(0.38).at[3:7].set(quat)
        info = {**s.info, "t": jnp.full_like(s.info["t"], 100)}
        return s.replace(data=s.data.replace(qpos=qpos), info=info)

    return build(state)


def task_env(name: str):
    """The pure env of a task's test module (`TASK_ENVS`)."""
    import symmrl.envs as E

    kwargs, noise = TASK_ENVS[name]
    env = E.make(name, **kwargs)
    if noise is not None:
        env._noise = noise
    return env


def vec(name: str) -> dict[str, np.ndarray]:
    """The float32 golden of a task in the full wrapper stack (`VEC_ENV`, 2 envs): the
    reset, `VEC_STEPS` steps of every record, then `VEC_LONG_STEPS` more of rewards and
    done flags, and the last state, past step 200 (where the reward curriculum, the
    env's `update_shared`, first acts)."""
    import jax

    import symmrl.envs as E

    env = E.make(name, num_envs=2, **VEC_ENV)
    n = VEC_STEPS + VEC_LONG_STEPS
    actions = (0.3 * np.random.default_rng(5).normal(size=(n, 2, env.action_size))
               ).astype(np.float32)
    step = jax.jit(env.step)
    s = jax.jit(env.reset)(jax.random.PRNGKey(5))
    out = _state("reset", s)
    s, rec = _record(step, s, actions[:VEC_STEPS])
    out.update(rec)
    long = {k: [] for k in ("reward", "terminated", "truncated")}
    for a in actions[VEC_STEPS:]:
        s = step(s, jax.numpy.asarray(a))
        for k in long:
            long[k].append(np.asarray(getattr(s, k)))
    out.update({f"long.{k}": np.stack(v) for k, v in long.items()})
    out.update(_state("final", s))
    return out


def dribble_parts(env, reset, terms) -> dict[str, np.ndarray]:
    """The dribble goldens of tests/test_dribble.py's compiled functions: resets (two
    keys) and every reward term of three random states (``terms(seed)``)."""
    import jax

    out = {}
    for i in range(2):
        out.update(_state(f"reset{i}", reset(jax.random.PRNGKey(20 + i))))
    for seed in range(3):
        out.update({f"terms{seed}.{k}": np.asarray(v) for k, v in terms(seed).items()})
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


def task_from_scratch(name: str) -> dict[str, np.ndarray]:
    import jax

    env = task_env(name)
    return task(env, jax.jit(env.reset), jax.jit(env.step))


if __name__ == "__main__":
    which, path = sys.argv[1], sys.argv[2]
    kind, _, name = which.partition(":")
    if kind in ("task", "vec"):
        data = {"task": task_from_scratch, "vec": vec}[kind](name)
    else:
        data = {"trajectory": trajectory, "probe": probe, "pure": pure_from_scratch}[which]()
    np.savez_compressed(path, **data)
    print(f"wrote {len(data)} arrays to {path}")
