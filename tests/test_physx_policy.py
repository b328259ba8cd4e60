"""Slow: the oracle with the physx rollout model fully opens ovens."""

from __future__ import annotations

import pytest
import torch
from conftest import make

import baselines
from policies.episode import run_episode
from policies.policy import MPPIPolicy


@pytest.mark.slow
def test_physx_model_opens_ovens_with_the_oracle():
    torch.set_num_threads(1)
    env, _ = make("AgentAware/OpenOven-v0", protocol="full")
    results = []
    for seed in range(6):
        policy = MPPIPolicy(baselines.make_agent("oracle"), env, dynamics="physx", seed=seed)
        results.append(run_episode(env, policy, seed, "oracle", max_time_s=60.0))
    assert sum(r.success for r in results) >= 3, [(r.seed, r.success, r.reason) for r in results]
