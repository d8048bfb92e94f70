"""Orbax checkpoints of the full train state (the saved policy is `symmrl.ppo.policy_io`).

`Checkpointer` wraps an orbax ``CheckpointManager``: each save is written to a temporary
directory and renamed into place when complete (orbax's atomic finalize), so a crash
never leaves a checkpoint that restores wrongly; only the last ``keep`` are kept.
Restoring needs a target of the same structure (e.g. a fresh init), which also gives
dtypes, the leading seed / env axes and the (unsaved) zero-size leaves of ``mjx.Data``;
the state is stored as a flat dict of its non-empty leaves.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp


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
