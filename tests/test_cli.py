"""The ``aae`` commands run and print what they promise."""

from __future__ import annotations

from agent_aware_envs import ENV_IDS
from agent_aware_envs.cli import main


def test_tasks_prints_a_row_per_task(capsys):
    main(["tasks", "--seconds", "0.2"])
    out = capsys.readouterr().out
    for env_id in ENV_IDS:
        assert env_id in out
    assert "sim steps/s" in out and "revolute" in out


def test_bench_env_prints_both_rates_and_their_ratio(capsys):
    main(["bench", "env", "--steps", "20"])
    out = capsys.readouterr().out
    assert "raw sapien scene.step()" in out and "env.step()" in out and "ratio" in out


def test_bench_controller_prints_rates_at_both_sample_counts(capsys):
    main(["bench", "controller", "--seconds", "0.2"])
    out = capsys.readouterr().out
    assert "K =  12" in out and "K = 256" in out and "real-time factor" in out
