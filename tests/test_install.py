"""Packaging: the wheel carries the MJCF and presets, a non-editable install works outside
the repository, optional extras name themselves, and MJX's warp lines stay off stdout."""

import importlib.util
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap
import zipfile

import pytest

from symmrl import _extras, _quiet_mjx, assets

REPO = pathlib.Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "src", "assets", "configs")


def _has_bdist_wheel() -> bool:
    return importlib.util.find_spec("setuptools.command.bdist_wheel") is not None


def _build_wheel(tmp: pathlib.Path) -> pathlib.Path:
    """The wheel of a copy of the checkout (offline: no build isolation, no index)."""
    if not _has_bdist_wheel():
        pytest.skip("needs setuptools >= 77 in this environment (pip install -e '.[dev]')")
    src = tmp / "src_copy"
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy(REPO / name, src / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "--no-build-isolation", "--no-index", "-w", str(tmp / "dist"), str(src)],
                   check=True, capture_output=True, text=True)
    (wheel,) = (tmp / "dist").glob("symmrl-*.whl")
    return wheel


def _tracked(*dirs: str) -> set[str]:
    out = subprocess.run(["git", "-C", str(REPO), "ls-files", *dirs], capture_output=True,
                         text=True)
    if out.returncode:
        pytest.skip("not a git checkout")
    return set(out.stdout.split())


def test_assets_resolve_in_the_checkout():
    assert assets.root("mjcf") == REPO / "assets" / "mjcf"
    assert assets.path("cyberdog2", "scene_flat.xml").is_file()
    assert {"probe", "stand_turn"} <= set(assets.preset_names())
    assert assets.preset("stand_turn") == str(REPO / "configs" / "stand_turn.yaml")
    assert assets.preset("probe.yaml") == str(REPO / "configs" / "probe.yaml")
    with pytest.raises(ValueError, match="no such file, and no preset of that name; presets: "
                       "door, door_reference, dribble, probe, slope, slope_reference, "
                       "stand_turn, stand_turn_reference$"):
        assets.preset("nope")
    with pytest.raises(ValueError, match="unknown data kind 'meshes'; choose one of: mjcf"):
        assets.root("meshes")


def test_wheel_carries_every_mjcf_file_and_preset(tmp_path):
    """~2 s: setup.py's build step copies assets/mjcf and configs/*.yaml into the wheel."""
    wheel = _build_wheel(tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    want = {f"symmrl/_data/mjcf/{f.removeprefix('assets/mjcf/')}"
            for f in _tracked("assets/mjcf")}
    want |= {f"symmrl/_data/configs/{f.removeprefix('configs/')}"
             for f in _tracked("configs") if f.endswith(".yaml")}
    assert want and want <= names, sorted(want - names)
    assert sum(n.endswith(".xml") for n in names) >= 2
    assert sum(n.endswith(".yaml") for n in names) >= 5


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_repo(tmp_path):
    """Builds the wheel, installs it (not editable, offline) in a fresh venv that borrows
    this environment's dependencies, and from a directory outside the repo builds and
    steps stand_turn and finds the presets by name, then trains (probe), evaluates and
    views with the README's commands. About 2 min on 2 cores."""
    wheel = _build_wheel(tmp_path)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True, check=True)
    deps = [p for p in sys.path if p.endswith("site-packages")]
    # plain paths: this environment's packages, without its (editable) symmrl finder
    pathlib.Path(site.stdout.strip(), "_deps.pth").write_text("\n".join(deps) + "\n")
    pip = [sys.executable, "-m", "pip", "--python", str(py)]
    subprocess.run([*pip, "install", "-q", "--no-index", "--no-deps", str(wheel)], check=True)
    check = subprocess.run([*pip, "check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    away = tmp_path / "elsewhere"
    away.mkdir()
    script = textwrap.dedent("""
        import jax, jax.numpy as jnp, symmrl
        from symmrl import assets, envs, train
        assert symmrl.__file__.startswith(VENV), symmrl.__file__
        assert "_data" in str(assets.root("mjcf")), assets.root("mjcf")
        env = envs.make("stand_turn", num_envs=2)
        s = jax.jit(env.reset)(jax.random.PRNGKey(0))
        s = jax.jit(env.step)(s, jnp.zeros((2, env.action_size)))
        assert bool(jnp.isfinite(s.obs).all())
        cfg, _ = train.parse_args(["--config", "stand_turn"])
        assert cfg.ppo.num_envs == 8192 and cfg.task == "stand_turn"
        # a preset that extends one that extends another, inside the wheel
        cfg, _ = train.parse_args(["--config", "door_reference"])
        assert (cfg.task, cfg.ppo.num_envs, cfg.ppo.std_param) == ("door", 8192, "raw")
        print("stepped", s.obs.shape)
    """).replace("VENV", repr(str(venv)))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([str(py), "-c", script], cwd=away, capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.startswith("stepped (2, "), out.stdout
    assert "Failed to import" not in out.stdout
    # the README's commands from outside the repo: train, evaluate, view
    for cmd, made in [
        (["symmrl.train", "--task", "probe", "--config", "probe", "--total-steps", "6144",
          "--out", "runs", "--name", "p", "--no-progress"], "runs/p/policy/policy.yaml"),
        (["symmrl.eval", "--run", "runs/p"], "runs/p/eval.json"),
        (["symmrl.view", "--task", "stand_turn", "--actions", "zero", "--steps", "3",
          "--no-twin", "--out", "r.rrd"], "r.rrd"),
    ]:
        out = subprocess.run([str(py), "-m", *cmd], cwd=away, capture_output=True,
                             text=True, env=env, timeout=600)
        assert out.returncode == 0, (cmd, out.stdout[-2000:], out.stderr[-2000:])
        assert (away / made).exists(), (cmd, made)


def test_mjx_warp_lines_stay_off_stdout():
    code = "import symmrl\nfrom mujoco import mjx\nprint('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "ok\n"
    assert "Failed to import" not in out.stderr


def test_warp_filter_drops_only_the_not_installed_lines():
    class Sink:
        text = ""

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    sink = Sink()
    f = _quiet_mjx.LineFilter(sink)
    f.write("Failed to import warp: No module named 'warp'\n")
    f.write("Failed to import mujoco_warp: No module named 'warp'\nFailed to import warp: ")
    f.write("CUDA driver too old\nother output\n")
    f.write("tail")
    f.flush()
    assert sink.text == "Failed to import warp: CUDA driver too old\nother output\ntail"


def test_missing_extra_names_itself(monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import of rerun fails as if missing
    with pytest.raises(ImportError, match=r"^rerun-sdk is not installed; pip install "
                       r"'symmrl\[viz\]'$"):
        _extras.require("rerun", "viz")
    assert _extras.require("json", "none").__name__ == "json"


def test_view_and_plot_say_which_extra(monkeypatch, capsys, tmp_path):
    from symmrl import plot, view

    monkeypatch.setitem(sys.modules, "rerun", None)
    assert view.main(["--task", "toy", "--out", str(tmp_path / "x.rrd")]) == 1
    assert capsys.readouterr().err == ("error: rerun-sdk is not installed; pip install "
                                       "'symmrl[viz]'\n")
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    run = tmp_path / "r"
    run.mkdir()
    (run / "metrics.csv").write_text("update,env_steps,seed,episode/return\n1,10,0,1.0\n")
    assert plot.main([str(run), "--out", str(tmp_path / "c.png")]) == 1
    assert "pip install 'symmrl[plot]'" in capsys.readouterr().err


def test_dev_extra_installs_what_the_tests_import():
    """The README's test command needs these; pyproject's [dev] must bring them."""
    import tomllib

    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    dev = " ".join(extras["dev"])
    for extra in ("viz", "video", "plot", "gym"):
        assert extra in dev.split("symmrl[")[1], extra
    for name in ("viz", "video", "plot", "gym", "tb", "cuda12", "all", "brax"):
        assert name in extras
    card = ("rerun-sdk", "imageio-ffmpeg", "matplotlib", "gymnasium", "brax", "tensorboard")
    everything = " ".join(sum(extras.values(), []))
    assert all(p in everything for p in card)
