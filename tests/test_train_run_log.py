"""RunLog: config.yaml, metrics.csv rows with a growing set of columns, TensorBoard scalars."""

from __future__ import annotations

import csv

import yaml

from rpgkit.train.run_log import RunLog


def test_metrics_rows_keep_every_column(tmp_path):
    log = RunLog(tmp_path / "run")
    log.write_config({"config": {"num_envs": 4}, "skills": ["punch"]})
    assert yaml.safe_load((tmp_path / "run/config.yaml").read_text())["skills"] == ["punch"]
    log.append({"iteration": 1, "mean_reward": 0.5}, 1)
    log.append({"iteration": 2, "mean_reward": 0.25, "kl": 0.01}, 2)  # a new column: the file gets it
    log.append({"iteration": 3, "kl": 0.02}, 3)  # a missing column stays empty
    log.flush()
    with (tmp_path / "run/metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["iteration", "mean_reward", "kl"]
    assert [r["iteration"] for r in rows] == ["1", "2", "3"]
    assert rows[0]["kl"] == "" and rows[1]["kl"] == "0.01" and rows[2]["mean_reward"] == ""
    assert any((tmp_path / "run/tb").iterdir())
