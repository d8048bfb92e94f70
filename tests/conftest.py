"""Test-session settings."""

import pytest

from symmrl import compile_cache


@pytest.fixture(autouse=True)
def _no_persistent_compile_cache(monkeypatch):
    """The CLIs turn on JAX's persistent cache in ~/.cache; tests call them in-process and
    must not write there (and a shared cache would make tests depend on earlier runs).
    tests/test_compile_cache.py checks the real `enable` in subprocesses."""
    monkeypatch.setattr(compile_cache, "enable", lambda path=None: None)
