"""benchmarks/jaxcache.sh: the compilation cache that GPU calls bring back and carry.

`pack_jaxcache` packs the cache into $OUT/jaxcache.tgz, again only when an entry is newer
than the last packing, and works in the scripts run as `bash benchmarks/...` (exported)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tarfile
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "jaxcache.sh"

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _bash(cmd: str, env: dict) -> str:
    run = subprocess.run(["bash", "-c", f"source {SCRIPT} >/dev/null; {cmd}"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return run.stdout


def _names(tgz: Path) -> set[str]:
    with tarfile.open(tgz) as t:
        return {os.path.normpath(m.name) for m in t.getmembers() if m.isfile()}


def test_pack_only_when_new_entries_and_in_child_scripts(tmp_path):
    cache, out = tmp_path / "cache", tmp_path / "out"
    out.mkdir()
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(cache), "OUT": str(out)}
    _bash("true", env)
    assert cache.is_dir()  # created by sourcing
    (cache / "jit_a-cache").write_bytes(b"a" * 100)
    assert "packed: 1 files" in _bash("pack_jaxcache", env)
    tgz = out / "jaxcache.tgz"
    assert _names(tgz) == {"jit_a-cache"}
    stamp = tgz.stat().st_mtime_ns
    assert "packed" not in _bash("pack_jaxcache", env)  # nothing new: left alone
    assert tgz.stat().st_mtime_ns == stamp
    (cache / "jit_b-cache").write_bytes(b"b" * 100)
    os.utime(cache / "jit_b-cache", ns=(stamp + 10**9, stamp + 10**9))
    # as gpu_screen.sh calls it: a child bash sees the exported function
    assert "packed: 2 files" in _bash("bash -c pack_jaxcache", env)
    assert _names(tgz) == {"jit_a-cache", "jit_b-cache"}
    env.pop("OUT")
    assert _bash("pack_jaxcache && echo ok", env).strip() == "ok"  # no $OUT: a no-op
