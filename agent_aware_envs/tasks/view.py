"""The task view an :class:`~agent_aware_envs.tasks.articulated.ArticulatedObjectEnv` provides after each reset.

It satisfies the controller's contract, ``policies.task_view.TaskView`` (the members are the same; the env's layer
cannot import the controller's, so a test checks it).
"""

from __future__ import annotations

import numpy as np

from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.protocols import per_degree


class EnvTaskView:
    """The first sub-env's task since the last reset: its start, target and tolerance fixed, the rest read live."""

    def __init__(self, env):
        self._env = env
        self.env_id = env.spec.id if env.spec is not None else type(env).__name__
        self.protocol = env.protocol.name
        self.robot = env.agent.description
        self.control_freq = env.control_freq
        self.start, self.target = float(env.start_qpos[0]), float(env.target_qpos[0])
        joint = env.object_spec.joint
        self.tolerance = env.protocol.target_tolerance(self.start, self.target, per_degree(joint.type, joint.range))
        self.task_direction = env.task_direction
        # the simulator's contact check needs one CPU env
        self.contacts = env.robot_contacts_at if env.num_envs == 1 and not env.gpu_sim_enabled else None

    @property
    def object_model(self) -> ObjectModel:
        """The object model now."""
        return self._env.object_model

    def elapsed_steps(self) -> int:
        """Control steps since the reset."""
        return int(self._env.elapsed_steps[0])

    def observe_cloud(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """The robot camera's point cloud now, drawn with ``rng``."""
        return self._env.sensor.observe(rng)
