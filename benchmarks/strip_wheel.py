"""Drops the parts of a wheel that a training machine never imports, in place, so that the
wheels a device call carries leave more of its 64 MiB to the tree (benchmarks/gpu_wheels.sh).

    python3 benchmarks/strip_wheel.py .whl/gpu/mujoco-3.17.0-cp312-*.whl

For mujoco 3.17.0 (`DROP`): ``mujoco/experimental/`` (MuJoCo Studio, Dear ImGui, ImPlot
and the web viewer: 15.8 MB of the 26.6 MB cp312 wheel, compressed) and the Filament
renderer ``mujoco/_render_filament*.so`` (1.9 MB, loaded only by ``mujoco.mjrf``): the
wheel becomes 9.0 MB. ``import mujoco``, MJX, the classic ``mujoco.Renderer`` and
``mujoco.viewer`` import none of them: the same stripping of the cp311 wheel, installed
with ``pip install --no-deps --target`` as benchmarks/device_setup.sh does, passed
tests/test_view.py, test_golden.py and test_door.py here (31 tests, session 20). The
dropped files leave the wheel's ``RECORD`` too, so the wheel stays self-consistent; a
wheel with nothing to drop is left as it is. Prints what it dropped.
"""

from __future__ import annotations

import os
import sys
import zipfile

DROP = ("mujoco/experimental/", "mujoco/_render_filament")
"""Prefixes of the archive members dropped from a mujoco wheel."""


def dropped(name: str, drop: tuple[str, ...] = DROP) -> bool:
    return name.startswith(drop)


def strip(path: str, drop: tuple[str, ...] = DROP) -> tuple[int, int]:
    """Rewrites the wheel at ``path`` without the members under ``drop``; returns
    ``(members dropped, compressed bytes saved)``."""
    with zipfile.ZipFile(path) as z:
        infos = z.infolist()
        gone = [i for i in infos if dropped(i.filename, drop)]
        if not gone:
            return 0, 0
        tmp = f"{path}.tmp-{os.getpid()}"
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out:
                for i in infos:
                    if dropped(i.filename, drop):
                        continue
                    data = z.read(i.filename)
                    if i.filename.endswith(".dist-info/RECORD"):
                        lines = data.decode().splitlines(keepends=True)
                        data = "".join(ln for ln in lines
                                       if not dropped(ln.split(",", 1)[0], drop)).encode()
                    out.writestr(i, data, compress_type=zipfile.ZIP_DEFLATED)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
    return len(gone), sum(i.compress_size for i in gone)


def main(paths: list[str]) -> int:
    for p in paths:
        n, saved = strip(p)
        print(f"{os.path.basename(p)}: dropped {n} members, {saved / 1e6:.1f} MB"
              if n else f"{os.path.basename(p)}: nothing to drop")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
