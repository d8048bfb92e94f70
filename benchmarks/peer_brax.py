"""brax's PPO next to symmrl's ppo variant on stand_turn: throughput and learning curves.

One process, one device, the same env and the same number of env steps: brax
(``brax.training.agents.ppo.train``, the installed brax) trains on symmrl's stand_turn
through `symmrl.envs.brax_env.BraxEnv`, symmrl trains its ``ppo`` variant (MLP
actor-critic) with the program ``python -m symmrl.train`` runs
(`symmrl.ppo.parallel.sharded_loop`). Each does ``--updates-per-call`` PPO updates per
host call (brax: one ``training_epoch``, ``num_evals = calls + 1``, ``run_evals=False``)
and prints a row after each call; then both final policies get the same deterministic
evaluation, and a JSON with everything is written to ``--out``.

  python benchmarks/peer_brax.py --steps 40000000        # H100: about 8 min (estimated)
  python benchmarks/peer_brax.py --tiny                  # CPU smoke run (32 envs, small nets)

Columns. ``wall s``: since the trainer's start (env built, state initialised, compiled,
trained), at the end of each host call. ``compile s``: the time JAX spent tracing,
lowering and compiling programs during that (the union of the spans of JAX's compile
events, `jax.monitoring`; nested traces count once). ``steps/s end to end``: env steps /
wall s; ``after compile``: env steps / (wall s - compile s); ``call steps/s``: one call's
env steps / its wall time. The ratio printed at the end is symmrl / brax of each (the
issue's target: >= 1.2 after compile). Learning curves: symmrl's ``episode/return``
(the mean return of the episodes that ended in an update; rows: weighted by episode
count over the call's updates); brax's ``episode/sum_reward`` from its training-metrics
logger (``log_training_metrics=True``: the mean over the last 100 episodes that ended,
brought to the host by a callback each update; ``BraxEnv(episode_sums=())`` keeps that
to return and length). The final evaluation is the task's protocol
(`symmrl.evaluation.evaluate_protocol`; stand_turn: left and right pi/2 turns, mean
action) with ``--eval-envs`` envs x 1 episode per condition and the same env keys for
both trainers: one compiled program per condition serves both (``lax.switch``).
JAX's persistent compile cache stays off unless the environment turns it on.

Settings: symmrl trains ``configs/stand_turn.yaml``'s PPOConfig; brax gets the same
value wherever it has the setting (`brax_settings`): num_envs; unroll_length =
num_steps 24; num_updates_per_batch = num_epochs 5; num_minibatches 4 with batch_size =
num_envs / 4 sequences (the same num_envs * 24 / 4 samples per minibatch); learning rate
1e-4, fixed; entropy_cost 0.01; clipping_epsilon 0.2; clipping_epsilon_value 0.2 (the
clipped value loss); vf_loss_coefficient 2.0 (brax halves its value loss, symmrl does
not: value_coef 1.0); discounting 0.99; gae_lambda 0.95; reward_scaling 1;
normalize_observations; normalize_advantage; max_grad_norm 1.0 (global norm); Adam eps
1e-8; actor obs ``state``, critic obs ``privileged_state``; [512, 256, 128] ELU for
both nets with lecun-normal kernels and zero biases; an unsquashed Gaussian
(distribution_type normal) with a state-independent std, parameterised by its log,
initially 0.5. What brax cannot match (its closest setting is used; `differences`):

| setting | symmrl | brax |
|---|---|---|
| dual clip | 3.0 | none (brax has no dual clip) |
| minibatch shuffle | single transitions; one permutation per update, shared by all epochs | whole unrolls of 24 steps; a new permutation per epoch |
| GAE and value targets | once per update, with the rollout's values | in every minibatch, with the current critic |
| advantage normalisation | over the whole rollout | per minibatch |
| time-limit steps | bootstrapped with V(final obs) | advantage 0 (truncation mask) |
| observation normaliser | mirror-symmetric running mean / std, clipped to +-10, updated after the update | running mean / std, unclipped, updated before the SGD epochs |
| first episodes | random elapsed steps (random_episode_start) | all start at step 0 |
| critic in the rollout | once after the scan, on [2T, N] | every step (old values for the value clip) |
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import sys
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from symmrl import assets
from symmrl.cli import parse_overrides
from symmrl.config import merge_overrides
from symmrl.ppo.config import PPOConfig, TrainConfig, to_dict

TASK = "stand_turn"
TRAINERS = ("brax", "symmrl")
GPU_STEPS = 40_000_000
"""The default budget per trainer: both trainers and the evaluation in about 8 min on an
H100 (symmrl's ppo: about 0.5M steps/s on stand_turn there)."""
TINY = {"num_envs": 32, "updates": 6, "updates_per_call": 2, "hidden": (32, 32),
        "eval_envs": 8, "env": {"episode_length": 50}}
"""--tiny: a CPU smoke run (50-step episodes, so some end within its 144 steps per env)."""
COMPILE_EVENTS = ("/jax/core/compile/jaxpr_trace_duration",
                  "/jax/core/compile/jaxpr_to_mlir_module_duration",
                  "/jax/core/compile/backend_compile_duration")


class CompileClock:
    """Seconds JAX spends compiling while `active`: the union of its compile events' spans."""

    def __init__(self):
        self.spans: list[tuple[float, float]] = []
        self.active = False
        jax.monitoring.register_event_time_span_listener(self._on_span)

    def _on_span(self, event: str, start: float, end: float, **_):
        if self.active and event in COMPILE_EVENTS:
            self.spans.append((start, end))

    def start(self) -> None:
        self.spans, self.active = [], True

    def seconds(self) -> float:
        total, reach = 0.0, -math.inf
        for a, b in sorted(self.spans):
            if b > reach:
                total += b - max(a, reach)
                reach = b
        return total


# ----------------------------------------------------------------------------- settings


def preset() -> TrainConfig:
    """configs/stand_turn.yaml."""
    from symmrl.train import load_yaml_config

    return load_yaml_config(assets.preset(TASK))


def symmrl_config(args: argparse.Namespace) -> TrainConfig:
    """The preset with the run's envs, seed, task overrides and budget (whole host calls)."""
    cfg = preset()
    ppo = dataclasses.replace(cfg.ppo, num_envs=args.num_envs)
    if args.tiny:
        ppo = dataclasses.replace(ppo, actor_hidden=TINY["hidden"], critic_hidden=TINY["hidden"])
    batch, k = ppo.batch_size, args.updates_per_call
    calls = max(1, round(args.steps / (batch * k)))
    return dataclasses.replace(cfg, ppo=ppo, seed=args.seed, total_steps=calls * k * batch,
                               updates_per_call=k,
                               env=merge_overrides(cfg.env_overrides, args.env))


def check_mappable(ppo: PPOConfig) -> None:
    """Raises ValueError for a preset setting `brax_settings` has no brax counterpart for."""
    want = {"lr_schedule": "fixed", "std_param": "log", "weight_init": "lecun",
            "actor_out_scale": 1.0, "adaptation_hidden": (), "adam_eps": 1e-8}
    bad = [f"{k}={getattr(ppo, k)!r} (mapped: {v!r})" for k, v in want.items()
           if getattr(ppo, k) != v]
    if ppo.num_envs % ppo.num_minibatches:
        bad.append(f"num_envs={ppo.num_envs} (brax needs a multiple of num_minibatches="
                   f"{ppo.num_minibatches})")
    if bad:
        raise ValueError("peer_brax cannot give brax these settings: "
                         + "; ".join(bad))


def brax_settings(ppo: PPOConfig, updates: int, per_call: int, episode_length: int,
                  seed: int) -> tuple[dict, dict]:
    """``(ppo.train keyword arguments, make_ppo_networks keyword arguments)`` for ``ppo``."""
    from flax import linen

    check_mappable(ppo)
    act = {"elu": linen.elu, "relu": linen.relu, "tanh": linen.tanh, "silu": linen.silu}
    nets = dict(policy_hidden_layer_sizes=ppo.actor_hidden,
                value_hidden_layer_sizes=ppo.critic_hidden, activation=act[ppo.activation],
                policy_obs_key="state", value_obs_key="privileged_state",
                distribution_type="normal", noise_std_type="log", init_noise_std=ppo.init_std,
                state_dependent_std=False,
                policy_network_kernel_init_fn=jax.nn.initializers.lecun_normal,
                value_network_kernel_init_fn=jax.nn.initializers.lecun_normal)
    train = dict(num_timesteps=updates * ppo.batch_size, num_envs=ppo.num_envs,
                 unroll_length=ppo.num_steps, batch_size=ppo.num_envs // ppo.num_minibatches,
                 num_minibatches=ppo.num_minibatches, num_updates_per_batch=ppo.num_epochs,
                 learning_rate=ppo.learning_rate, learning_rate_schedule=None,
                 entropy_cost=ppo.entropy_coef, clipping_epsilon=ppo.clip_eps,
                 clipping_epsilon_value=ppo.clip_eps if ppo.clip_value_loss else None,
                 vf_loss_coefficient=2.0 * ppo.value_coef, discounting=ppo.gamma,
                 gae_lambda=ppo.gae_lambda, reward_scaling=1.0,
                 normalize_observations=ppo.normalize_obs, normalize_advantage=True,
                 max_grad_norm=ppo.max_grad_global_norm, wrap_env=False,
                 max_devices_per_host=1, episode_length=episode_length,
                 # a training epoch per host call; the evaluator brax builds anyway resets
                 # num_eval_envs envs once and is not run
                 num_evals=updates // per_call + 1, run_evals=False, num_eval_envs=8,
                 log_training_metrics=True, training_metrics_steps=ppo.batch_size, seed=seed)
    return train, nets


def differences(ppo: PPOConfig) -> list[tuple[str, str, str]]:
    """``(setting, symmrl, brax)`` for what brax cannot match (the docstring's table)."""
    shuffle = {"update": "one permutation per update, shared by all epochs",
               "epoch": "a new permutation per epoch"}[ppo.permutation]
    rows = [
        ("dual clip", str(ppo.dual_clip), "none (brax has no dual clip)"),
        ("minibatch shuffle", f"single transitions; {shuffle}",
         f"whole unrolls of {ppo.num_steps} steps; a new permutation per epoch"),
        ("GAE and value targets", "once per update, with the rollout's values",
         "in every minibatch, with the current critic"),
        ("advantage normalisation", "over the whole rollout", "per minibatch"),
        ("time-limit steps", "bootstrapped with V(final obs)", "advantage 0 (truncation mask)"),
        ("observation normaliser", f"mirror-symmetric running mean / std, clipped to "
         f"+-{ppo.obs_clip:g}, updated after the update",
         "running mean / std, unclipped, updated before the SGD epochs"),
        ("first episodes", "random elapsed steps (random_episode_start)"
         if ppo.random_episode_start else "all start at step 0", "all start at step 0"),
        ("critic in the rollout", "once after the scan, on [2T, N]",
         "every step (old values for the value clip)"),
    ]
    return [r for r in rows if r[1] != r[2]]


# ----------------------------------------------------------------------------- trainers


def _row(log: dict, steps: int, t0: float, call_s: float, call_steps: int, ret, length):
    row = {"steps": int(steps), "wall_s": time.monotonic() - t0,
           "call_steps_per_s": call_steps / max(call_s, 1e-9), "return": ret, "length": length}
    if not log["rows"]:
        print("\n| trainer | env steps | wall s | call steps/s | episode return | episode length "
              "|\n|---|---|---|---|---|---|")
    log["rows"].append(row)
    print(f"| {log['name']} | {steps:,} | {row['wall_s']:.1f} | {row['call_steps_per_s']:,.0f}"
          f" | {_fmt(ret)} | {_fmt(length)} |", flush=True)


def _finish(log: dict, t0: float, steps: int, clock: CompileClock, params) -> None:
    from symmrl.envs.wrappers import all_finite

    wall, comp = time.monotonic() - t0, clock.seconds()
    clock.active = False
    log.update(steps=int(steps), wall_s=wall, compile_s=comp,
               steps_per_s_end_to_end=steps / wall,
               steps_per_s_after_compile=steps / max(wall - comp, 1e-9),
               params_finite=bool(all_finite(params)))
    print(f"{log['name']}: {steps:,} steps in {wall:.1f} s, compile {comp:.1f} s: "
          f"{log['steps_per_s_end_to_end']:,.0f} steps/s end to end, "
          f"{log['steps_per_s_after_compile']:,.0f} after compile", flush=True)


def run_symmrl(cfg: TrainConfig, clock: CompileClock) -> tuple[dict, tuple]:
    """Trains symmrl's ppo variant; ``(log, (policy, params))`` of the final policy."""
    from symmrl.ppo import parallel
    from symmrl.train import build

    log: dict = {"name": "symmrl", "rows": [], "curve": []}
    t0 = time.monotonic()
    clock.start()
    _, trainer = build(cfg)
    mesh = parallel.make_mesh(1)
    state = parallel.shard_state(trainer.init_seeds(cfg.seed, 1), mesh)
    k, batch = cfg.updates_per_call, cfg.ppo.batch_size
    step = parallel.sharded_loop(trainer, k, mesh, state).lower(state, np.int32(1)).compile()
    u = 0
    while u < cfg.num_updates:
        t = time.monotonic()
        state, m = step(state, np.int32(k))
        m = jax.device_get(jax.block_until_ready(m))
        call_s = time.monotonic() - t
        ret, length, n = (np.asarray(m[f"episode/{x}"], np.float64)
                          for x in ("return", "length", "count"))
        for i in range(k):
            if n[i] > 0:
                log["curve"].append({"steps": (u + i + 1) * batch, "return": ret[i],
                                     "length": length[i]})
        u += k
        _row(log, u * batch, t0, call_s, k * batch, _weighted(ret, n), _weighted(length, n))
    params = (state.params, state.obs_stats)
    _finish(log, t0, u * batch, clock, params)
    return log, (lambda p, obs: trainer.policy_fn(p[1])(p[0], obs)[0], params)


def _weighted(x: np.ndarray, n: np.ndarray) -> float:
    """The mean of per-update means ``x`` weighted by their episode counts ``n``."""
    ok = n > 0
    return float((x[ok] * n[ok]).sum() / n[ok].sum()) if ok.any() else math.nan


def run_brax(cfg: TrainConfig, clock: CompileClock) -> tuple[dict, tuple, dict]:
    """Trains brax's PPO; ``(log, (policy, params), brax settings)``."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as brax_ppo

    from symmrl.envs import make
    from symmrl.envs.brax_env import BraxEnv  # also JAX's device_put_replicated (brax#671)

    log: dict = {"name": "brax", "rows": [], "curve": [], "brax_sps": []}
    t0 = time.monotonic()
    clock.start()
    env = BraxEnv(make(cfg.task, **cfg.env_overrides), episode_sums=())
    train_kw, net_kw = brax_settings(cfg.ppo, cfg.num_updates, cfg.updates_per_call,
                                     env.episode_length, cfg.seed)
    last = {"return": math.nan, "length": math.nan, "t": time.monotonic(), "steps": 0}

    def progress(steps: int, metrics: dict) -> None:
        if "episode/sum_reward" in metrics:  # the training-metrics logger, every update
            last.update({"return": float(metrics["episode/sum_reward"]),
                         "length": float(metrics["episode/length"])})
            log["curve"].append({"steps": int(steps), "return": last["return"],
                                 "length": last["length"]})
        if "training/walltime" in metrics:  # the end of a training epoch (host call)
            now = time.monotonic()
            log["brax_sps"].append(float(metrics["training/sps"]))
            _row(log, steps, t0, now - last["t"], steps - last["steps"], last["return"],
                 last["length"])
            last.update(t=now, steps=steps)

    shown = {**train_kw, **{k: getattr(v, "__name__", v) for k, v in net_kw.items()}}
    print("brax ppo.train: " + ", ".join(f"{k}={v}" for k, v in shown.items()), flush=True)
    factory = functools.partial(ppo_networks.make_ppo_networks, **net_kw)
    make_policy, params, _ = brax_ppo.train(env, network_factory=factory,
                                            progress_fn=progress, **train_kw)
    _finish(log, t0, last["steps"], clock, params)

    def policy(p, obs):
        return make_policy(p, deterministic=True)({"state": obs}, None)[0]
    return log, (policy, params), shown


# ----------------------------------------------------------------------------- evaluation


def evaluate(cfg: TrainConfig, policies: dict[str, tuple], num_envs: int) -> dict:
    """The task's protocol on every final policy, the same env keys for each; one compiled
    program per condition for all (``lax.switch`` on the trainer's index)."""
    from symmrl.envs import make, protocol
    from symmrl.evaluation import evaluate_protocol

    names = list(policies)
    fns = [policies[n][0] for n in names]

    def policy(pp, obs):
        params, i = pp
        branches = [functools.partial(f, p) for f, p in zip(fns, params, strict=True)]
        return jax.lax.switch(i, branches, obs), None

    make_env = lambda cond: make(cfg.task, num_envs=num_envs,
                                 **merge_overrides(cfg.env_overrides, cond))
    params, compiled, out = tuple(policies[n][1] for n in names), {}, {}
    for i, name in enumerate(names):
        t = time.monotonic()
        res = evaluate_protocol(protocol(cfg.task), make_env, policy, (params, jnp.int32(i)),
                                run=cfg.env_overrides, episodes=1, discard=0, seed=cfg.seed,
                                compiled=compiled)
        out[name] = {"seconds": time.monotonic() - t, "envs": num_envs, "episodes": 1,
                     **{row: {k: v["mean"] for k, v in ms.items()}
                        for row, ms in res["summary"].items()}}
        print(f"evaluated {name} in {out[name]['seconds']:.1f} s", flush=True)
    return out


# ----------------------------------------------------------------------------- output


def _fmt(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.4g}"


def _plain(x):
    """JSON-safe: numpy to Python, non-finite floats to null."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.generic, float)):
        x = x.item() if isinstance(x, np.generic) else x
        return x if not isinstance(x, float) or math.isfinite(x) else None
    return x


def write(path: str, result: dict) -> None:
    with open(path, "w") as f:
        json.dump(_plain(result), f, indent=1)


def print_differences(rows: list[tuple[str, str, str]]) -> None:
    print("\nwhat brax cannot match (its closest setting is used):\n| setting | symmrl | brax |"
          "\n|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def print_eval(ev: dict) -> None:
    """One row per trainer and condition (RSI rows included), a column per metric."""
    rows = [(n, row, ms) for n, r in ev.items() for row, ms in r.items() if isinstance(ms, dict)]
    cols = list(dict.fromkeys(k for _, _, ms in rows for k in ms))
    print("\n| trainer | condition | " + " | ".join(cols) + " |\n|---|---|"
          + "---|" * len(cols))
    for n, row, ms in rows:
        print(f"| {n} | {row} | " + " | ".join(_fmt(ms[k]) if k in ms else "" for k in cols)
              + " |")
    print("eval seconds: " + ", ".join(f"{n} {r['seconds']:.1f}" for n, r in ev.items())
          + " (the first includes compiling the program both use)")


def print_summary(result: dict) -> None:
    print("\n| trainer | env steps | wall s | compile s | first call done s | steps/s end to "
          "end | steps/s after compile |\n|---|---|---|---|---|---|---|")
    for n, g in result["trainers"].items():
        print(f"| {n} | {g['steps']:,} | {g['wall_s']:.1f} | {g['compile_s']:.1f} | "
              f"{g['rows'][0]['wall_s']:.1f} | {g['steps_per_s_end_to_end']:,.0f} | "
              f"{g['steps_per_s_after_compile']:,.0f} |")
    if result.get("eval"):
        print_eval(result["eval"])
    r = result["ratio"]
    if r:
        print(f"\nsymmrl / brax steps/s: {r['after_compile']:.2f} after compile, "
              f"{r['end_to_end']:.2f} end to end (target: >= 1.2)")


# ----------------------------------------------------------------------------- main


def parse(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=None,
                   help="env steps per trainer, rounded to whole host calls (default 40M; "
                        "--tiny: 6 updates)")
    p.add_argument("--num-envs", type=int, default=None, help="default: the preset's 8192")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trainers", nargs="+", choices=TRAINERS, default=list(TRAINERS),
                   help="which to train, in this order (default: brax symmrl)")
    p.add_argument("--out", default="peer_brax.json")
    p.add_argument("--tiny", action="store_true", help="CPU smoke run: " + ", ".join(
        f"{k} {v}" for k, v in TINY.items()))
    p.add_argument("--updates-per-call", type=int, default=None,
                   help="PPO updates per host call, both trainers (default: the preset's 10)")
    p.add_argument("--eval-envs", type=int, default=None,
                   help="envs per condition of the final evaluation (default 512; 0: none)")
    p.add_argument("--env", nargs="+", default=[], metavar="KEY=VALUE",
                   help="task overrides, as train's --env")
    args = p.parse_args(argv)
    args.trainers = list(dict.fromkeys(args.trainers))
    try:
        args.env = merge_overrides(TINY["env"] if args.tiny else {}, parse_overrides(args.env))
    except ValueError as e:
        p.error(str(e))
    base = preset()
    args.num_envs = args.num_envs or (TINY["num_envs"] if args.tiny else base.ppo.num_envs)
    args.updates_per_call = args.updates_per_call or (
        TINY["updates_per_call"] if args.tiny else base.updates_per_call)
    if args.steps is None:
        args.steps = (TINY["updates"] * args.num_envs * base.ppo.num_steps if args.tiny
                      else GPU_STEPS)
    if args.eval_envs is None:
        args.eval_envs = TINY["eval_envs"] if args.tiny else 512
    if min(args.num_envs, args.updates_per_call, args.steps) < 1 or args.eval_envs < 0:
        p.error("--num-envs, --updates-per-call and --steps must be >= 1, --eval-envs >= 0")
    return args


def main(argv=None) -> int:
    """The command: 0 done, 2 settings brax cannot be given (``error: ...``)."""
    args = parse(argv)
    try:
        cfg = symmrl_config(args)
        check_mappable(cfg.ppo)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    warnings.filterwarnings("ignore", message="Some donated buffers were not usable")
    clock = CompileClock()
    dev = jax.devices()[0]
    import brax

    print(f"{TASK}: {cfg.num_updates} updates x {cfg.ppo.batch_size:,} = {cfg.total_steps:,} "
          f"env steps per trainer ({cfg.ppo.num_envs} envs x {cfg.ppo.num_steps}), "
          f"{cfg.updates_per_call} per host call; {dev.platform} {dev.device_kind}; jax "
          f"{jax.__version__}, brax {brax.__version__}; compile cache "
          f"{jax.config.jax_compilation_cache_dir or 'off'}; env overrides {cfg.env_overrides}",
          flush=True)
    result = {"task": TASK, "device": f"{dev.platform} {dev.device_kind}",
              "jax": jax.__version__, "brax": brax.__version__, "args": vars(args),
              "symmrl_ppo": to_dict(cfg.ppo), "differences": differences(cfg.ppo),
              "trainers": {}, "ratio": None, "eval": None}
    print_differences(result["differences"])
    policies = {}
    for name in args.trainers:
        print(f"\n{name}: building, compiling, training", flush=True)
        if name == "brax":
            log, policies[name], result["brax_settings"] = run_brax(cfg, clock)
        else:
            log, policies[name] = run_symmrl(cfg, clock)
        result["trainers"][name] = log
        write(args.out, result)  # after each phase: a cut-off run keeps what it did
    t = result["trainers"]
    if set(t) == set(TRAINERS):
        result["ratio"] = {k: t["symmrl"][f"steps_per_s_{k}"] / t["brax"][f"steps_per_s_{k}"]
                           for k in ("end_to_end", "after_compile")}
    if args.eval_envs:
        result["eval"] = evaluate(cfg, policies, args.eval_envs)
    print_summary(result)
    write(args.out, result)
    print(f"wrote {args.out}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
