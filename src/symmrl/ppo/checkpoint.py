"""Orbax checkpoints of the full train state, and the exported deployment policy.

`Checkpointer` wraps an orbax ``CheckpointManager``: each save is written to a temporary
directory and renamed into place when complete (orbax's atomic finalize), so a crash
never leaves a checkpoint that restores wrongly; only the last ``keep`` are kept.
Restoring needs a target of the same structure (e.g. a fresh init), which also gives
dtypes, the leading seed / env axes and the (unsaved) zero-size leaves of ``mjx.Data``;
the state is stored as a flat dict of its non-empty leaves.

`save_policy` writes what deployment needs: the actor's observation normaliser and
actor parameters (for ``eqic`` also the equivalent dense MLP actor, ``export_dense``),
plus ``policy.yaml`` describing sizes and settings.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp
import yaml


class Checkpointer:
    """Saves and restores `TrainState` pytrees under ``directory`` (one step per dir)."""

    def __init__(self, directory: str, keep: int = 3):
        self.directory = os.path.abspath(directory)
        self.manager = ocp.CheckpointManager(
            self.directory,
            options=ocp.CheckpointManagerOptions(max_to_keep=keep, create=True,
                                                 enable_async_checkpointing=False),
        )

    def save(self, step: int, state: Any) -> None:
        """Writes ``state`` as checkpoint ``step`` (blocking; atomic rename at the end)."""
        self.manager.save(int(step), args=ocp.args.StandardSave(_pack(state)), force=True)
        self.manager.wait_until_finished()

    def latest_step(self) -> int | None:
        return self.manager.latest_step()

    def all_steps(self) -> list[int]:
        return sorted(self.manager.all_steps())

    def restore(self, target: Any, step: int | None = None) -> Any:
        """Restores checkpoint ``step`` (default latest) into the structure of ``target``.

        Raises:
          FileNotFoundError: if there is no checkpoint.
        """
        step = self.latest_step() if step is None else step
        if step is None:
            raise FileNotFoundError(f"no checkpoint in {self.directory}")
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, _pack(target))
        packed = self.manager.restore(int(step), args=ocp.args.StandardRestore(abstract))
        return _unpack(packed, target)

    def close(self) -> None:
        self.manager.close()


def _pack(tree: Any) -> dict[str, Any]:
    """Flat ``{index: leaf}`` without zero-size leaves (orbax refuses them; mjx.Data has some)."""
    leaves = jax.tree.leaves(tree)
    return {f"{i:05d}": x for i, x in enumerate(leaves) if np.size(x) > 0}


def _unpack(packed: dict[str, Any], target: Any) -> Any:
    """The inverse of `_pack`, with zero-size leaves (and the structure) from ``target``."""
    leaves, treedef = jax.tree.flatten(target)
    out = [packed.get(f"{i:05d}", x) for i, x in enumerate(leaves)]
    return jax.tree.unflatten(treedef, out)


def save_policy(directory: str, trainer: Any, state: Any, meta: dict[str, Any]) -> None:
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
    ckpt = ocp.StandardCheckpointer()
    ckpt.save(os.path.join(directory, "params"), tree, force=True)
    ckpt.wait_until_finished()
    with open(os.path.join(directory, "policy.yaml"), "w") as f:
        yaml.safe_dump(meta, f, sort_keys=False)


def load_policy(directory: str, target: Any) -> Any:
    """Restores a `save_policy` tree into the structure of ``target``."""
    abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, target)
    ckpt = ocp.StandardCheckpointer()
    return ckpt.restore(os.path.join(os.path.abspath(directory), "params"), abstract)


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
