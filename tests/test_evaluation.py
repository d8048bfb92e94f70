"""The on-device evaluation (symmrl.evaluation.collect) against hand-worked episodes, and
stand_turn's protocol reducer."""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symmrl.envs import stand_turn_eval
from symmrl.envs.protocol import EpisodeRecords, EvalProtocol, rsi
from symmrl.evaluation import TrainEvaluator, collect, evaluate_protocol


class _S(NamedTuple):
    obs: jax.Array
    t: jax.Array  # global step
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    metrics: dict
    info: dict


class Scripted:
    """A batched env replaying a table: env b at global step t emits row t of each
    column (metric "m", reward, done flags, the 1-based step in its episode)."""

    episode_length = 3
    unwrapped = type("U", (), {"dt": 1.0})()

    def __init__(self, m, reward, length, term, trunc):
        self.cols = [jnp.asarray(x, jnp.float32) for x in (m, reward, length, term, trunc)]
        self.num_envs = self.cols[0].shape[1]

    def _at(self, t, obs):
        m, r, n, te, tr = (c[t] for c in self.cols)
        return _S(obs, t, r, te, tr, {"m": m}, {"episode_length": n})

    def reset(self, key):
        s = self._at(0, jnp.zeros((self.num_envs, 1)))
        return s._replace(t=jnp.asarray(-1))

    def step(self, s, action):
        return self._at(s.t + 1, s.obs + action)


def _policy(params, obs):
    return obs * 0.0 + params, jnp.zeros(1)


# env 0: episodes of 3 steps (truncated) x3; env 1: a 2-step episode ended by termination,
# then 3-step ones
M = np.array([[9, 5], [1, 7], [3, 1], [4, 2], [2, 2], [6, 8], [1, 3], [1, 5], [1, 0], [0, 0]])
R = np.ones_like(M)
L = np.array([[1, 1], [2, 2], [3, 1], [1, 2], [2, 3], [3, 1], [1, 2], [2, 3], [3, 1], [1, 2]])
TE = np.zeros_like(M)
TE[1, 1] = 1
TR = np.zeros_like(M)
TR[[2, 5, 8], 0] = 1
TR[[4, 7], 1] = 1


def test_collect_keeps_the_counted_episodes_hand_worked():
    env = Scripted(M, R, L, TE, TR)
    rec = jax.jit(lambda k: collect(env, _policy, 0.0, k, metrics=("m",), episodes=2,
                                    discard=1, settle_steps=2))(jax.random.PRNGKey(0))
    rec = jax.device_get(rec)
    # env 0: episode 1 (steps 0-2) discarded; counted: steps 3-5 and 6-8
    np.testing.assert_allclose(rec.sums[0, :, 0], [4 + 2 + 6, 1 + 1 + 1])
    np.testing.assert_allclose(rec.settled[0, :, 0], [2 + 6, 1 + 1])  # step index >= 2
    np.testing.assert_allclose(rec.steps[0], [3, 3])
    np.testing.assert_allclose(rec.settled_steps[0], [2, 2])
    np.testing.assert_allclose(rec.terminated[0], [0, 0])
    # env 1: episode 1 = steps 0-1 (terminated) discarded; counted: 2-4 and 5-7
    np.testing.assert_allclose(rec.sums[1, :, 0], [1 + 2 + 2, 8 + 3 + 5])
    np.testing.assert_allclose(rec.returns[1], [3, 3])
    np.testing.assert_allclose(rec.valid, np.ones((2, 2)))


def test_collect_reports_progress_from_inside_the_loop_and_keeps_its_records():
    env = Scripted(M, R, L, TE, TR)
    calls = []
    run = lambda report: jax.device_get(jax.jit(lambda k: collect(
        env, _policy, 0.0, k, metrics=("m",), episodes=2, discard=1, report=report,
        report_every=2))(jax.random.PRNGKey(0)))
    plain = run(None)
    reported = run(lambda t, limit, done: calls.append((int(t), int(limit), int(done))))
    jax.effects_barrier()
    for a, b in zip(plain, reported, strict=True):
        np.testing.assert_array_equal(a, b)
    # the loop runs 9 steps (env 0's episodes end at steps 3, 6, 9; env 1's at 2, 5, 8);
    # after steps 2, 4, 6, 8 the fewest finished are env 0's 0, 1, 2, 2
    assert sorted(calls) == [(2, 9, 0), (4, 9, 1), (6, 9, 2), (8, 9, 2)]


def test_collect_stops_at_the_step_cap_with_invalid_slots():
    env = Scripted(M, R, L, TE, TR)
    rec = jax.device_get(collect(env, _policy, 0.0, jax.random.PRNGKey(0), metrics=("m",),
                                 episodes=3, discard=0, max_steps=5))
    np.testing.assert_allclose(rec.valid[0], [1, 0, 0])  # only steps 0-2 completed
    np.testing.assert_allclose(rec.valid[1], [1, 1, 0])
    np.testing.assert_allclose(rec.terminated[1], [1, 0, 0])


def test_evaluate_protocol_reduces_conditions_and_rsi():
    env = Scripted(M, R, L, TE, TR)

    def reduce(settings, rec, idx, dt):
        return {"m": float(np.asarray(rec.sums)[..., idx["m"]].mean())}

    proto = EvalProtocol(conditions=lambda settings, run: {"a": {}, "b": {}}, metrics=("m",),
                         reduce=reduce, mirror_pairs=(("a", "b"),), rsi_keys=("m",))
    assert proto.metric_names() == ("a/m", "b/m", "rsi/m")
    lines = []
    res = evaluate_protocol(proto, lambda cond: env, _policy, jnp.zeros(2), seeds=2,
                            episodes=2, discard=1, progress=lines.append)
    assert len(lines) == 4 and res["summary"]["a"]["m"]["n"] == 2
    np.testing.assert_allclose(res["summary"]["a"]["m"]["mean"], (12 + 3 + 5 + 16) / 4)
    assert res["summary"]["rsi"]["m"]["mean"] == 0.0
    np.testing.assert_allclose(rsi(0.3, 0.2), 0.4)


def test_ends_report_how_the_counted_episodes_ended():
    """With ``ends``, each condition gets the mean over its counted episodes of the env's
    ``end/`` metrics (set at an episode's last step), beside the protocol's own; the
    protocol's numbers do not change and the table shows the nonzero ones apart."""
    from symmrl.eval import format_table

    ended = np.zeros_like(M)
    ended[4, 1] = 1  # the last step of env 1's first counted episode (steps 2-4)
    ended[1, 1] = 1  # its discarded first episode: not counted

    class WithEnds(Scripted):
        def _at(self, t, obs):
            s = super()._at(t, obs)
            return s._replace(metrics={**s.metrics, "end/terminated_by/x": e[t]})

    e = jnp.asarray(ended, jnp.float32)
    env = WithEnds(M, R, L, TE, TR)

    def reduce(settings, rec, idx, dt):
        return {"m": float(np.asarray(rec.sums)[..., idx["m"]].mean())}

    proto = EvalProtocol(conditions=lambda settings, run: {"a": {}}, metrics=("m",),
                         reduce=reduce, mirror_pairs=(), rsi_keys=("m",))
    run = lambda ends: evaluate_protocol(proto, lambda cond: env, _policy, jnp.zeros(1),
                                         episodes=2, discard=1, ends=ends)["summary"]["a"]
    plain, with_ends = run(False), run(True)
    assert set(plain) == {"m"} and set(with_ends) == {"m", "end/terminated_by/x"}
    assert with_ends["m"] == plain["m"]
    assert with_ends["end/terminated_by/x"]["mean"] == 0.25  # 1 of 2 envs x 2 episodes
    table = format_table({"task": "t", "variant": "v", "seeds": 1,
                          "summary": {"a": with_ends}})
    assert table.splitlines()[1:] == ["     a | m 9", "         ended: terminated_by/x 0.25"]


def test_stand_turn_reduce_hand_worked():
    # one env, two episodes: 3 steps (heading error 9, 1, 3; settled from step 2: 1, 3)
    # and 2 steps ended by a fall (settled: step 2 only)
    names = stand_turn_eval.METRICS
    idx = {k: i for i, k in enumerate(names)}
    sums = np.zeros((1, 2, len(names)))
    settled = np.zeros((1, 2, len(names)))
    sums[0, :, idx["eval/heading_error"]] = [13, 6]
    settled[0, :, idx["eval/heading_error"]] = [4, 4]
    sums[0, :, idx["eval/pos_power"]] = [4, 6]
    sums[0, :, idx["eval/speed_xy"]] = [2, 3]
    sums[0, :, idx["eval/upright"]] = [3, 1]
    rec = EpisodeRecords(
        sums, settled, np.array([[3.0, 2.0]]), np.array([[2.0, 1.0]]), np.zeros((1, 2)),
        np.array([[0.0, 1.0]]), np.ones((1, 2)))
    s = stand_turn_eval.StandTurnEval()
    m = stand_turn_eval.reduce(s, rec, idx, 0.02)
    np.testing.assert_allclose(m["heading_error"], (2.0 + 4.0) / 2)
    np.testing.assert_allclose(m["heading_error_all"], (13 / 3 + 3.0) / 2)
    np.testing.assert_allclose(m["cot"], 2.0)
    np.testing.assert_allclose(m["upright_frac"], (1.0 + 0.5) / 2)
    np.testing.assert_allclose(m["terminated_frac"], 0.5)
    assert m["episodes"] == 2
    none = rec._replace(settled_steps=np.zeros((1, 2)))
    assert math.isnan(stand_turn_eval.reduce(s, none, idx, 0.02)["heading_error"])


def test_stand_turn_protocol_mirrors_the_start_phase():
    p, s = stand_turn_eval.PROTOCOL, stand_turn_eval.StandTurnEval()
    cond = p.conditions(s, {})
    assert cond["left"] == {"eval_turn": math.pi / 2}
    assert cond["right"] == {"eval_turn": -math.pi / 2, "init_clock": 0.5}
    assert p.conditions(s, {"init_clock": 0.75})["right"]["init_clock"] == 0.25
    no = stand_turn_eval.StandTurnEval(mirrored_start=False)
    assert "init_clock" not in p.conditions(no, {})["right"]
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        collect(Scripted(M, R, L, TE, TR), _policy, 0.0, jax.random.PRNGKey(0),
                metrics=("m",), episodes=0)



def test_rsi_edge_cases():
    assert rsi(0.0, 0.0) == 0.0
    assert math.isnan(rsi(float("nan"), 1.0))


def test_precompiled_evaluation_gives_the_same_numbers():
    """`TrainEvaluator.precompile` (what training runs beside its own compile) compiles
    each condition from shapes alone, for two seeds (the seed axis stripped), and the
    evaluation then gives exactly the numbers of the lazily compiled one."""
    import dataclasses

    from symmrl.envs import make, registry
    from symmrl.ppo.config import PPOConfig
    from symmrl.ppo.train import Trainer

    proto = dataclasses.replace(registry.protocol("probe"),
                                conditions=lambda s, run: {"a": {}, "b": {"episode_length": 30}})
    cfg = PPOConfig(num_envs=8, num_steps=4, num_minibatches=2, num_epochs=1,
                    actor_hidden=(8,), critic_hidden=(8,))
    trainer = Trainer(make("probe", num_envs=8), cfg, "ppo")
    state = trainer.init_seeds(0, 2)
    make_env = lambda cond: make("probe", num_envs=4, **cond)
    new = lambda: TrainEvaluator(proto, make_env, trainer.policy_fn, every=1, seeds=2, envs=4)
    lazy, pre = new(), new()
    shapes = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype),
                          (state.params, state.obs_stats))
    pre.precompile(*shapes)
    assert not pre.first and len(pre._compiled) == 2
    assert all(isinstance(c.fn, jax.stages.Compiled) for c in pre._compiled.values())
    want, got = lazy(state.params, state.obs_stats), pre(state.params, state.obs_stats)
    assert set(got) == set(want) and "eval/b/return" in got
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    assert not np.array_equal(got["eval/a/return"], got["eval/b/return"])  # 50 vs 30 steps


def test_training_with_the_evaluation_precompiled_logs_the_same(tmp_path, monkeypatch, capsys):
    """`--eval-every` runs the protocol during training; its columns are in metrics.csv
    from the first row, filled on the evaluated updates only (the first host call, then
    every 2 updates). With the evaluation compiled beside the training program (the
    default on a GPU; forced here), a run's metrics.csv is the same as with the lazy
    compile."""
    from symmrl import evaluation, train

    runs = {}
    for flag in ("0", "1"):
        monkeypatch.setenv(evaluation.PRECOMPILE_EVAL_ENV, flag)
        argv = ["--task", "probe", "--variant", "ppo", "--config", "configs/probe.yaml",
                "--total-steps", str(64 * 24 * 3), "--out", str(tmp_path), "--name", flag,
                "--no-progress", "--updates-per-call", "1", "--eval-every", "2",
                "--eval-envs", "8", "--checkpoint-every", "0", "--compile-cache", ""]
        assert train.main(argv) == 0
        out = capsys.readouterr().out
        assert ("evaluation compiled (1 condition (all) x 8 envs" in out) == (flag == "1"), out
        text = (tmp_path / flag / "metrics.csv").read_text().splitlines()
        fields = text[0].split(",")
        keep = [i for i, f in enumerate(fields) if f.startswith(("eval/", "episode/"))]
        runs[flag] = [{fields[i]: row.split(",")[i] for i in keep} for row in text[1:]]
    assert runs["0"] == runs["1"]
    assert [r["eval/all/return"] != "" for r in runs["1"]] == [True, True, False]
    assert float(runs["1"][1]["eval/all/return"]) > 0


def test_every_headline_names_a_metric_of_its_protocol():
    """A task's `EvalProtocol.headline` (what training prints at each evaluation) names
    metrics its evaluation gives: a typo would silently print nothing."""
    from symmrl.envs import registry

    for task in registry.names():
        proto = registry.protocol(task)
        names = proto.metric_names()
        missing = [h for h in proto.headline if h not in names]
        assert not missing, f"{task}: headline {missing} not in {names}"
        assert proto.shown(names), f"{task}: nothing would be printed"
    door = registry.protocol("door")
    assert door.shown(["left/sr", "summary/mean_sr", "left/base_x"]) == ("left/sr",
                                                                         "summary/mean_sr")
    assert registry.protocol("probe").shown(["all/return", "all/episodes"]) == ("all/return",)


def test_logger_prints_the_shown_evaluation_metrics_only(tmp_path):
    from symmrl.ppo.logging import RunLogger

    lines = []
    log = RunLogger(str(tmp_path), total_updates=2, steps_per_update=10, seeds=1,
                    progress=False, extra_fields=("eval/a/x", "eval/a/y"),
                    extra_shown=("eval/a/y",))
    log.write = lines.append
    log.log_updates(0, {"episode/return": np.array([1.0])},
                    {"eval/a/x": np.array([3.0]), "eval/a/y": np.array([4.0])})
    log.close()
    assert lines[-1] == "eval at update 1: a/y 4"


def test_the_evaluation_time_is_shown_and_left_out_of_sps(tmp_path):
    """An update whose call also ran the evaluation: ``sps`` counts the training call
    alone (it once counted the evaluation too: 12 steps/s for dribble's first call on a
    CPU, whose evaluation took 8 minutes), and the eval line says how long it took."""
    import csv

    from symmrl.ppo.logging import RunLogger

    times = iter([0.0, 12.0, 14.0])  # start; 2 s of training + 10 s of evaluation; 2 s
    lines = []
    log = RunLogger(str(tmp_path), total_updates=2, steps_per_update=100, seeds=1,
                    progress=False, clock=lambda: next(times), extra_fields=("eval/a/y",))
    log.write = lines.append
    log.log_updates(0, {"episode/return": np.array([1.0])}, {"eval/a/y": np.array([4.0])},
                    extra_seconds=10.0)
    log.log_updates(1, {"episode/return": np.array([1.0])})
    log.close()
    assert "eval at update 1 (10.0 s): a/y 4" in lines, lines
    with open(tmp_path / "metrics.csv") as f:
        sps = [float(r["sps"]) for r in csv.DictReader(f)]
    assert sps == [50.0, 50.0]  # 100 steps in 2 s each, the evaluation's 10 s left out


def test_the_train_evaluator_says_what_it_runs():
    from symmrl.envs import make, registry
    from symmrl.evaluation import TrainEvaluator

    ev = TrainEvaluator(registry.protocol("door"), lambda cond: make("door", num_envs=4, **cond),
                        lambda stats: None, every=10, envs=4)
    text = ev.describe()
    conds = list(registry.protocol("door").conditions(ev.settings, {}))
    assert text == (f"{len(conds)} conditions ({', '.join(conds)}) x 4 envs x 1 episode, "
                    "deterministic"), text
    assert ev.first
