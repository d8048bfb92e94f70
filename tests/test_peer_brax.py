"""benchmarks/peer_brax.py: a --tiny run trains both trainers and writes a complete JSON."""

import json
import math
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


@pytest.mark.slow
def test_tiny_run_of_both_trainers(tmp_path):
    """``--tiny`` (32 envs, 6 updates of 32 x 24 steps, 2 per host call, 50-step episodes,
    8 eval envs): for brax and symmrl a row per host call, positive steps/s, a finite
    learning curve and evaluation, finite final parameters. 2-2.5 min on 2 shared CPU
    cores, nearly all of it compiling (each trainer's program; one eval program per
    turn direction, shared by both)."""
    out = tmp_path / "peer.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT / "src"), *filter(None, [os.environ.get("PYTHONPATH")])])}
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "peer_brax.py"), "--tiny",
                          "--out", str(out)], capture_output=True, text=True, env=env,
                         timeout=1200)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    res = json.loads(out.read_text())
    steps = 6 * 32 * 24
    assert set(res["trainers"]) == {"brax", "symmrl"}
    for name, t in res["trainers"].items():
        assert t["steps"] == steps, name
        assert [r["steps"] for r in t["rows"]] == [steps // 3, 2 * steps // 3, steps], name
        assert t["steps_per_s_end_to_end"] > 0 and t["steps_per_s_after_compile"] > 0, name
        assert t["steps_per_s_after_compile"] > t["steps_per_s_end_to_end"], name
        assert 0 < t["compile_s"] < t["wall_s"], name
        assert t["params_finite"], name
        assert t["curve"], name  # episodes of 50 steps end within the 144 steps per env
        assert all(_finite(c["return"]) and _finite(c["length"]) and c["steps"] <= steps
                   for c in t["curve"]), (name, t["curve"])
        ev = res["eval"][name]
        for side in ("left", "right"):  # every env finished its one counted episode
            assert ev[side]["episodes"] == 8, (name, ev)
            assert _finite(ev[side]["heading_error_all"]) and _finite(ev[side]["cot"]), ev
        assert _finite(ev["rsi"]["heading_error_all"]), ev
    assert res["brax_settings"]["vf_loss_coefficient"] == 2.0  # brax halves its value loss
    assert res["brax_settings"]["num_evals"] == 4  # host calls + 1 (brax counts an initial eval)
    assert _finite(res["ratio"]["after_compile"]) and res["ratio"]["after_compile"] > 0
    assert {d[0] for d in res["differences"]} >= {"dual clip", "time-limit steps"}
    assert "| symmrl | 4,608 |" in run.stdout and "symmrl / brax steps/s" in run.stdout
