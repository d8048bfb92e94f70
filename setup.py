"""Build step: copy the top-level data files into the package of a built wheel.

The checkout keeps the robot MJCF in ``assets/mjcf/`` and the YAML presets in
``configs/``; a wheel gets them as ``symmrl/_data/mjcf/`` and ``symmrl/_data/configs/``,
where `symmrl.assets` finds them. Editable installs read the checkout's directories
directly, so nothing is copied for them. Everything else is in pyproject.toml.
"""

import pathlib
import shutil

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = pathlib.Path(__file__).resolve().parent
DATA = {"mjcf": HERE / "assets" / "mjcf", "configs": HERE / "configs"}
"""``symmrl/_data/<kind>`` <- this directory of the checkout (the names of symmrl.assets)."""


def data_files() -> dict[str, pathlib.Path]:
    """``{path inside the package: source file}`` of every data file a wheel carries."""
    out = {}
    for kind, src in DATA.items():
        for f in sorted(src.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts and f.suffix != ".pyc":
                out[str(pathlib.PurePosixPath("_data", kind, *f.relative_to(src).parts))] = f
    return out


class BuildPyWithData(build_py):
    """`build_py` that also copies `data_files` into the built ``symmrl`` package."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for rel, src in data_files().items():
            dst = pathlib.Path(self.build_lib, "symmrl", rel)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)


if __name__ == "__main__":
    setup(cmdclass={"build_py": BuildPyWithData})
