"""Drops MJX's "warp is not installed" lines from stdout.

Importing ``mujoco.mjx`` (3.17) runs ``mujoco/mjx/warp/__init__.py``, which prints

  Failed to import warp: No module named 'warp'
  Failed to import mujoco_warp: No module named 'warp'

on stdout when the optional Warp backend is not installed, so every symmrl command's
piped output starts with them. `install` (called by ``import symmrl``) adds an import
hook for that one module only: while it executes, stdout goes through `LineFilter`, which
drops exactly these two lines and passes every other line on unchanged (a Warp that is
installed but fails, e.g. ``Failed to import warp: <CUDA error>``, still shows). The hook
removes itself after that import and costs nothing until then; it does nothing if MJX
was imported before symmrl.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import io
import re
import sys

MODULE = "mujoco.mjx.warp"
NOT_INSTALLED = re.compile(r"Failed to import (mujoco_)?warp: No module named '(warp|mujoco_warp)'")
"""The lines dropped: whole lines only, and only the 'not installed' case."""


class LineFilter(io.TextIOBase):
    """A text stream that writes whole lines to ``out`` except those matching `NOT_INSTALLED`."""

    def __init__(self, out):
        self.out, self.pending = out, ""

    def writable(self) -> bool:
        return True

    def write(self, s: str) -> int:
        self.pending += s
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            if not NOT_INSTALLED.fullmatch(line):
                self.out.write(line + "\n")
        return len(s)

    def flush(self) -> None:
        if self.pending and not NOT_INSTALLED.fullmatch(self.pending):
            self.out.write(self.pending)
        self.pending = ""
        self.out.flush()


class _Loader(importlib.abc.Loader):
    def __init__(self, inner):
        self.inner = inner

    def create_module(self, spec):
        return self.inner.create_module(spec)

    def exec_module(self, module):
        filt = LineFilter(sys.stdout)
        try:
            with contextlib.redirect_stdout(filt):
                self.inner.exec_module(module)
        finally:
            filt.flush()

    def __getattr__(self, name):  # get_resource_reader, is_package, ...
        return getattr(self.inner, name)


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != MODULE:
            return None
        uninstall()
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _Loader(spec.loader)
        return spec


_FINDER = _Finder()


def install() -> None:
    """Adds the import hook (once), unless MJX is already imported."""
    if MODULE not in sys.modules and _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)


def uninstall() -> None:
    if _FINDER in sys.meta_path:
        sys.meta_path.remove(_FINDER)
