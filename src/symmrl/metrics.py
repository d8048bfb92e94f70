"""Naming conventions of the metrics an env reports (`State.metrics`), shared by the envs
that write them and PPO, which logs them.

Every metric is logged as ``env/<name>``, its mean over the rollout's steps and envs,
except those named ``end/<name>`` (`EPISODE_END`): they describe how an episode ended
(e.g. which cause or body terminated it) and are read only at an episode's last step;
PPO logs their mean over the episodes that ended in the rollout as ``episode/<name>``.

The curricula an env shares across its batch (``info["shared"]``, replicated over the
envs, e.g. the reward curriculum's factor ``cl``) are logged after each rollout as
``curriculum/<name>`` (`curriculum_metrics`).
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

EPISODE_END = "end/"
"""Prefix of the metrics that are read only at an episode's last step."""

CURRICULUM = "curriculum/"
"""Prefix of the logged shared curricula (`curriculum_metrics`)."""


def curriculum_metrics(env_state: Any) -> dict[str, Any]:
    """A batched env state's shared curricula (``info["shared"]``, leaves ``[B, ...]``
    replicated over the batch), read from its first env: ``curriculum/<name>`` for a
    float scalar, ``curriculum/<name>_<i>`` for each entry of a float vector (e.g.
    stand_turn's command ranges). Integer entries (the global step counter) are left
    out; {} for an env without ``shared``."""
    info = getattr(env_state, "info", None)
    shared = info.get("shared") if isinstance(info, dict) else None
    out: dict[str, Any] = {}
    for name, v in (shared or {}).items():
        if not jnp.issubdtype(v.dtype, jnp.floating):
            continue
        first = v[0]
        if first.ndim == 0:
            out[f"{CURRICULUM}{name}"] = first
        else:
            out.update({f"{CURRICULUM}{name}_{i}": x for i, x in enumerate(first.reshape(-1))})
    return out
