"""Robot models (one module per robot) and locating the MJCF assets.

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
