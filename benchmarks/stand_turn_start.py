"""How episodes of stand_turn start under simple policies: when and why they end, and how
often the (≥ 0 clipped) reward is positive. This is the learning signal PPO sees at first.

  python benchmarks/stand_turn_start.py --num-envs 64 --steps 60

Policies: zero (a = 0: targets q0), hold (a = (q − q0)/0.25: keep the sit pose), hold
plus N(0, 0.3²) noise, and random N(0, σ²) for each σ of ``--stds`` (the initial PPO
policy: mean ≈ 0, std ``init_std``; default 1.0 and 0.5). Each env runs one episode of at
most ``--steps`` steps; the table counts the first termination, the steps whose clipped
reward is positive, and the mean per-step cost of the action terms (``action_rate`` +
``action_q_diff``, before the clip) that the exploration noise pays.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs import make
from symmrl.envs.robots import cyberdog2 as cd2

POLICIES = ("zero", "hold", "hold+noise")


def rollout(env, kind: str, steps: int, key, std: float = 1.0):
    n, qadr = env.num_envs, env.unwrapped.ids.qadr

    def act(s, k):
        hold = cd2.CYBERDOG2.action_for_targets(s.data.qpos[:, qadr])
        noise = jax.random.normal(k, (n, 12))
        return {"zero": 0.0 * hold, "hold": hold, "hold+noise": hold + 0.3 * noise,
                "random": std * noise}[kind]

    def body(c, k):
        s, alive = c
        s = env.step(s, act(s, k))
        end = (s.terminated > 0) * alive
        out = {k2: v * end for k2, v in s.metrics.items() if k2.startswith("term/")}
        out.update(end=end, lived=alive, pos=(s.reward > 0) * alive, reward=s.reward * alive,
                   act_cost=-(s.metrics["reward/action_rate"]
                              + s.metrics["reward/action_q_diff"]) * alive)
        return (s, alive * (1 - end)), out

    s = env.reset(key)
    return jax.lax.scan(body, (s, jnp.ones(n)), jax.random.split(key, steps))[1]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--stds", type=float, nargs="*", default=[1.0, 0.5])
    args = p.parse_args(argv)
    env = make("stand_turn", num_envs=args.num_envs)
    print(f"stand_turn, {args.num_envs} envs (DR on), one episode of <= {args.steps} steps each")
    print("| policy | ended | median end step | contact | joint_limit | stand_air | abrupt "
          "| steps with reward > 0 | mean return | action-term cost / step |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    runs = [(k, k, 1.0) for k in POLICIES] + [(f"random σ={s}", "random", s) for s in args.stds]
    for label, kind, std in runs:
        run = jax.jit(lambda key, kind=kind, std=std: rollout(env, kind, args.steps, key, std))
        m = run(jax.random.PRNGKey(args.seed))
        m = {k: np.asarray(v) for k, v in m.items()}
        ended = m["end"].sum(0) > 0
        t_end = m["end"].argmax(0) + 1
        med = f"{np.median(t_end[ended]):.0f}" if ended.any() else "-"
        causes = " | ".join(f"{int(m[f'term/{c}'].sum())}"
                            for c in ("contact", "joint_limit", "stand_air", "abrupt"))
        pos = m["pos"].sum() / max(m["lived"].sum(), 1)
        ret = m["reward"].sum() / args.num_envs
        cost = m["act_cost"].sum() / max(m["lived"].sum(), 1)
        print(f"| {label} | {ended.mean():.2f} | {med} | {causes} | {pos:.1%} | {ret:.4f} "
              f"| {cost:.4f} |", flush=True)


if __name__ == "__main__":
    main()
