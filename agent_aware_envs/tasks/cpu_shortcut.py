"""One CPU env's speed path: the task's per-step hooks on NumPy float32 scalars and PhysX's own arrays.

ManiSkill's batched hooks (torch tensors over the sub-envs, the GPU backend's path) are the source of truth.
On the CPU backend an env has one sub-env, and there each small torch call costs more than the arithmetic it
does (the damping sub-step's array calls cost a fifth of the physics step beside them, evaluate's arithmetic on
arrays ten times that on scalars; docs/experiments/2026-12-18-glue.md). :class:`CpuShortcut` does the same formulas
on one env's values, and the env asks it first in each hook (``cpu_shortcut=False`` runs the batched hooks instead).
``tests/test_cpu_shortcut.py`` runs both paths on the same seeds over every env id and compares every output.
"""

from __future__ import annotations

import numpy as np
import torch
from mani_skill.agents.base_agent import BaseAgent

from agent_aware_envs.objects.physics import HOLD_BAND, dragged_anchor32


class CpuShortcut:
    """The NumPy path of one CPU env (``env``), built with each new scene.

    It holds the joint's holding-friction anchor (a float32 array of one) where the batched path holds a tensor.
    """

    def __init__(self, env):
        self.env = env
        spec = env.object_spec
        self.part = env.object._objs[0]  # the PhysX articulation
        self.joint = self.part.get_active_joints()[0]
        self.robot = env.agent.robot._objs[0]
        # evaluate's arithmetic on float32 scalars costs a tenth of that on arrays
        self.joint_bounds = tuple(np.float32(float(bound[0])) for bound in env._joint_bounds)
        self.per_degree = np.float32(float(env._per_degree[0]))
        self.negative_damping = np.float32(-spec.physics.damping)
        self.hold_band = np.float32(HOLD_BAND[spec.joint.type])
        self.joint_force = np.zeros(1, dtype=np.float32)  # the damping force each sub-step writes and applies
        self.anchor = np.zeros(1, dtype=np.float32)

    def reset_anchor(self, qpos: torch.Tensor) -> None:
        """Anchor the holding friction at the joint value ``qpos`` (1, 1)."""
        self.anchor = qpos[0].numpy().astype(np.float32)

    def anchors(self) -> torch.Tensor:
        """The anchor (1, 1), a copy."""
        return torch.from_numpy(self.anchor.copy())[None]

    def before_simulation_step(self) -> None:
        """The anchor follows a slipping joint; viscous damping as a joint force."""
        part = self.part
        anchor = self.anchor[0] = dragged_anchor32(self.anchor[0], part.qpos[0], self.hold_band)
        self.joint.set_drive_target(float(anchor))  # float32 -> float -> PhysX's float32: exact
        self.joint_force[0] = self.negative_damping * part.qvel[0]
        part.set_qf(self.joint_force)

    def evaluate(self) -> dict:
        """The env's ``_evaluation`` on this env's values, each made a (1,) tensor."""
        env, part, robot = self.env, self.part, self.robot
        values = env._evaluation(part.qpos[0], part.qvel[0], robot.qpos, robot.qvel, self.joint_bounds,
                                 self.per_degree, env.start_qpos.numpy()[0], env.target_qpos.numpy()[0])
        return {key: torch.from_numpy(value.reshape(1)) for key, value in values.items()}

    def obs_agent(self) -> dict:
        """The robot's joint values and velocities (1, n), copies of PhysX's arrays."""
        return dict(qpos=torch.from_numpy(self.robot.qpos[None]), qvel=torch.from_numpy(self.robot.qvel[None]))

    def obs_extra(self) -> dict:
        """The object's joint value and velocity, the target and the task direction, each (1, 1)."""
        env, part = self.env, self.part
        return dict(
            object_qpos=torch.from_numpy(part.qpos.reshape(1, 1)),
            object_qvel=torch.from_numpy(part.qvel.reshape(1, 1)),
            target_qpos=torch.from_numpy(env.target_qpos.numpy().reshape(1, 1).copy()),
            task_direction=torch.from_numpy(np.full((1, 1), env.task_direction, dtype=np.float32)),
        )

    @staticmethod
    def dense_reward(info: dict, divisor: float) -> torch.Tensor:
        """(clamp(progress, 0, 1) + success) / divisor (1,), the batched formula in float32 NumPy."""
        progress, success = info["progress"].numpy(), info["success"].numpy()
        return torch.from_numpy((np.minimum(np.maximum(progress, 0.0), 1.0) + success) / divisor)

    def step_action(self, action: np.ndarray) -> torch.Tensor:
        """ManiSkill's ``_step_action`` for an array ``action``, its sub-steps in a tight loop.

        The same hooks run in the same order (the agent's, the env's, the scene's step, the after-step hook),
        looked up once per control step rather than dispatched anew at every sub-step; the array goes to the
        agent as a tensor without ManiSkill's copy through ``torch.tensor``.
        """
        env, agent = self.env, self.env.agent
        action = torch.from_numpy(np.array(action, dtype=np.float32))  # a copy, float32 as ManiSkill's tensor is
        if action.shape == env._orig_single_action_space.shape:
            action = action[None]
        agent.set_action(action)
        agent_sub_step = agent.before_simulation_step
        if getattr(agent_sub_step, "__func__", None) is BaseAgent.before_simulation_step:
            # ManiSkill's own agent hook only calls the controller's: bound here, a call less at every sub-step
            agent_sub_step = agent.controller.before_simulation_step
        env_sub_step = env._before_simulation_step  # the env's hook, which asks this path (and may be wrapped)
        physics_step, after_sub_step = env.scene.step, env._after_simulation_step
        env._before_control_step()
        for _ in range(env._sim_steps_per_control):
            agent_sub_step()
            env_sub_step()
            physics_step()
            after_sub_step()
        env._after_control_step()
        return action
