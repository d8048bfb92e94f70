"""RunLogger: one CSV row per update, sps of the latest host call (not since start)."""

import csv

import numpy as np

from symmrl.ppo import logging as rlog


def test_sps_is_the_latest_calls_rate(tmp_path):
    clock = iter([100.0, 160.0, 162.0])  # start; call 1 (compile) after 60 s; call 2 2 s
    log = rlog.RunLogger(str(tmp_path), total_updates=4, steps_per_update=1000, seeds=1,
                         progress=False, print_every=10, clock=lambda: next(clock))
    metrics = {"episode/return": np.array([1.0, 2.0])}
    log.log_updates(0, metrics)
    log.log_updates(2, metrics)
    log.close()
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert [int(r["update"]) for r in rows] == [1, 2, 3, 4]
    assert float(rows[0]["sps"]) == 2000 / 60  # first call: compile included
    assert float(rows[2]["sps"]) == 2000 / 2   # second call: its own rate
    assert float(rows[3]["wall_time"]) == 62.0


def test_a_resumed_run_gains_the_columns_newer_code_logs(tmp_path):
    """A run resumed by code that logs more metrics keeps its rows and its columns' order,
    and gets the new columns appended, empty in the earlier rows."""
    log = rlog.RunLogger(str(tmp_path), total_updates=4, steps_per_update=10, seeds=1,
                         progress=False)
    log.log_updates(0, {"episode/return": np.array([1.0, 2.0])})
    log.close()
    before = next(csv.reader(open(tmp_path / "metrics.csv")))
    log = rlog.RunLogger(str(tmp_path), total_updates=4, steps_per_update=10, seeds=1,
                         progress=False, start_update=2)
    log.log_updates(2, {"episode/return": np.array([3.0, 4.0]),
                        "curriculum/cl": np.array([0.6, 0.8])})
    log.close()
    rows = list(csv.reader(open(tmp_path / "metrics.csv")))
    assert rows[0] == before + ["curriculum/cl"]
    table = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert [r["episode/return"] for r in table] == ["1.0", "2.0", "3.0", "4.0"]
    assert [r["curriculum/cl"] for r in table] == ["", "", "0.6", "0.8"]
