"""Evaluation as one jitted program: deterministic episodes reduced on the device.

The paper's protocol (as the reference's ``test.py`` runs it) is 2000 envs × 10 counted
episodes per condition, the first episode of every env discarded. Bringing every step's
`Transition` back to the host would take gigabytes (obs ``[11000, 2000, 141]``), so
`collect` keeps per-episode *sums* of the task's per-step metrics on the device instead,
in a `lax.while_loop` that stops as soon as every env has finished its episodes:

* ``sums [B, E, M]``: Σ over the episode's steps of each metric;
* ``settled [B, E, M]``: the same over the steps at or after ``settle_steps``;
* ``steps``, ``settled_steps``, ``returns``, ``terminated``, ``valid``: ``[B, E]``.

A task's `symmrl.envs.protocol.EvalProtocol` names its conditions (env overrides, e.g. a
left and a right turn), the metrics to sum and how to reduce the records to numbers;
pairs of conditions that are mirror images get the symmetry index RSI = 2|X_b − X_a| /
(X_a + X_b) of the listed metrics. `evaluate_protocol` runs all of it; ``python -m
symmrl.eval`` and the evaluation during training (`TrainEvaluator`) both use it.
With ``ends=True`` (``python -m symmrl.eval``) each condition also reports how its
episodes ended: the mean over the counted episodes of each of the env's ``end/`` metrics
(`symmrl.metrics.EPISODE_END`, e.g. ``end/terminated_by/contact``: the fraction ended by
a contact), which the env sets at an episode's last step only, so their sums are that
step's values.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from symmrl._threads import Background
from symmrl.envs.protocol import EpisodeRecords, EvalProtocol, mean_over_episodes, rsi
from symmrl.metrics import EPISODE_END

__all__ = ["PRECOMPILE_EVAL_ENV", "TrainEvaluator", "collect", "evaluate_protocol",
           "precompile_eval", "precompile_protocol", "seed_params", "settle_seconds"]


def settle_seconds(settings: Any) -> float:
    """Where a protocol's ``settled`` sums start, s: its settings' ``settle_s`` (else 0)."""
    return float(getattr(settings, "settle_s", 0.0))


def collect(env: Any, policy: Callable, params: Any, key: jax.Array, *, metrics: tuple[str, ...],
            episodes: int, discard: int = 1, settle_steps: int = 0,
            max_steps: int | None = None,
            report: Callable[[Any, Any, Any], None] | None = None,
            report_every: int = 500) -> EpisodeRecords:
    """Runs the policy's mean action in ``env`` until every env has finished
    ``discard + episodes`` episodes (or ``max_steps``), keeping the last ``episodes``.

    Args:
      env: a `VecEnv` (auto-reset; ``info["episode_length"]`` is the 1-based step index).
      policy: ``(params, obs [B, O]) -> (mean, log_std)``.
      params: the policy's parameters.
      key: PRNG key of the env resets.
      metrics: names of ``state.metrics`` entries to sum.
      episodes: counted episodes per env.
      discard: leading episodes per env not counted (the reference's protocol: 1).
      settle_steps: ``settled`` sums only count steps with index ≥ this.
      max_steps: step cap (default ``(discard + episodes) * env.episode_length``, enough
        for episodes that all run to the time limit).
      report: progress from inside the loop, ``report(steps, max_steps, done)`` every
        ``report_every`` steps (a `jax.debug.callback`; ``done``: the fewest episodes any
        env has finished, discarded ones included). None: no callback in the program.

    Jit-able; returns `EpisodeRecords` with ``B = env.num_envs``, ``E = episodes``.
    """
    if episodes < 1 or discard < 0:
        raise ValueError(f"episodes must be >= 1 and discard >= 0, got {episodes}, {discard}")
    limit = (discard + episodes) * env.episode_length if max_steps is None else max_steps
    s0 = env.reset(key)
    b, m, e = env.num_envs, len(metrics), episodes
    zeros = lambda *shape: jnp.zeros(shape, jnp.float32)
    cur0 = (zeros(b, m), zeros(b, m), zeros(b), zeros(b), zeros(b))
    rec0 = EpisodeRecords(zeros(b, e, m), zeros(b, e, m), zeros(b, e), zeros(b, e), zeros(b, e),
                          zeros(b, e), zeros(b, e))
    count0 = jnp.zeros((b,), jnp.int32)

    def cond(c):
        t, _, _, _, count = c
        return (t < limit) & jnp.any(count < discard + episodes)

    def body(c):
        t, s, cur, rec, count = c
        mean, _ = policy(params, s.obs)
        s = env.step(s, mean)
        x = (jnp.stack([s.metrics[k].astype(jnp.float32) for k in metrics], -1) if metrics
             else jnp.zeros((b, 0), jnp.float32))  # [B, M]
        idx = s.info["episode_length"]
        settled = (idx >= settle_steps).astype(jnp.float32)
        c_sum, c_set, c_n, c_nset, c_ret = cur
        c_sum, c_set = c_sum + x, c_set + x * settled[:, None]
        c_n, c_nset, c_ret = c_n + 1.0, c_nset + settled, c_ret + s.reward
        done = (s.terminated > 0) | (s.truncated > 0)
        slot = count - discard
        write = done & (slot >= 0) & (slot < episodes)
        hot = (jnp.arange(e)[None] == slot[:, None]) & write[:, None]  # [B, E]
        put = lambda old, new: jnp.where(hot.reshape(*hot.shape, *([1] * (old.ndim - 2))),
                                         new[:, None], old)
        rec = EpisodeRecords(put(rec.sums, c_sum), put(rec.settled, c_set),
                             put(rec.steps, c_n), put(rec.settled_steps, c_nset),
                             put(rec.returns, c_ret),
                             put(rec.terminated, s.terminated.astype(jnp.float32)),
                             put(rec.valid, jnp.ones((b,), jnp.float32)))
        keep = 1.0 - done.astype(jnp.float32)
        cur = (c_sum * keep[:, None], c_set * keep[:, None], c_n * keep, c_nset * keep,
               c_ret * keep)
        count = count + done.astype(jnp.int32)
        if report is not None:
            jax.lax.cond((t + 1) % report_every == 0,
                         lambda: jax.debug.callback(report, t + 1, limit, jnp.min(count)),
                         lambda: None)
        return t + 1, s, cur, rec, count

    _, _, _, rec, _ = jax.lax.while_loop(cond, body, (jnp.zeros((), jnp.int32), s0, cur0,
                                                      rec0, count0))
    return rec


def seed_params(params: Any, seeds: int, s: int) -> Any:
    """Seed ``s``'s parameters of a tree with a leading seed axis (``seeds > 1``)."""
    return jax.tree.map(lambda x: x[s], params) if seeds > 1 else params


PRECOMPILE_EVAL_ENV = "SYMMRL_EVAL_PRECOMPILE"
"""``1`` / ``0`` forces `precompile_eval` on / off (tests; a CPU with many cores)."""


def precompile_eval(platform: str) -> bool:
    """Whether the evaluation's conditions compile in threads side by side (in training,
    also beside the training program; in `symmrl.eval`, before the first runs): on an
    accelerator, whose host cores are idle while XLA compiles (door: 4 conditions and the
    training program at once); not on a CPU, where they share the cores that
    training compiles and runs on (2-core CPU, door, 16 envs, no compile cache: the first
    evaluation was done 289 s after the start with it, 290 s without).
    `PRECOMPILE_EVAL_ENV` overrides it."""
    forced = os.environ.get(PRECOMPILE_EVAL_ENV)
    if forced in ("0", "1"):
        return forced == "1"
    return platform != "cpu"


def evaluate_protocol(protocol: EvalProtocol, make_env: Callable[[Mapping[str, Any]], Any],
                      policy: Callable, params: Any, *, settings: Any = None,
                      run: Mapping[str, Any] | None = None, seeds: int = 1, episodes: int = 10,
                      discard: int = 1, seed: int = 0,
                      progress: Callable[[str], None] | None = None,
                      step_progress: Callable[[str], None] | None = None,
                      compiled: dict | None = None, ends: bool = False) -> dict[str, Any]:
    """Evaluates every condition of ``protocol`` for every seed.

    Args:
      make_env: ``condition overrides -> VecEnv`` for one condition (the run's own
        overrides already applied; its num_envs is the batch).
      settings: the protocol's settings (default: its defaults).
      run: the run's task overrides (the protocol's conditions may depend on them).
      policy: ``(params, obs) -> (mean, log_std)``; ``params`` has a leading seed axis when
        ``seeds > 1``.
      episodes, discard: per env (see `collect`).
      seed: seed ``s`` of the policy runs with env key ``PRNGKey(seed + s)``.
      progress: called with one line per finished condition and seed.
      step_progress: called with a line every 500 steps from inside each condition's
        rollout (``"left: step 1000 of 11000, every env past 1 of 11 episodes"``).
      compiled: a dict to cache the jitted collectors in (reused across calls).
      ends: also report, per condition, the mean over its episodes of each of the env's
        ``end/`` metrics (how they ended; the module docstring).

    Returns:
      ``{"per_seed": {row: [metrics per seed]}, "summary": {row: {metric: {mean, std,
      n}}}}``, one row per condition, one per mirror pair (`EvalProtocol.rsi_row`) and
      those of the protocol's ``combine``.
    """
    settings = protocol.settings() if settings is None else settings
    compiled = {} if compiled is None else compiled
    idx = {k: i for i, k in enumerate(protocol.metrics)}
    per: dict[str, list[dict[str, float]]] = {}
    for name, overrides in protocol.conditions(settings, run or {}).items():
        c = _collector(protocol, make_env, policy, name, overrides, settings, episodes,
                       discard, step_progress, compiled, ends)
        per[name] = []
        for s in range(seeds):
            rec = jax.device_get(c.fn(seed_params(params, seeds, s),
                                      jax.random.PRNGKey(seed + s)))
            out = protocol.reduce(settings, rec, idx, c.dt)
            sums = np.asarray(rec.sums, np.float64)
            out.update({k: mean_over_episodes(rec, sums[..., len(idx) + i])
                        for i, k in enumerate(c.ends)})
            per[name].append(out)
            if progress is not None:
                shown = ", ".join(f"{k} {v:.4g}" for k, v in out.items()
                                  if not k.startswith(EPISODE_END))
                progress(f"{name} seed {s}: {shown}")
    for a, b in protocol.mirror_pairs:  # per seed, like the conditions
        if a not in per or b not in per:  # a pair the settings leave out
            continue
        per[protocol.rsi_row(a, b)] = [{k: rsi(mb[k], ma[k]) for k in protocol.rsi_keys}
                                       for ma, mb in zip(per[a], per[b], strict=True)]
    if protocol.combine is not None:  # rows from several conditions, per seed
        conds = list(protocol.conditions(settings, run or {}))
        for s in range(seeds):
            rows = protocol.combine(settings, {n: per[n][s] for n in conds})
            for row, ms in rows.items():
                per.setdefault(row, []).append(ms)
    return {"per_seed": per, "summary": {n: _summarise(ms) for n, ms in per.items()}}


def _collector_key(name: str, settings: Any, episodes: int, discard: int,
                   progress: bool, ends: bool = False) -> tuple:
    """The key of a condition's collector in a ``compiled`` cache."""
    return (name, episodes, discard, settle_seconds(settings), progress, ends)


class _Collector(NamedTuple):
    """A condition's jitted (or compiled) `collect`: its env's ``dt`` and the ``end/``
    metrics it sums after the protocol's (empty without ``ends``)."""

    dt: float
    fn: Any
    ends: tuple[str, ...]


def _end_metric_names(env: Any) -> tuple[str, ...]:
    """The ``end/`` metrics of a (batched) env, sorted (from the shapes of its reset)."""
    shapes = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    return tuple(sorted(k for k in shapes.metrics if k.startswith(EPISODE_END)))


def _collector(protocol: EvalProtocol, make_env: Callable, policy: Callable, name: str,
               overrides: Mapping[str, Any], settings: Any, episodes: int, discard: int,
               step_progress: Callable[[str], None] | None, compiled: dict,
               ends: bool = False) -> _Collector:
    """A condition's env and collector, built once and kept in ``compiled``
    (`precompile_protocol` swaps in the compiled executable)."""
    settle = settle_seconds(settings)
    ck = _collector_key(name, settings, episodes, discard, step_progress is not None, ends)
    if ck not in compiled:
        env = make_env(overrides)
        dt = float(getattr(env.unwrapped, "dt", 1.0))
        steps = int(round(settle / dt)) if dt > 0 else 0
        report = None if step_progress is None else _step_reporter(
            step_progress, name, discard + episodes)
        extra = _end_metric_names(env) if ends else ()
        names = (*protocol.metrics, *extra)
        compiled[ck] = _Collector(dt, jax.jit(
            lambda p, k, env=env, steps=steps, report=report:
            collect(env, policy, p, k, metrics=names, episodes=episodes, discard=discard,
                    settle_steps=steps, report=report)), extra)
    return compiled[ck]


def precompile_protocol(protocol: EvalProtocol, make_env: Callable, policy: Callable,
                        params: Any, *, settings: Any = None,
                        run: Mapping[str, Any] | None = None, episodes: int = 10,
                        discard: int = 1, step_progress: Callable[[str], None] | None = None,
                        compiled: dict, ends: bool = False) -> None:
    """Compiles every condition's collector ahead of its first `evaluate_protocol` call
    with the same arguments (``step_progress`` and ``ends`` included), into ``compiled``.
    ``params``: one seed's parameters, or their ``jax.ShapeDtypeStruct`` s (only shapes
    and dtypes are used). Each condition compiles in its own thread: XLA
    compiles one program on one core, and the conditions' programs are independent."""
    settings = protocol.settings() if settings is None else settings
    key = jax.ShapeDtypeStruct((2,), jnp.uint32)  # jax.random.PRNGKey's
    jobs = []
    for name, overrides in protocol.conditions(settings, run or {}).items():
        c = _collector(protocol, make_env, policy, name, overrides, settings, episodes,
                       discard, step_progress, compiled, ends)
        if isinstance(c.fn, jax.stages.Compiled):
            continue
        jobs.append((name, c, c.fn.lower(params, key)))  # tracing holds the GIL: in turn
    running = [(name, c, Background(lowered.compile, name=f"symmrl-eval-compile-{name}"))
               for name, c, lowered in jobs]
    for name, c, job in running:
        compiled[_collector_key(name, settings, episodes, discard, step_progress is not None,
                                ends)] = c._replace(fn=job.result())


def _step_reporter(line: Callable[[str], None], name: str, total: int) -> Callable:
    def report(t, limit, done):
        line(f"{name}: step {int(t)} of at most {int(limit)}, every env past {int(done)} "
             f"of {total} episodes")
    return report


def _summarise(ms: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    out = {}
    for k in ms[0]:
        a = np.asarray([m[k] for m in ms], np.float64)
        ok = np.isfinite(a)
        out[k] = {"mean": float(a[ok].mean()) if ok.any() else math.nan,
                  "std": float(a[ok].std()) if ok.any() else math.nan, "n": int(ok.sum())}
    return out


class TrainEvaluator:
    """Evaluation during training: every ``every`` updates, a small deterministic run of
    the task's protocol (e.g. 512 envs × 1 episode per condition) on the current
    parameters, logged as ``eval/<condition>/<metric>`` per seed.

    Args:
      protocol: the task's `EvalProtocol`.
      make_env: ``overrides -> VecEnv`` (the run's task settings plus a condition's).
      policy_fn: ``obs_stats -> policy`` (`symmrl.ppo.train.Trainer.policy_fn`).
      every: updates between evaluations.
      episodes, discard: per env.
      seeds: the run's number of seeds (leading axis of params and statistics).
      run: the run's task overrides (the conditions may depend on them).
      envs: the envs per condition that ``make_env`` builds (for `describe`).
    """

    def __init__(self, protocol: EvalProtocol, make_env: Callable, policy_fn: Callable, *,
                 every: int, episodes: int = 1, discard: int = 0, seeds: int = 1,
                 run: Mapping[str, Any] | None = None, envs: int | None = None):
        self.protocol, self.make_env, self.every, self.envs = protocol, make_env, every, envs
        self.episodes, self.discard, self.seeds = episodes, discard, seeds
        self.settings, self.run = protocol.settings(), dict(run or {})
        self.policy = lambda p, obs: policy_fn(p[1])(p[0], obs)
        self._compiled: dict = {}
        names = protocol.metric_names(self.settings, self.run)
        self.names = tuple(f"eval/{k}" for k in names)
        # the names printed at each evaluation (`EvalProtocol.headline`)
        self.shown = tuple(f"eval/{k}" for k in protocol.shown(names))

    @property
    def first(self) -> bool:
        """Whether no evaluation has run yet (the next one compiles its rollouts)."""
        return not self._compiled

    def describe(self) -> str:
        """What one evaluation runs, e.g. ``"2 conditions (left, right) x 64 envs x 1
        episode, deterministic"``."""
        conds = list(self.protocol.conditions(self.settings, self.run))
        per = f" x {self.envs} envs" if self.envs else ""
        eps = self.discard + self.episodes
        return (f"{len(conds)} condition{'s' * (len(conds) != 1)} ({', '.join(conds)}){per} "
                f"x {eps} episode{'s' * (eps != 1)}, deterministic")

    def due(self, before: int, after: int) -> bool:
        """Whether an evaluation falls in updates ``before + 1 .. after``."""
        return self.every > 0 and after // self.every > before // self.every

    def precompile(self, params: Any, obs_stats: Any) -> None:
        """Compiles every condition's rollout for parameters shaped like these (arrays or
        ``jax.ShapeDtypeStruct`` s, with the seed axis when ``seeds > 1``), so that the
        first evaluation only runs. `symmrl.train` calls it in a thread while the
        training program compiles."""
        one = lambda x: jax.ShapeDtypeStruct(x.shape[1:] if self.seeds > 1 else x.shape,
                                             x.dtype)
        precompile_protocol(self.protocol, self.make_env, self.policy,
                            jax.tree.map(one, (params, obs_stats)), settings=self.settings,
                            run=self.run, episodes=self.episodes, discard=self.discard,
                            compiled=self._compiled)

    def forget_compiled(self) -> None:
        """Drops the compiled rollouts (the next evaluation builds them again)."""
        self._compiled.clear()

    def __call__(self, params: Any, obs_stats: Any) -> dict[str, np.ndarray]:
        """``{"eval/<condition>/<metric>": [seeds]}`` for the given parameters."""
        res = evaluate_protocol(self.protocol, self.make_env, self.policy,
                                (jax.device_get(params), jax.device_get(obs_stats)),
                                settings=self.settings, run=self.run, seeds=self.seeds,
                                episodes=self.episodes, discard=self.discard,
                                compiled=self._compiled)
        return {f"eval/{row}/{k}": np.asarray([m[k] for m in ms], np.float64)
                for row, ms in res["per_seed"].items() for k in ms[0]}

