"""The ``aae`` commands run and print what they promise."""

from __future__ import annotations

import pytest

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
    assert "kinematic rollout model" in out and "physx     rollout model" in out
    assert "start pose" in out and "at the handle" in out and "one full-open episode" in out


def test_run_prints_episodes_and_a_summary_and_repeats_itself(capsys, tmp_path):
    import json

    output = tmp_path / "episodes.jsonl"
    for _ in range(2):
        main(["run", "--agent", "oracle", "--env", "AgentAware/OpenOven-v0", "--episodes", "1", "--seed", "1",
              "--protocol", "full", "--output", str(output)])
    out = capsys.readouterr().out
    assert "AgentAware/OpenOven-v0 seed 1: success=True" in out and "success 1/1 = 100.0%" in out
    first, second = [json.loads(line) for line in output.read_text().splitlines()]
    first.pop("wall_s"), second.pop("wall_s")
    assert first == second  # same seed, same outcome, step for step
    assert first["interactions"] >= 1 and first["motions"] >= 1 and first["reached"][-1]


def test_demo_opens_and_closes_the_oven_and_plots_it(capsys, tmp_path):
    main(["demo", "--output", str(tmp_path)])
    out = capsys.readouterr().out
    assert "open: success, close: success" in out and "time per phase: reaching" in out
    assert (tmp_path / "demo_oven_seed1.png").stat().st_size > 10_000


def test_run_episode_stops_at_a_time_cap():
    import gymnasium as gym

    import baselines
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    env = gym.make("AgentAware/OpenOven-v0", protocol="full")
    result = run_episode(env, MPPIPolicy(baselines.make_agent("random", env), env, seed=0), 0, "random", max_time_s=1.0)
    assert result.reason == "time cap" and result.time_s == pytest.approx(1.0, abs=0.03) and not result.success
    assert len(result.history) == 50 and result.summary().keys() == {*result.__dict__} - {"history"}
