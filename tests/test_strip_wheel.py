"""benchmarks/strip_wheel.py: the mujoco wheel a device call carries, without the parts
no training machine imports; the rest and its RECORD stay consistent."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "strip_wheel.py"
KEEP = ("mujoco/__init__.py", "mujoco/_structs.so", "mujoco/experimental.txt",
        "mujoco-3.17.0.dist-info/METADATA")
DROP = ("mujoco/experimental/studio/window.so", "mujoco/experimental/__init__.py",
        "mujoco/_render_filament.cpython-312-x86_64-linux-gnu.so")
RECORD = "mujoco-3.17.0.dist-info/RECORD"


def _wheel(path: Path) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name in (*KEEP, *DROP):
            z.writestr(name, f"content of {name}\n" * 50)
        z.writestr(RECORD, "".join(f"{n},sha256=x,1\n" for n in (*KEEP, *DROP)) + f"{RECORD},,\n")


def _strip(path: Path) -> str:
    run = subprocess.run([sys.executable, str(SCRIPT), str(path)], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return run.stdout


def test_strip_drops_the_unused_parts_and_their_record_lines(tmp_path):
    whl = tmp_path / "mujoco-3.17.0-cp312-cp312-manylinux_2_28_x86_64.whl"
    _wheel(whl)
    before = whl.stat().st_size
    assert "dropped 3 members" in _strip(whl)
    with zipfile.ZipFile(whl) as z:
        assert z.testzip() is None
        assert set(z.namelist()) == {*KEEP, RECORD}
        for name in KEEP:
            assert z.read(name).decode() == f"content of {name}\n" * 50
        record = [ln.split(",", 1)[0] for ln in z.read(RECORD).decode().splitlines()]
    assert record == [*KEEP, RECORD]
    assert whl.stat().st_size < before
    # a stripped wheel is left as it is
    stripped = whl.read_bytes()
    assert "nothing to drop" in _strip(whl)
    assert whl.read_bytes() == stripped
