"""The saved policy: what deployment and evaluation need, written once and read back.

A training run's ``policy/`` directory holds ``policy.yaml`` (`policy_meta`: task,
variant, nets, widths, activation, obs_clip, normalize_obs, std_param, seeds, env
overrides) and ``params``
(``{obs_stats, actor[, dense_actor]}`` as host arrays, a leading ``[S]`` axis with
several seeds; ``dense_actor`` is the equivalent dense MLP of an equivariant actor,
`ActorCritic.export_dense`). `save` writes it, `load` reads it back as a `SavedPolicy`,
whose `SavedPolicy.apply_fn` and `SavedPolicy.inference_fn` rebuild the acting policy
(in the manner of Brax's ``make_inference_fn``), with the same normalise-then-act
function the trainer uses (`actor_policy`).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp
import yaml

from symmrl.normalize import RunningStats, normalize

__all__ = ["SavedPolicy", "actor_policy", "load", "policy_meta", "read_meta", "restore_portable",
           "save"]

Policy = Callable[[Any, jax.Array], tuple[jax.Array, jax.Array]]


def actor_policy(actor_apply: Callable, obs_stats: RunningStats, obs_clip: float,
                 normalize_obs: bool = True) -> Policy:
    """``(params, obs) -> (mean, log_std)``: ``params["actor"]`` applied to the
    observation normalised with ``obs_stats`` and clipped to ±``obs_clip`` (with
    ``normalize_obs`` false: to the raw observation, `PPOConfig.normalize_obs`)."""

    def policy(params, obs):
        if not normalize_obs:
            return actor_apply(params["actor"], obs)
        return actor_apply(params["actor"], normalize(obs_stats, obs, obs_clip))

    return policy


def policy_meta(cfg: Any, trainer: Any) -> dict[str, Any]:
    """``policy.yaml`` of a `TrainConfig` and its `Trainer`: what rebuilds the actor
    (``adaptation_hidden`` only for an actor with an adaptation module)."""
    meta = {"task": cfg.task, "variant": cfg.variant, "nets": trainer.spec.nets,
            "seeds": cfg.seeds, "seed": cfg.seed, "obs_size": trainer.symmetry.obs.size,
            "action_size": trainer.symmetry.action.size,
            "actor_hidden": list(cfg.ppo.actor_hidden), "activation": cfg.ppo.activation,
            "obs_clip": cfg.ppo.obs_clip, "normalize_obs": cfg.ppo.normalize_obs,
            "std_param": cfg.ppo.std_param, "env": dict(cfg.env)}
    if cfg.ppo.adaptation_hidden:
        meta["adaptation_hidden"] = list(cfg.ppo.adaptation_hidden)
    return meta


def save(directory: str, trainer: Any, state: Any, meta: dict[str, Any]) -> None:
    """Saves normaliser + actor params (and the dense export for equivariant nets).

    With several seeds the arrays keep their leading ``[S]`` axis.
    """
    directory = os.path.abspath(directory)
    tree = {"obs_stats": state.obs_stats, "actor": state.params["actor"]}
    if trainer.ac.kind != "mlp":
        def export(params):
            return trainer.ac.export_dense(params)[1]["actor"]

        seeds = meta.get("seeds", 1)
        if seeds > 1:  # export_dense works on concrete arrays: one seed at a time
            per_seed = [export(jax.tree.map(lambda x, i=i: x[i], state.params))
                        for i in range(seeds)]
            tree["dense_actor"] = jax.tree.map(lambda *xs: jnp.stack(xs), *per_seed)
        else:
            tree["dense_actor"] = export(state.params)
    tree = jax.device_get(tree)  # host arrays: the files name no device topology
    # write the new policy beside the old one, then swap it in: a kill at any moment
    # leaves a complete policy (the old or the new; `_policy_dir` finds a swapped-out one)
    new, old = directory + ".new", directory + ".old"
    _recover(directory)
    shutil.rmtree(new, ignore_errors=True)
    ckpt = ocp.StandardCheckpointer()
    ckpt.save(os.path.join(new, "params"), tree)
    ckpt.wait_until_finished()
    with open(os.path.join(new, "policy.yaml"), "w") as f:
        yaml.safe_dump(meta, f, sort_keys=False)
        f.flush()
        os.fsync(f.fileno())
    if os.path.exists(directory):
        shutil.rmtree(old, ignore_errors=True)
        os.replace(directory, old)
    os.replace(new, directory)
    shutil.rmtree(old, ignore_errors=True)


def _recover(directory: str) -> None:
    """Completes a swap that a kill interrupted: ``directory`` missing but its swapped-out
    ``.old`` complete puts the old one back."""
    old = directory + ".old"
    if not os.path.exists(directory) and os.path.exists(os.path.join(old, "policy.yaml")):
        os.replace(old, directory)


def restore_portable(path: str) -> Any:
    """Restores a `StandardCheckpointer` tree onto this host's default device, whatever
    devices it was saved from (a policy trained on a GPU, evaluated on a CPU): the
    target is built from the saved shapes and dtypes, so saved shardings are ignored."""
    ckpt = ocp.StandardCheckpointer()
    meta = ckpt.metadata(path)
    tree = getattr(meta, "item_metadata", meta)
    tree = getattr(tree, "tree", tree)
    device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    is_array = lambda x: hasattr(x, "shape") and hasattr(x, "dtype")
    abstract = jax.tree.map(lambda m: jax.ShapeDtypeStruct(m.shape, m.dtype, sharding=device),
                            tree, is_leaf=is_array)
    return ckpt.restore(path, abstract)


@dataclasses.dataclass(frozen=True)
class SavedPolicy:
    """A trained policy read back by `load`.

    Attributes:
      meta: ``policy.yaml`` (see `policy_meta`).
      tree: ``{obs_stats, actor[, dense_actor]}``; leaves ``[S, ...]`` with several seeds.
    """

    meta: dict[str, Any]
    tree: Any

    @property
    def task(self) -> str:
        return self.meta["task"]

    @property
    def seeds(self) -> int:
        return int(self.meta.get("seeds", 1))

    @property
    def env_overrides(self) -> dict[str, Any]:
        """The task overrides the policy was trained with."""
        return dict(self.meta.get("env") or {})

    def seed_params(self, s: int) -> Any:
        """Seed ``s``'s tree (the tree itself for a one-seed policy)."""
        if not 0 <= s < self.seeds:
            raise ValueError(f"seed index {s} out of range: the policy has {self.seeds} seed(s)")
        return jax.tree.map(lambda x: x[s], self.tree) if self.seeds > 1 else self.tree

    def apply_fn(self, symmetry: Any) -> Policy:
        """``(tree, obs) -> (mean, log_std)`` for a seed's tree (`seed_params`) on the
        env whose `MDPSymmetry` is ``symmetry`` (it shapes the equivariant nets)."""
        from symmrl.nets import make_actor_critic

        meta = self.meta
        hidden = tuple(meta["actor_hidden"])
        ac = make_actor_critic(meta["nets"], symmetry, hidden, hidden, meta["activation"],
                               std_param=meta.get("std_param", "log"),
                               adaptation_hidden=tuple(meta.get("adaptation_hidden", ())))

        def policy(tree, obs):
            stats = RunningStats(**tree["obs_stats"])
            return actor_policy(ac.actor_apply, stats, meta["obs_clip"],
                                meta.get("normalize_obs", True))(tree, obs)

        return policy

    def inference_fn(self, symmetry: Any, seed: int = 0) -> Callable[[jax.Array], jax.Array]:
        """``obs [..., O] -> action [..., A]``: seed ``seed``'s deterministic action (the
        mean), jitted."""
        apply, tree = self.apply_fn(symmetry), self.seed_params(seed)
        return jax.jit(lambda obs: apply(tree, obs)[0])


def _policy_dir(run_or_policy_dir: str) -> str | None:
    """The directory holding ``policy.yaml``: the argument or its ``policy/`` (or
    ``policy.old/``, where a kill interrupted `save`'s swap)."""
    for d in (run_or_policy_dir, os.path.join(run_or_policy_dir, "policy"),
              os.path.join(run_or_policy_dir, "policy.old")):
        if os.path.exists(os.path.join(d, "policy.yaml")):
            return os.path.abspath(d)
    return None


def read_meta(run_or_policy_dir: str) -> dict[str, Any] | None:
    """``policy.yaml`` alone (None if absent): what a command reads before parsing."""
    d = _policy_dir(run_or_policy_dir)
    if d is None:
        return None
    path = os.path.join(d, "policy.yaml")
    try:
        with open(path) as f:
            meta = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"cannot read {path}: {' '.join(str(e).split())}") from e
    if not isinstance(meta, dict) or "task" not in meta:
        raise ValueError(f"{path} is not a policy description (no 'task' in it)")
    return meta


def load(run_or_policy_dir: str) -> SavedPolicy:
    """Reads ``RUN_DIR/policy`` (or a ``policy`` directory itself).

    Raises:
      ValueError: if there is no ``policy.yaml`` there.
    """
    meta = read_meta(run_or_policy_dir)
    if meta is None:
        raise ValueError(f"no trained policy in {run_or_policy_dir} (policy/policy.yaml missing)")
    params = os.path.join(_policy_dir(run_or_policy_dir), "params")
    try:
        tree = restore_portable(params)
    except Exception as e:  # noqa: BLE001 - orbax / tensorstore read errors
        raise ValueError(f"cannot read the policy parameters in {params} "
                         f"({type(e).__name__}: {' '.join(str(e).split())[:300]})") from e
    return SavedPolicy(meta, tree)
