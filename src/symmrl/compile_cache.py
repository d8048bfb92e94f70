"""JAX's persistent compilation cache, for the command-line tools.

A training step of stand_turn takes 20-75 s to compile (CPU here; H100, 2026-12-13).
With the cache on, a second process running the same program loads the compiled code.
On this CPU, a tiny stand_turn run (`train --num-envs 8`) took 33.0 s the first time
and 10.6 s the second. `enable` is called by `symmrl.train`, `symmrl.eval` and
`symmrl.view`; importing symmrl as a library changes nothing.
"""

from __future__ import annotations

import os

import jax

DEFAULT = "~/.cache/symmrl/jax"


def enable(path: str | None = DEFAULT) -> str | None:
    """Turns the cache on in ``path`` (``~`` expanded, created); returns the directory in
    use. ``None`` or ``""``: leave it off. A directory the user already set (through
    ``JAX_COMPILATION_CACHE_DIR`` or ``jax.config``) is kept."""
    current = jax.config.jax_compilation_cache_dir
    if current:
        return current
    if not path:
        return None
    path = os.path.abspath(os.path.expanduser(path))
    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return path


def active() -> bool:
    """Whether JAX's persistent compilation cache is on in this process."""
    return bool(jax.config.jax_compilation_cache_dir)
