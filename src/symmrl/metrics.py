"""Naming conventions of the metrics an env reports (`State.metrics`), shared by the envs
that write them and PPO, which logs them.

Every metric is logged as ``env/<name>``, its mean over the rollout's steps and envs,
except those named ``end/<name>`` (`EPISODE_END`): they describe how an episode ended
(e.g. which cause or body terminated it) and are read only at an episode's last step;
PPO logs their mean over the episodes that ended in the rollout as ``episode/<name>``.
"""

EPISODE_END = "end/"
"""Prefix of the metrics that are read only at an episode's last step."""
