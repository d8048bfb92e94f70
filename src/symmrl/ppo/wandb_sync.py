"""Optional Weights & Biases logging: a run's TensorBoard scalars, synced to a W&B run.

``python -m symmrl.train --wandb-project NAME`` calls `start` before the run's
TensorBoard writer exists: ``wandb.init(sync_tensorboard=True)`` patches tensorboardX,
so every scalar written to ``RUN_DIR/tb`` (the ``metrics.csv`` columns, with the same
tags and the update's env steps as the step) also goes to W&B, with the run's config.
The W&B run is named after the run directory and its id is kept in
``RUN_DIR/wandb_id``, so ``--resume`` continues the same W&B run. ``WANDB_MODE=offline``
logs into ``RUN_DIR/wandb`` without an account (``wandb sync`` uploads it later);
``WANDB_ENTITY`` picks the team. Needs ``pip install 'symmrl[wandb]'``.
"""

from __future__ import annotations

import os
from typing import Any

from symmrl._extras import require

ID_FILE = "wandb_id"


def start(project: str, run_dir: str, config: dict[str, Any]) -> Any:
    """Starts (or, for a resumed run, continues) the W&B run of ``run_dir``; returns it."""
    wandb = require("wandb", "wandb")
    path = os.path.join(run_dir, ID_FILE)
    if os.path.exists(path):
        with open(path) as f:
            run_id = f.read().strip()
    else:
        run_id = wandb.util.generate_id()
        with open(path, "w") as f:
            f.write(run_id + "\n")
    return wandb.init(project=project, name=os.path.basename(os.path.normpath(run_dir)),
                      id=run_id, resume="allow", config=config, dir=run_dir,
                      sync_tensorboard=True)
