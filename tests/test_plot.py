"""symmrl.plot: curves from metrics.csv (mean over seeds), clear error on a bad metric."""

import os

import pytest
import yaml

from symmrl import plot
from symmrl.plot import main, read_curve


def _run(tmp_path, name, variant):
    d = tmp_path / name
    d.mkdir()
    (d / "config.yaml").write_text(yaml.safe_dump({"variant": variant, "task": "probe",
                                                   "seeds": 2}))
    rows = ["update,env_steps,seed,episode/return"]
    for u in range(3):
        rows += [f"{u},{(u + 1) * 100},0,{u}", f"{u},{(u + 1) * 100},1,{u + 2}",]
    rows.append("3,400,0,nan")
    (d / "metrics.csv").write_text("\n".join(rows) + "\n")
    return str(d)


def test_curve_mean_over_seeds_and_plot(tmp_path, capsys):
    a = _run(tmp_path, "a", "eqic")
    steps, mean, lo, hi = read_curve(a, "episode/return")
    assert steps == [100.0, 200.0, 300.0]
    assert mean == [1.0, 2.0, 3.0] and lo == [0.0, 1.0, 2.0] and hi == [2.0, 3.0, 4.0]
    out = tmp_path / "c.png"
    assert main([a, _run(tmp_path, "b", "ppo"), "--out", str(out)]) == 0
    assert os.path.getsize(out) > 1000
    two = tmp_path / "two.png"  # one panel per metric
    assert main([a, "--metric", "episode/return", "episode/return", "--out", str(two)]) == 0
    assert _png_size(two)[0] == 2 * _png_size(out)[0]  # two panels side by side


def _png_size(path):
    head = open(path, "rb").read(24)
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_unknown_metric_is_an_error(tmp_path, capsys):
    assert main([_run(tmp_path, "a", "aug"), "--metric", "nope", "--out",
                 str(tmp_path / "x.png")]) == 2
    assert "no column 'nope'" in capsys.readouterr().err


def test_labels_and_log_axes(tmp_path, capsys):
    a, b = _run(tmp_path, "a", "aug"), _run(tmp_path, "b", "aug")
    out = tmp_path / "l.png"
    assert main([a, b, "--labels", "aug, weighted", "aug, plain", "--log", "episode/return",
                 "--out", str(out)]) == 0
    assert os.path.getsize(out) > 1000
    with pytest.raises(SystemExit) as e:
        main([a, b, "--labels", "only one", "--out", str(out)])
    assert e.value.code == 2
    assert "got 1 labels for 2 runs" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main([a, "--log", "loss/value", "--out", str(out)])
    assert e.value.code == 2
    assert "--log names metrics not plotted: loss/value" in capsys.readouterr().err


def test_columns_logged_on_some_rows_only(tmp_path):
    """An evaluation column (`train --eval-every`) is empty on the other updates."""
    d = tmp_path / "e"
    d.mkdir()
    (d / "metrics.csv").write_text("update,env_steps,seed,eval/all/return\n1,100,0,\n"
                                   "2,200,0,5.0\n3,300,0,\n4,400,0,7.0\n")
    steps, mean, _, _ = read_curve(str(d), "eval/all/return")
    assert steps == [200.0, 400.0] and mean == [5.0, 7.0]


def _same_run(path, variant="eqic"):
    path.mkdir(parents=True)
    (path / "config.yaml").write_text(yaml.safe_dump({"variant": variant, "task": "probe",
                                                      "seeds": 1}))
    (path / "metrics.csv").write_text("update,env_steps,seed,episode/return\n1,10,0,1.0\n")
    return str(path)


def test_legend_tells_runs_of_the_same_settings_apart_by_directory(tmp_path):
    a, b = _same_run(tmp_path / "a"), _same_run(tmp_path / "b")
    c = _same_run(tmp_path / "c", "ppo")
    assert plot.labels([a, b, c]) == ["eqic (probe, 1 seed(s)): a",
                                      "eqic (probe, 1 seed(s)): b", "ppo (probe, 1 seed(s))"]
    d = _same_run(tmp_path / "x" / "a")  # the same last component: the whole path
    assert plot.labels([a, d]) == [f"eqic (probe, 1 seed(s)): {a}",
                                   f"eqic (probe, 1 seed(s)): {d}"]
    assert main([a, b, "--out", str(tmp_path / "p.png")]) == 0


def test_pool_runs_of_the_same_label(tmp_path, capsys):
    a, b = _run(tmp_path, "a", "eqic"), _run(tmp_path, "b", "eqic")
    rows = (tmp_path / "b" / "metrics.csv").read_text().splitlines()
    # run b: every value +4, and one step fewer (steps are pooled where all runs have them)
    shifted = [rows[0]] + [",".join(r.split(",")[:3] + [str(float(r.split(",")[3]) + 4)])
                           for r in rows[1:5]]
    (tmp_path / "b" / "metrics.csv").write_text("\n".join(shifted) + "\n")
    steps, mean, lo, hi = plot.pool_curves([read_curve(a, "episode/return"),
                                            read_curve(b, "episode/return")])
    assert steps == [100.0, 200.0]
    assert mean == [3.0, 4.0] and lo == [1.0, 2.0] and hi == [5.0, 6.0]
    single = read_curve(a, "episode/return")
    assert plot.pool_curves([single]) == single
    out = tmp_path / "p.png"
    assert main([a, b, "--labels", "eqic", "eqic", "--pool", "--out", str(out)]) == 0
    assert os.path.getsize(out) > 1000


def test_stacked_levels_one_panel_per_run(tmp_path, capsys):
    d = tmp_path / "slope"
    d.mkdir()
    (d / "config.yaml").write_text(yaml.safe_dump({"variant": "eqic", "task": "slope",
                                                   "seeds": 1}))
    # level_1 is missing at step 200: the stack keeps the steps where both were logged
    (d / "metrics.csv").write_text("update,env_steps,seed,env/terrain/level_0,env/terrain/"
                                   "level_1\n0,100,0,0.75,0.25\n1,200,0,0.5,\n2,300,0,0.25,0.75\n")
    steps, ys = plot.stacked_curves(str(d), ["env/terrain/level_0", "env/terrain/level_1"])
    assert steps == [100.0, 300.0] and ys == [[0.75, 0.25], [0.25, 0.75]]
    assert plot._short(["env/terrain/level_0", "env/terrain/level_1"]) == (
        "env/terrain", ["level_0", "level_1"])
    one, two = tmp_path / "one.png", tmp_path / "two.png"
    args = ["--stack", "--metric", "env/terrain/level_0", "env/terrain/level_1"]
    assert main([str(d), *args, "--out", str(one)]) == 0
    assert main([str(d), str(d), "--labels", "a", "b", *args, "--out", str(two)]) == 0
    assert _png_size(two)[0] == 2 * _png_size(one)[0]  # a panel per run
    assert main([str(d), *args[:-1], "nope", "--out", str(one)]) == 2
    assert "no column 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([str(d), *args, "--pool", "--out", str(one)])
