"""Every registered agent, closed loop and fixed pose, over every category: episodes end, none raises (slow).

Twenty ``full``-protocol episodes per agent: each category opened and closed, once closed loop and once
with a fixed pose, on seeds no other test uses. Whatever the robot sees, an episode ends with a ``reason``;
the outcomes per reason are printed (run with ``-s`` to see them).
"""

from __future__ import annotations

from collections import Counter

import gymnasium as gym
import pytest

import baselines
from agent_aware_envs import CATEGORIES, TASKS, env_id
from policies.episode import run_episode
from policies.policy import MPPIPolicy

SWEEP_SEED = 7_000_000
EPISODES_PER_AGENT = 20


def sweep_plan() -> list[tuple[str, bool, int]]:
    """(env id, closed loop, seed) of the sweep's episodes: each category opened and closed, both loop modes."""
    plan = []
    for index in range(EPISODES_PER_AGENT):
        category = CATEGORIES[index % len(CATEGORIES)]
        task = TASKS[(index // len(CATEGORIES)) % 2]
        plan.append((env_id(task, category), index < EPISODES_PER_AGENT // 2, SWEEP_SEED + index))
    return plan


def test_the_plan_covers_every_category_task_and_loop_mode():
    plan = sweep_plan()
    assert len({(task_id, closed) for task_id, closed, _ in plan}) == EPISODES_PER_AGENT
    assert len({seed for *_, seed in plan}) == EPISODES_PER_AGENT


@pytest.mark.slow
@pytest.mark.parametrize("agent", baselines.list_agents())
def test_every_agent_ends_every_episode_with_a_reason(agent):
    outcomes = Counter()
    for task_id, closed_loop, seed in sweep_plan():
        env = gym.make(task_id, protocol="full")
        proposer = baselines.make_agent(agent)
        result = run_episode(env, MPPIPolicy(proposer, env, closed_loop=closed_loop, seed=seed), seed, agent)
        env.close()
        assert result.reason, result
        mode = "closed loop" if closed_loop else "fixed pose"
        outcomes[(mode, "success" if result.success else "failure", result.reason)] += 1
        print(f"sweep {agent} {task_id} seed {seed} {mode}: success={result.success} ({result.reason}), "
              f"{result.time_s:.1f} s simulated in {result.wall_s:.1f} s", flush=True)
    print(f"sweep {agent}: " + "; ".join(f"{mode}, {outcome}, {reason}: {count}"
                                         for (mode, outcome, reason), count in sorted(outcomes.items())))
    assert sum(outcomes.values()) == EPISODES_PER_AGENT
