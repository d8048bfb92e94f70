"""Robots as values and locating their MJCF assets (`assets/mjcf`).

`symmrl.envs.robots.base.Robot` is the frozen dataclass; each robot module
(`symmrl.envs.robots.cyberdog2`) builds one from its named constants. `asset_path` is
the one function through which every MJCF file is found (it resolves through
`symmrl.assets`, so an installed wheel finds its own copy).

The files are those of `symmrl.assets` (``assets/mjcf`` of a checkout, or the copy in a
built wheel); ``SYMMRL_ASSETS`` is deliberately not consulted (no hidden global state).
"""

from __future__ import annotations

import pathlib

from symmrl import assets


def assets_root() -> pathlib.Path:
    """The MJCF directory (`symmrl.assets.root`)."""
    return assets.root("mjcf")


def asset_path(*parts: str) -> pathlib.Path:
    """Path of a file under the MJCF directory; raises FileNotFoundError if it is missing."""
    return assets.path(*parts)
