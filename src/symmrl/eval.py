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
and written to ``RUN_DIR/eval.json``.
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
    num_envs: int = 256
    """Parallel evaluation envs per side (the reference uses 2000)."""
    episodes: int = 2
    """Episode lengths of simulation per env; only complete episodes count."""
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

    def __post_init__(self):
        for name in ("num_envs", "episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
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
    ac = make_actor_critic(meta["nets"], env.symmetry, hidden, hidden, meta["activation"],
                           std_param=meta.get("std_param", "log"))

    def policy(tree, obs):
        if not meta.get("normalize_obs", True):
            return ac.actor_apply(tree["actor"], obs)
        stats = RunningStats(**tree["obs_stats"])
        return ac.actor_apply(tree["actor"], normalize(stats, obs, meta["obs_clip"]))

    return policy


def seed_slice(tree: Any, meta: dict, s: int) -> Any:
    """Seed ``s`` of a (possibly multi-seed) saved policy tree."""
    seeds = int(meta.get("seeds", 1))
    if not 0 <= s < seeds:
        raise ValueError(f"seed index {s} out of range: the policy has {seeds} seed(s)")
    return jax.tree.map(lambda x: x[s], tree) if seeds > 1 else tree


def _rollout_fn(env, meta: dict, steps: int):
    from symmrl.ppo.rollout import rollout

    act = make_policy(meta, env)

    def go(tree, key):
        value = lambda p, c: jnp.zeros(c.shape[:-1])
        k_reset, k_roll = jax.random.split(key)
        s0 = env.reset(k_reset)
        _, tr = rollout(env, act, value, tree, s0, k_roll, steps, deterministic=True)
        return tr

    return jax.jit(go)


def evaluate(args: EvalCLI) -> dict[str, Any]:
    """Runs the evaluation; returns the JSON-able results."""
    from symmrl.envs import make

    meta, tree = load_policy_dir(args.run)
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
        go = _rollout_fn(env, meta, steps)
        dt = float(getattr(env.unwrapped, "dt", 1.0))
        for s in range(seeds):
            tr = jax.device_get(go(seed_slice(tree, meta, s), jax.random.PRNGKey(args.seed + s)))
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
    return results


def _mean_std(xs: list[float]) -> dict[str, float]:
    a = np.asarray(xs, np.float64)
    return {"mean": float(np.mean(a)), "std": float(np.std(a)), "n": len(xs)}


def format_table(results: dict[str, Any]) -> str:
    """A plain-text table: one row per side (and RSI), one column per metric."""
    rows = []
    for side, ms in results["summary"].items():
        cells = [f"{k} {v['mean']:.4g}" + (f" ± {v['std']:.2g}" if v["n"] > 1 else "")
                 for k, v in ms.items()]
        rows.append(f"{side:>6} | " + " | ".join(cells))
    head = f"{results['task']} / {results['variant']} ({results['seeds']} seed(s))"
    return "\n".join([head, *rows])


def main(argv: list[str] | None = None) -> int:
    try:
        args = tyro.cli(EvalCLI, args=argv)
        compile_cache.enable(args.compile_cache)
        results = evaluate(args)
    except SystemExit as e:
        return int(e.code or 0)
    except (ValueError, KeyError, NotImplementedError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_table(results))
    path = os.path.join(args.run, args.out)
    with open(path, "w") as f:
        json.dump(results, f, indent=2)
    print(f"saved {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
