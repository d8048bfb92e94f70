"""The package's data files, the robot MJCF and the YAML presets, found in a checkout or a wheel.

A checkout keeps them at the top level, ``assets/mjcf/`` and ``configs/``. A built wheel
(``pip install .``, a git URL, an index) carries copies inside the package, at
``symmrl/_data/mjcf/`` and ``symmrl/_data/configs/``, put there by the build step in
``setup.py``. `root` is the one place that decides which: the installed copy if the
package has one (`importlib.resources`), else the checkout that holds this package
(editable installs and ``PYTHONPATH=src``).

  symmrl.assets.path("cyberdog2", "scene_flat.xml")   # an MJCF file
  symmrl.assets.preset("stand_turn")                   # configs/stand_turn.yaml
  symmrl.assets.preset_names()                         # ('door', ..., 'stand_turn')
"""

from __future__ import annotations

import functools
import importlib.resources
import os
import pathlib
from collections.abc import Sequence

__all__ = ["path", "preset", "preset_names", "root", "shipped_preset"]

KINDS = {"mjcf": ("assets", "mjcf"), "configs": ("configs",)}
"""Data kind -> its directory in a checkout; in the package it is ``_data/<kind>``."""


@functools.cache
def root(kind: str) -> pathlib.Path:
    """The directory of ``kind`` (``"mjcf"`` or ``"configs"``).

    Raises:
      ValueError: an unknown kind.
      FileNotFoundError: neither the package nor a checkout around it has the files.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown data kind {kind!r}; choose one of: {', '.join(KINDS)}")
    packaged = importlib.resources.files("symmrl").joinpath("_data", kind)
    if packaged.is_dir():
        return pathlib.Path(str(packaged))
    checkout = pathlib.Path(__file__).resolve().parents[2]  # <checkout>/src/symmrl/assets.py
    candidate = checkout.joinpath(*KINDS[kind])
    if (checkout / "pyproject.toml").is_file() and candidate.is_dir():
        return candidate
    raise FileNotFoundError(
        f"symmrl's {kind} files are missing: neither {packaged} (a built wheel) nor "
        f"{candidate} (a checkout) exists; reinstall symmrl (pip install symmrl, or "
        f"pip install -e . in a checkout)")


def path(*parts: str) -> pathlib.Path:
    """A file under the MJCF directory, e.g. ``path("cyberdog2", "cyberdog2.xml")``.

    Raises:
      FileNotFoundError: if it is missing.
    """
    p = root("mjcf").joinpath(*parts)
    if not p.exists():
        raise FileNotFoundError(f"missing asset {p}")
    return p


def preset_names() -> tuple[str, ...]:
    """The shipped YAML presets, by name (file name without ``.yaml``), sorted."""
    return tuple(sorted(p.stem for p in root("configs").glob("*.yaml")))


def shipped_preset(name: str) -> str | None:
    """The file of the shipped preset ``name`` (``stand_turn`` or ``stand_turn.yaml``), or
    None if there is no such preset."""
    name = name.removesuffix(".yaml")
    if os.sep not in name and name in preset_names():
        return str(root("configs") / f"{name}.yaml")
    return None


def preset(name_or_path: str, listed: Sequence[str] | None = None) -> str:
    """The YAML file of ``--config``: an existing file as given, else a shipped preset by
    name (``stand_turn`` or ``stand_turn.yaml``).

    Args:
      name_or_path: a path, or a preset name.
      listed: the preset names an error message lists (default: all).

    Raises:
      ValueError: neither a file nor a preset (the message lists the presets).
    """
    if os.path.isfile(name_or_path):
        return name_or_path
    path = shipped_preset(name_or_path)
    if path is not None:
        return path
    raise ValueError(f"--config {name_or_path}: no such file, and no preset of that name; "
                     f"presets: {', '.join(preset_names() if listed is None else listed)}")
