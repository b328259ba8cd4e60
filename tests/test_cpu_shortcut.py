"""One CPU env's speed path (``CpuShortcut``) against the batched torch hooks, on the same seeds, over every env id.

The batched hooks are the source of truth (a GPU env runs them); ``cpu_shortcut=False`` runs them on the CPU backend.
Every output of the steps is compared: the observation, the three rewards, termination and truncation, and
``evaluate``'s info, with the part swinging (a joint velocity set at the start) so that the damping and the holding
friction's anchor act.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import make

from agent_aware_envs.tasks.registration import ENV_IDS

REWARDS = ("compute_dense_reward", "compute_normalized_dense_reward", "compute_sparse_reward")


def _flat(value, prefix: str = "") -> dict[str, torch.Tensor]:
    """A nested observation or info as {path: tensor}."""
    if isinstance(value, dict):
        return {k: v for key, item in value.items()
                for k, v in _flat(item, f"{prefix}/{key}" if prefix else key).items()}
    return {prefix: torch.as_tensor(value)}


def _rollout(env_id: str, robot: str, cpu_shortcut: bool, steps: int = 20) -> list[dict[str, torch.Tensor]]:
    """Per step, every output by name: a reset, ``steps`` random steps with the part swinging, a second reset."""
    env, base = make(env_id, robot_uids=robot, obs_mode="state_dict", reward_mode="dense", cpu_shortcut=cpu_shortcut)
    assert (base._shortcut is not None) == cpu_shortcut
    rng = np.random.default_rng(7)
    outputs = []
    for seed in (5, 6):
        obs, info = env.reset(seed=seed)
        base.object.set_qvel(torch.full((1, 1), 0.8 * base.task_direction))
        outputs.append(_flat(dict(obs=obs, info=info)))
        for _ in range(steps if seed == 5 else 3):
            action = rng.uniform(-1, 1, base.single_action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            rewards = {name: getattr(base, name)(obs, torch.from_numpy(action), info) for name in REWARDS}
            outputs.append(_flat(dict(obs=obs, reward=reward, terminated=terminated, truncated=truncated, info=info,
                                      anchor=base._anchors(), **rewards)))
    env.close()
    return outputs


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_cpu_shortcut_gives_the_batched_hooks_outputs(env_id):
    robot = "floating_finger" if "Table" in env_id else "mobile_panda_finger"
    shortcut, batched = _rollout(env_id, robot, True), _rollout(env_id, robot, False)
    assert len(shortcut) == len(batched)
    for step, (ours, theirs) in enumerate(zip(shortcut, batched, strict=True)):
        assert ours.keys() == theirs.keys(), step
        for name, value in ours.items():
            expected = theirs[name]
            assert value.dtype == expected.dtype and value.shape == expected.shape, (step, name)
            if value.dtype == torch.bool:
                assert torch.equal(value, expected), (step, name)
            else:
                torch.testing.assert_close(value, expected, rtol=1e-5, atol=1e-6, msg=f"step {step}, {name}")
    swing = max(abs(float(step["obs/extra/object_qvel"])) for step in shortcut[1:])
    assert swing > 1e-3  # the part moved: the damping and the anchor were at work
