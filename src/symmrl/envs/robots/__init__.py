"""Robots as values and locating their MJCF assets (`assets/mjcf`).

`symmrl.envs.robots.base.Robot` is the frozen dataclass; each robot module
(`symmrl.envs.robots.cyberdog2`) builds one from its named constants. `asset_path` is
the one function through which every MJCF file is found.

The package is installed editable, so the assets are found by walking up from this
file; ``SYMMRL_ASSETS`` is deliberately not consulted (no hidden global state).
"""

from __future__ import annotations

import functools
import pathlib


@functools.cache
def assets_root() -> pathlib.Path:
    """The ``assets/mjcf`` directory of the repository containing this package."""
    here = pathlib.Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "assets" / "mjcf"
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"no assets/mjcf directory above {here}; symmrl must be installed editable "
        "(pip install -e .) from a checkout that contains assets/mjcf")


def asset_path(*parts: str) -> pathlib.Path:
    """Path of a file under ``assets/mjcf``; raises FileNotFoundError if it is missing."""
    path = assets_root().joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"missing asset {path}")
    return path
