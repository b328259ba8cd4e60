"""Slow: a long run in one process holds its memory.

10 000 env.steps and 500 resets over all five categories, state and point-cloud observations, with the resident
set growing by less than 50 MB after warm-up.
"""

from __future__ import annotations

import gc

import gymnasium as gym
import numpy as np
import pytest

from agent_aware_envs import CATEGORIES, TASKS, env_id

RESETS, STEPS_PER_RESET, WARM_UP_RESETS = 500, 20, 50
GROWTH_LIMIT_MB = 50.0


def resident_mb() -> float:
    """This process's resident set size now (MB), from /proc."""
    with open("/proc/self/status") as status:
        line = next(line for line in status if line.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


@pytest.mark.slow
def test_ten_thousand_steps_and_five_hundred_resets_hold_their_memory():
    # every category, both tasks, every other env observing point clouds
    envs = [gym.make(env_id(TASKS[i % 2], category), obs_mode="pointcloud" if i % 2 else "state")
            for i, category in enumerate(CATEGORIES)]
    rng = np.random.default_rng(0)
    steps, warm = 0, None
    for reset in range(RESETS):
        env = envs[reset % len(envs)]
        env.reset(seed=reset)
        space = env.unwrapped.single_action_space
        for _ in range(STEPS_PER_RESET):
            env.step(rng.uniform(space.low, space.high).astype(np.float32))
            steps += 1
        if reset + 1 == WARM_UP_RESETS:
            gc.collect()
            warm = resident_mb()
    gc.collect()
    final = resident_mb()
    for env in envs:
        env.close()
    print(f"soak: {steps} steps, {RESETS} resets; RSS {warm:.0f} MB after warm-up, {final:.0f} MB at the end")
    assert steps == RESETS * STEPS_PER_RESET == 10_000
    assert final - warm < GROWTH_LIMIT_MB
