"""The rollout `symmrl.view` records: an env and its mirror-image twin, stepped as one
batch of 2, into a `Recording`.

The twin starts from ``mirror_state`` of the env's reset. It is either a second env of
the same batch (one env, two members), or, for a task with two mirror-image sides
(``mirror_task``: door's right and left door), an env of the other side's config
(`SidePair`), so that after a reset its episodes are other-side episodes too. It acts
with ρ_a of the env's action, or with the policy on its own observation (then it is a
real other-side episode, and the two coincide only for an equivariant policy).

`rollout` runs as one ``lax.scan`` (what the command jits) or as a Python loop over
already compiled steps (``scan=False``: what the tests do with the session's compiled
envs).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.view_scene import Recording

__all__ = ["SidePair", "make_actions", "recording", "rollout", "scene_of", "start"]

Actions = Callable[[Any, jax.Array], jax.Array]
"""``(state [n, ...], key) -> actions [n, A]``."""


def _cat(a: Any, b: Any) -> Any:
    return jax.tree.map(lambda x, y: jnp.concatenate([x, y]), a, b)


def _take(s: Any, i: int) -> Any:
    return jax.tree.map(lambda x: x[i:i + 1], s)


class SidePair:
    """Two batched envs of one env each (leaves ``[1, ...]``), the env and the twin of
    the other side's config, stepped as one batch of 2 (leaves ``[2, ...]``).

    A batch has one config, so the two steps are two programs in the jitted scan: door's
    20-step command took 55 s on 2 CPU cores, against 38 s for one batch of 2.
    """

    def __init__(self, env: Any, twin: Any):
        self.env, self.twin = env, twin

    symmetry = property(lambda self: self.env.symmetry)
    action_size = property(lambda self: self.env.action_size)
    unwrapped = property(lambda self: self.env.unwrapped)

    def step(self, state: Any, action: jax.Array) -> Any:
        return _cat(self.env.step(_take(state, 0), action[:1]),
                    self.twin.step(_take(state, 1), action[1:]))


def start(env: Any, key: jax.Array, twin: bool) -> Any:
    """The first state (leaves ``[n, ...]``): the env's reset and, with ``twin``, the
    mirror image of it (``env.mirror_state``: door's right-door reset becomes a left-door
    state, DR draws and noise included) as member 1."""
    if isinstance(env, SidePair):
        s = env.env.reset(key)
        return _cat(s, env.env.mirror_state(s))
    s = env.reset(key)
    if twin:
        m = env.mirror_state(s)
        s = jax.tree.map(lambda x, y: x.at[1].set(y[0]), s, m)
    return s


def make_actions(symmetry: Any, action_size: int, policy: Callable | None = None,
                 mode: str = "zero", twin: bool = True, twin_policy: bool = False) -> Actions:
    """The actions of a step.

    Args:
      symmetry: the env's `MDPSymmetry` (ρ_a for the twin).
      action_size: A.
      policy: ``obs [n, O] -> mean action [n, A]``, or None: ``mode``'s actions.
      mode: without a policy, ``"zero"`` or ``"random"`` (0.5·N(0, 1)).
      twin: a twin is member 1 of the batch.
      twin_policy: the twin acts with ``policy`` on its own observation; else it gets
        ρ_a of the env's action.
    """
    if policy is not None:
        first = lambda s, k: policy(s.obs[:1])
    elif mode == "zero":
        first = lambda s, k: jnp.zeros((1, action_size))
    elif mode == "random":
        first = lambda s, k: 0.5 * jax.random.normal(k, (1, action_size))
    else:
        raise ValueError(f"unknown action mode {mode!r}; choose one of: zero, random")
    if twin_policy and policy is None:
        raise ValueError("twin_policy needs a policy")

    def actions(s, k):
        if twin and twin_policy:
            return policy(s.obs)
        a = first(s, k)
        return jnp.concatenate([a, symmetry.action(a)]) if twin else a

    return actions


def scene_of(pure: Any, info: dict) -> tuple[tuple, dict]:
    """What an env's ``info`` adds to the drawing: ``((geom_pos [G, 3], geom_quat [G, 4])
    of its own model, or () without ``pure.model``; {name: [3]} of the task's
    ``command_arrows``, or {})``."""
    geoms = ()
    if hasattr(pure, "model"):
        m = pure.model(info)
        geoms = (jnp.asarray(m.geom_pos), jnp.asarray(m.geom_quat))
    arrows = pure.command_arrows(info) if hasattr(pure, "command_arrows") else {}
    return geoms, arrows


def rollout(env: Any, state: Any, actions: Actions, keys: jax.Array, twin: bool,
            scan: bool = True) -> tuple:
    """Steps ``env`` (a batched env or a `SidePair`) from ``state`` once per key.

    Returns per step (leaves ``[T, n, ...]``, mirror error ``[T]``): ``(qpos, reward,
    done, mirror error, mocap_pos, mocap_quat, (geoms, arrows))`` (`scene_of`), the
    mirror error max |obs(twin) − ρ obs(env)| (zeros without the twin). ``scan``: one
    ``lax.scan`` (to be jitted), else a Python loop of ``env.step`` (compiled steps)
    with the actions and the record of a step jitted each.
    """
    pure, sym = env.unwrapped, env.symmetry

    def record(s):
        err = jnp.max(jnp.abs(s.obs[1] - sym.obs(s.obs[0]))) if twin else jnp.zeros(())
        done = jnp.maximum(s.terminated, s.truncated)
        return (s.data.qpos, s.reward, done, err, s.data.mocap_pos, s.data.mocap_quat,
                jax.vmap(lambda i: scene_of(pure, i))(s.info))

    if scan:
        def step(s, k):
            s = env.step(s, actions(s, k))
            return s, record(s)

        return jax.lax.scan(step, state, keys)[1]
    act, rec, out = jax.jit(actions), jax.jit(record), []
    for k in keys:
        state = env.step(state, act(state, k))
        out.append(jax.device_get(rec(state)))
    return jax.tree.map(lambda *x: np.stack(x), *out)


def recording(pure: Any, out: tuple, names: Sequence[str] = ("env", "twin")) -> Recording:
    """The `Recording` of `rollout`'s output (host arrays) of the pure env ``pure``."""
    qpos, reward, done, err, mpos, mquat, (geoms, arrows) = jax.device_get(out)
    mocap = pure.mj_model.nmocap > 0
    return Recording(np.asarray(qpos), np.asarray(reward), np.asarray(done), np.asarray(err),
                     float(getattr(pure, "dt", 0.02)),
                     np.asarray(mpos) if mocap else None, np.asarray(mquat) if mocap else None,
                     *(np.asarray(g) for g in geoms or (None, None)),
                     arrows={k: np.asarray(v) for k, v in arrows.items()},
                     names=tuple(names[:np.shape(qpos)[1]]))
