"""One CPU env's step outputs: its NumPy shortcuts give what the batched torch formulas give, to the bit."""

from __future__ import annotations

import gc
import math
import warnings

import numpy as np
import pytest
import torch
from conftest import make


def _torch_reward(info: dict, divisor: float) -> torch.Tensor:
    """The dense reward's formula in torch, as a batched (GPU) env computes it."""
    return (info["progress"].clamp(0.0, 1.0) + info["success"].float()) / divisor


@pytest.mark.parametrize("reward_mode,divisor", [("dense", 1.0), ("normalized_dense", 2.0)])
def test_the_step_reward_is_the_torch_formula_on_the_steps_info(reward_mode, divisor):
    env, base = make("AgentAware/OpenDishwasher-v0", reward_mode=reward_mode)
    env.reset(seed=2)
    base.action_space.seed(0)
    for _ in range(15):
        _, reward, terminated, truncated, info = env.step(base.action_space.sample())
        expected = _torch_reward(info, divisor)
        assert reward.dtype == torch.float32 and reward.shape == (1,)
        assert torch.equal(reward, expected)
        assert torch.equal(terminated, info["success"] | info["fail"]) and truncated.dtype == torch.bool
    env.close()


def test_the_cpu_reward_arithmetic_is_torchs_on_every_kind_of_progress():
    _, base = make()
    values = [math.nan, math.inf, -math.inf, -0.5, -0.0, 0.0, 1e-8, 0.3, 1.0, 1.0 + 1e-7, 7.0]
    for progress in values:
        for success in (False, True):
            info = dict(progress=torch.tensor([progress], dtype=torch.float32), success=torch.tensor([success]))
            for divisor in (1.0, 2.0):
                ours, theirs = base._dense_reward(info, divisor), _torch_reward(info, divisor)
                assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
                assert torch.equal(ours.nan_to_num(-9.0), theirs.nan_to_num(-9.0)), (progress, success, divisor)
                assert ours.isnan().equal(theirs.isnan())


def test_the_cpu_observation_extras_are_the_batched_ones():
    env, base = make("AgentAware/CloseSafe-v0", obs_mode="state_dict")
    obs, _ = env.reset(seed=1)
    extra = obs["extra"]
    n = base.num_envs
    expected = dict(object_qpos=base.object.get_qpos().reshape(n, 1), object_qvel=base.object.get_qvel().reshape(n, 1),
                    target_qpos=base.target_qpos.reshape(n, 1),
                    task_direction=torch.full((n, 1), base.task_direction))
    for key, value in expected.items():
        assert extra[key].dtype == value.dtype and torch.equal(extra[key], value), key
    extra["target_qpos"] += 1.0  # a copy: the task's own target stays
    assert not torch.equal(base.target_qpos.reshape(n, 1), extra["target_qpos"])
    env.close()


def test_a_malformed_action_is_rejected_with_what_is_wrong():
    env, base = make()
    env.reset(seed=0)
    shape = base.single_action_space.shape
    with pytest.raises(ValueError, match="valid shapes"):
        env.step(np.zeros((shape[0] + 1,), dtype=np.float32))
    action = np.zeros(shape, dtype=np.float32)
    action[2] = np.inf
    with pytest.raises(ValueError, match=r"non-finite entries at \[\[2\]\]"):
        env.step(action)
    env.close()


def test_the_cpu_shortcuts_were_written_against_the_installed_maniskill():
    from agent_aware_envs.tasks import articulated

    articulated.maniskill_unchanged.cache_clear()
    changed = [name for name in articulated.MANISKILL_SOURCES if not articulated.maniskill_unchanged(name)]
    assert not changed, (f"ManiSkill's {changed} changed: check ArticulatedObjectEnv._step_action's sub-step loop and "
                         "_clear's deferred collection against them, then record their new hashes")


def _rollout(steps: int = 15) -> list:
    env, base = make("AgentAware/OpenOven-v0", obs_mode="state", reward_mode="dense")
    rng = np.random.default_rng(0)
    outputs = [env.reset(seed=3)[0]]
    for _ in range(2):  # a reset to a new scene clears the old one (the _clear shortcut)
        for _ in range(steps):
            action = rng.uniform(-1, 1, base.single_action_space.shape).astype(np.float32)
            outputs.append(env.step(action)[:4])
        outputs.append(env.reset(seed=4)[0])
    env.close()
    return outputs


def test_where_maniskill_changed_its_own_step_and_clear_run_and_give_the_same_steps(monkeypatch):
    from agent_aware_envs.tasks import articulated

    articulated.maniskill_unchanged.cache_clear()
    shortcut = _rollout()
    with monkeypatch.context() as patched, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        patched.setattr(articulated, "MANISKILL_SOURCES", dict.fromkeys(articulated.MANISKILL_SOURCES, "0" * 64))
        articulated.maniskill_unchanged.cache_clear()
        maniskills = _rollout()
        gc.collect()  # a closed env's scenes are cleared as they go
    articulated.maniskill_unchanged.cache_clear()
    said = " ".join(str(w.message) for w in caught)
    assert "BaseEnv._step_action is not the one" in said and "BaseEnv._clear is not the one" in said
    assert len(shortcut) == len(maniskills)
    for ours, theirs in zip(shortcut, maniskills, strict=True):
        for a, b in zip(ours if isinstance(ours, tuple) else (ours,),
                        theirs if isinstance(theirs, tuple) else (theirs,), strict=True):
            if isinstance(a, dict):
                assert a.keys() == b.keys() and all(torch.equal(torch.as_tensor(a[k]), torch.as_tensor(b[k]))
                                                    for k in a)
            else:
                assert torch.equal(torch.as_tensor(a), torch.as_tensor(b))
