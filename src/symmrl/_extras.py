"""Optional dependencies: importing one names the ``pip install symmrl[EXTRA]`` that brings it.

The extras (pyproject.toml): ``viz`` rerun-sdk (`symmrl.view`), ``wandb`` (``symmrl.train --wandb-project``), ``video``
imageio-ffmpeg (``symmrl.view --mp4``), ``plot`` matplotlib (`symmrl.plot`), ``gym``
gymnasium (`symmrl.envs.gym_vector`), ``tb`` tensorboard (the viewer of a run's
``tb/``), ``brax``, ``cuda12`` (a CUDA build of jax), ``all``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

PACKAGES = {"rerun": "rerun-sdk", "matplotlib": "matplotlib", "gymnasium": "gymnasium",
            "mujoco_playground": "playground", "imageio_ffmpeg": "imageio-ffmpeg", "wandb": "wandb"}
"""Module -> the distribution that provides it (for the message)."""


def require(module: str, extra: str) -> ModuleType:
    """``import module``; if it is not installed, an ImportError whose message is one line
    naming the extra to install. Errors inside an installed module are not changed."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        top = module.partition(".")[0]
        if e.name not in (top, module):  # the package is there; something inside it failed
            raise
        raise ImportError(f"{PACKAGES.get(top, top)} is not installed; pip install "
                          f"'symmrl[{extra}]'", name=top) from e
