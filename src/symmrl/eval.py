"""``python -m symmrl.eval --run RUN_DIR``: evaluate a trained policy with the paper's metrics.

stand_turn (spec §6, paper Table): the policy acts deterministically (the mean) in
``make("stand_turn", num_envs=N, eval_turn=±π/2)`` (vx = vy = 0, heading = initial ± π/2,
no pushes, no curricula); left is +π/2 (counter-clockwise), right −π/2. The right side's
episodes start at gait phase 0.5 (``--mirrored-start``, on by default), the mirror image
of the left side's 0: the gait clock's mirror is a half-period shift, so with both sides
at 0 (the reference) they are not mirror images, and an exactly equivariant policy shows
a left/right difference. Per complete episode, from the task's per-step ``state.metrics``:

* heading error (rad) = mean over the episode's steps with t ≥ ``settle_s`` of
  ``eval/heading_error`` = |wrap(h_cmd − h)| (``--settle-s 0``: the whole episode);
* cost of transport = Σ_t ``eval/pos_power`` / Σ_t ``eval/speed_xy``, where pos_power is
  Σ_sim-substeps Σ_12 joints [τ·q̇]⁺ (the paper's definition, "J·s/m");
* upright fraction = mean of ``eval/upright`` (upright cosine > 0.9);
* terminated fraction.

Metrics are averaged over episodes, then the symmetry index RSI = 2|X_R − X_L|/(X_R + X_L)
compares the two sides. With several seeds each is evaluated and mean ± std reported.
Other tasks get the mean deterministic episode return. Results are printed as a table
and written to ``RUN_DIR/eval.json`` (strict JSON: a metric that cannot be computed is
``null``, and ``nan_reasons`` says why; the table prints the reason under it).

``--num-envs`` and ``--episodes`` default to 256 and 2 on an accelerator, 32 and 1 on a
CPU (a line says so). The rollout runs in chunks, with a progress bar between them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import tyro
import yaml

from symmrl import compile_cache
from symmrl.ppo.checkpoint import restore_portable


@dataclasses.dataclass(frozen=True)
class EvalCLI:
    """Evaluate the final policy of a training run."""

    run: str
    """Run directory (holds policy/ and config.yaml)."""
    num_envs: int | None = None
    """Parallel evaluation envs per side (None: 256 on an accelerator, 32 on a CPU; the
    reference uses 2000)."""
    episodes: int | None = None
    """Episode lengths of simulation per env; only complete episodes count (None: 2 on an
    accelerator, 1 on a CPU)."""
    settle_s: float = 5.0
    """Heading error counts steps at t >= settle_s seconds of each episode (0: all)."""
    turn: float = math.pi / 2
    """Commanded turn, rad: left = +turn, right = -turn."""
    mirrored_start: bool = True
    """Start the right turns at gait phase 0.5, the mirror image of the left turns' 0, so
    the two sides' start distributions are mirror images and RSI measures the policy
    (False: both at the reference's phase 0, which is not a mirror pair)."""
    env: tuple[str, ...] = ()
    """Task overrides KEY=VALUE (values read as YAML) on top of the run's own, e.g.
    ``--env physics=reference`` evaluates a policy trained with ``physics=fast`` in the
    reference physics."""
    seed: int = 0
    """Evaluation seed."""
    out: str = "eval.json"
    """File name in the run directory."""
    compile_cache: str = compile_cache.DEFAULT
    """JAX persistent compilation cache directory ('' = off)."""
    progress: bool = True
    """Show a progress bar (stderr)."""

    def __post_init__(self):
        for name in ("num_envs", "episodes"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or v < 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.settle_s < 0:
            raise ValueError(f"settle_s must be >= 0, got {self.settle_s}")


def rsi(x_right: float, x_left: float) -> float:
    """Symmetry index 2|X_R − X_L| / (X_R + X_L) (a fraction; ×100 for percent)."""
    return 2.0 * abs(x_right - x_left) / (x_right + x_left)


def episode_metrics(metrics: dict[str, np.ndarray], step_in_ep: np.ndarray, done: np.ndarray,
                    terminated: np.ndarray, dt: float, settle_s: float) -> dict[str, float]:
    """Per-episode stand_turn metrics averaged over complete episodes.

    Args:
      metrics: ``eval/heading_error``, ``eval/pos_power``, ``eval/speed_xy``,
        ``eval/upright``, each ``[T, B]``.
      step_in_ep: ``[T, B]`` 1-based step index within the episode.
      done, terminated: ``[T, B]`` episode ended at t / by termination.
      dt: policy step, s.
      settle_s: heading error ignores steps before this time.
    """
    T, B = done.shape
    done = done > 0
    ep = np.concatenate([np.zeros((1, B), int), np.cumsum(done, 0)[:-1]], 0)  # episode id
    n_ep = int(ep.max()) + 1
    flat = lambda x: np.asarray(x, np.float64).reshape(-1)
    idx = (ep * B + np.arange(B)[None]).reshape(-1)

    def per_ep(x):
        out = np.zeros(n_ep * B)
        np.add.at(out, idx, flat(x))
        return out

    settled = (step_in_ep * dt >= settle_s).astype(np.float64)
    he_sum, he_n = per_ep(metrics["eval/heading_error"] * settled), per_ep(settled)
    power, speed = per_ep(metrics["eval/pos_power"]), per_ep(metrics["eval/speed_xy"])
    upright, steps = per_ep(metrics["eval/upright"]), per_ep(np.ones((T, B)))
    complete = per_ep(done) > 0
    term = per_ep(terminated * done) > 0
    has_he = complete & (he_n > 0)
    return {
        "heading_error": float(np.mean(he_sum[has_he] / he_n[has_he])) if has_he.any() else math.nan,
        "cot": float(np.mean(power[complete] / np.maximum(speed[complete], 1e-9)))
        if complete.any() else math.nan,
        "upright_frac": float(np.mean(upright[complete] / steps[complete]))
        if complete.any() else math.nan,
        "terminated_frac": float(np.mean(term[complete])) if complete.any() else math.nan,
        "episodes": int(complete.sum()),
    }


def load_policy_dir(run_dir: str) -> tuple[dict, dict]:
    """``(meta, tree)`` of ``RUN_DIR/policy``; tree = {obs_stats, actor[, dense_actor]}."""
    pdir = os.path.join(os.path.abspath(run_dir), "policy")
    if not os.path.exists(os.path.join(pdir, "policy.yaml")):
        raise ValueError(f"no trained policy in {run_dir} (policy/policy.yaml missing)")
    with open(os.path.join(pdir, "policy.yaml")) as f:
        meta = yaml.safe_load(f)
    tree = restore_portable(os.path.join(pdir, "params"))
    return meta, tree


def make_policy(meta: dict, env) -> Any:
    """``policy(tree, obs) -> (mean, log_std)`` of a saved policy (`load_policy_dir`) in
    ``env``: observation normalisation with the saved statistics, then the actor."""
    from symmrl.nets import make_actor_critic
    from symmrl.normalize import RunningStats, normalize

    hidden = tuple(meta["actor_hidden"])
    ac = make_actor_critic(meta["nets"], env.symmetry, hidden, hidden, meta["activation"])

    def policy(tree, obs):
        stats = RunningStats(**tree["obs_stats"])
        return ac.actor_apply(tree["actor"], normalize(stats, obs, meta["obs_clip"]))

    return policy


def seed_slice(tree: Any, meta: dict, s: int) -> Any:
    """Seed ``s`` of a (possibly multi-seed) saved policy tree."""
    seeds = int(meta.get("seeds", 1))
    if not 0 <= s < seeds:
        raise ValueError(f"seed index {s} out of range: the policy has {seeds} seed(s)")
    return jax.tree.map(lambda x: x[s], tree) if seeds > 1 else tree


DEFAULTS = {"accelerator": {"num_envs": 256, "episodes": 2}, "cpu": {"num_envs": 32,
                                                                     "episodes": 1}}
"""``--num-envs`` / ``--episodes`` when not given, by device kind."""


def with_defaults(args: EvalCLI, platform: str) -> tuple[EvalCLI, str | None]:
    """``args`` with `DEFAULTS` for the fields left None, and on a CPU the line that says so."""
    kind = "cpu" if platform == "cpu" else "accelerator"
    fill = {k: v for k, v in DEFAULTS[kind].items() if getattr(args, k) is None}
    note = None
    if fill and kind == "cpu":
        full = DEFAULTS["accelerator"]
        note = ("no GPU found: a short evaluation on this CPU: "
                + ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in fill.items())
                + " (on a GPU: " + ", ".join(f"--{k.replace('_', '-')} {full[k]}" for k in fill)
                + "; the reference uses 2000 envs)")
    return dataclasses.replace(args, **fill), note


def _chunk(steps: int, episode_length: int) -> int:
    """Rollout steps per jitted call: the largest divisor of ``steps`` that is at most a
    tenth of an episode (at least 1), so the progress bar moves and each call is short."""
    target = max(1, min(steps, episode_length // 10 or 1))
    return max(d for d in range(1, target + 1) if steps % d == 0)


def _rollout_fn(env, meta: dict, steps: int):
    """``(reset, chunk)``: jitted ``key -> state`` and ``(tree, state, key) -> (state,
    transitions of `steps` steps)`` (deterministic policy)."""
    from symmrl.ppo.rollout import rollout

    act = make_policy(meta, env)
    value = lambda p, c: jnp.zeros(c.shape[:-1])

    def go(tree, s0, key):
        return rollout(env, act, value, tree, s0, key, steps, deterministic=True)

    return jax.jit(env.reset), jax.jit(go)


def _rollout(env, fns, tree, key, steps: int, bar=None):
    """The transitions ``[steps, B]`` (NumPy) of one deterministic rollout from a reset,
    run in chunks of `_chunk` steps by ``fns = _rollout_fn(env, meta, chunk)``; ``bar``
    (tqdm) advances by the env steps of each chunk."""
    k_reset, k_roll = jax.random.split(key)
    reset, go = fns
    n = _chunk(steps, int(env.episode_length))
    s = reset(k_reset)
    parts = []
    for i in range(steps // n):
        s, tr = go(tree, s, jax.random.fold_in(k_roll, i))
        parts.append(jax.device_get(tr))
        if bar is not None:
            bar.update(n * env.num_envs)
    return jax.tree.map(lambda *xs: np.concatenate(xs, 0), *parts)


def evaluate(args: EvalCLI, say: Any = None) -> dict[str, Any]:
    """Runs the evaluation; returns the results (NaN where a metric cannot be computed:
    `to_json` makes them null, ``results["nan_reasons"]`` says why). ``say(line)``, if
    given, gets the line about the CPU defaults (`with_defaults`)."""
    from symmrl.envs import make

    meta, tree = load_policy_dir(args.run)
    args, note = with_defaults(args, jax.default_backend())
    if note and say is not None:
        say(note)
    task, seeds = meta["task"], int(meta.get("seeds", 1))
    from symmrl.train import parse_overrides

    overrides = {**(meta.get("env") or {}), **parse_overrides(args.env)}
    sides = {"left": args.turn, "right": -args.turn} if task == "stand_turn" else {"all": None}
    results: dict[str, Any] = {"task": task, "variant": meta["variant"], "seeds": seeds,
                               "settings": dataclasses.asdict(args), "env": overrides,
                               "per_seed": []}
    per_side: dict[str, list[dict]] = {s: [] for s in sides}
    for side, turn in sides.items():
        kw = {**overrides, "eval_turn": turn} if turn is not None else overrides
        if side == "right" and args.mirrored_start:  # the mirror of phase 0 (left side)
            kw = {**kw, "init_clock": (float(overrides.get("init_clock", 0.0)) + 0.5) % 1.0}
        env = make(task, num_envs=args.num_envs, **kw)
        steps = args.episodes * env.episode_length
        dt = float(getattr(env.unwrapped, "dt", 1.0))
        fns = _rollout_fn(env, meta, _chunk(steps, int(env.episode_length)))
        if args.progress:
            print(f"{side}: compiling the rollout (≈{_compile_estimate(task)} s; "
                  f"{'cached next time' if compile_cache.active() else 'the compile cache is off'})"
                  f", then {steps} steps x {args.num_envs} envs per seed", file=sys.stderr,
                  flush=True)
        for s in range(seeds):
            bar = _bar(f"{side} seed {s + 1}/{seeds}", steps * args.num_envs, args.progress)
            try:
                tr = _rollout(env, fns, seed_slice(tree, meta, s),
                              jax.random.PRNGKey(args.seed + s), steps, bar)
            finally:
                if bar is not None:
                    bar.close()
            done = np.maximum(tr.terminated, tr.truncated)
            if turn is None:
                n = done.sum()
                m = {"return": float((tr.episode_return * done).sum() / max(n, 1)),
                     "episodes": int(n)}
            else:
                m = episode_metrics(tr.metrics, tr.episode_length, done, tr.terminated, dt,
                                    args.settle_s)
            per_side[side].append(m)
    summary = {}
    for side, ms in per_side.items():
        summary[side] = {k: _mean_std([m[k] for m in ms]) for k in ms[0]}
    if task == "stand_turn":
        summary["rsi"] = {
            k: _mean_std([rsi(r[k], l[k]) for r, l in zip(per_side["right"], per_side["left"],
                                                           strict=True)])
            for k in ("heading_error", "cot")}
    results["summary"] = summary
    results["per_seed"] = per_side
    results["nan_reasons"] = nan_reasons(results)
    return results


def _compile_estimate(task: str) -> int:
    from symmrl.train import compile_estimate

    return compile_estimate(task, jax.default_backend())


def _bar(desc: str, total: int, on: bool):
    """A tqdm bar on stderr counting env steps, or None (``--no-progress``)."""
    if not on:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", unit_scale=True, dynamic_ncols=True,
                file=sys.stderr)


def _mean_std(xs: list[float]) -> dict[str, float]:
    a = np.asarray(xs, np.float64)
    return {"mean": float(np.mean(a)), "std": float(np.std(a)), "n": len(xs)}


def nan_reasons(results: dict[str, Any]) -> dict[str, str]:
    """``{"<side>/<metric>": why it is NaN}`` for every NaN mean in ``results["summary"]``."""
    settings = results["settings"]
    per_side = results["per_seed"]
    out = {}

    def why(side: str, metric: str) -> str:
        seeds = per_side.get(side, [])
        if seeds and all(m.get("episodes", 1) == 0 for m in seeds):
            return (f"no episode ended within the {settings['episodes']} episode length(s) "
                    "simulated (raise --episodes)")
        if metric == "heading_error":
            return (f"no complete episode lasted past --settle-s {settings['settle_s']} s "
                    "(the robot fell or was reset sooner; lower --settle-s)")
        bad = [i for i, m in enumerate(seeds) if not math.isfinite(m.get(metric, math.nan))]
        if bad and len(bad) < len(seeds):
            return f"NaN for seed index(es) {bad}"
        return "no complete episode to average over"

    for side, ms in results["summary"].items():
        for metric, v in ms.items():
            if isinstance(v, dict) and not math.isfinite(v["mean"]):
                if side == "rsi":
                    sides = [s for s in ("left", "right")
                             if not math.isfinite(results["summary"][s][metric]["mean"])]
                    out[f"rsi/{metric}"] = (
                        f"{metric} is NaN on the {' and '.join(sides)} side(s)" if sides else
                        f"{metric} is 0 on both sides (RSI divides by their sum)")
                else:
                    out[f"{side}/{metric}"] = why(side, metric)
    return out


def to_json(x: Any) -> Any:
    """``x`` with every non-finite float as None (JSON ``null``), for strict JSON."""
    if isinstance(x, dict):
        return {k: to_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_json(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def format_table(results: dict[str, Any]) -> str:
    """A plain-text table: one row per side (and RSI), one column per metric."""
    rows = []
    for side, ms in results["summary"].items():
        cells = [f"{k} {v['mean']:.4g}" + (f" ± {v['std']:.2g}" if v["n"] > 1 else "")
                 for k, v in ms.items()]
        rows.append(f"{side:>6} | " + " | ".join(cells))
    head = f"{results['task']} / {results['variant']} ({results['seeds']} seed(s))"
    notes = [f"  {k} is NaN (null in JSON): {v}" for k, v in results.get("nan_reasons",
                                                                        {}).items()]
    return "\n".join([head, *rows, *notes])


def main(argv: list[str] | None = None) -> int:
    try:
        args = tyro.cli(EvalCLI, args=argv)
        compile_cache.enable(args.compile_cache)
        results = evaluate(args, say=lambda line: print(line, flush=True))
    except SystemExit as e:
        return int(e.code or 0)
    except (ValueError, KeyError, NotImplementedError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"error: {msg}", file=sys.stderr)
        return 2
    print(format_table(results))
    path = os.path.join(args.run, args.out)
    with open(path, "w") as f:
        json.dump(to_json(results), f, indent=2, allow_nan=False)
    print(f"saved {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
