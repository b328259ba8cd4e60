"""The task view (:class:`policies.task_view.TaskView`), the one contract between an env and the controller.

Every env id provides one after its reset that holds what the env says (start, target, tolerance, clock, camera,
contact check); a stub that is no env provides one too, and the controller runs on it.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field

import numpy as np
import pytest
from conftest import make, zero_action

import baselines
from agent_aware_envs.objects.model import ObjectModel
from agent_aware_envs.objects.procedural import sample_object
from agent_aware_envs.protocols import get_protocol, per_degree
from agent_aware_envs.robots import MOBILE_PANDA_FINGER, RobotDescription, urdf
from agent_aware_envs.robots.agents import ARM_JOINTS, ARM_REST, BASE_JOINTS, MobilePandaFinger
from agent_aware_envs.tasks.registration import ENV_IDS
from agent_aware_envs.tasks.view import EnvTaskView
from policies.episode import run_episode
from policies.policy import MPPIPolicy
from policies.robot_model import RobotModel
from policies.task_view import TaskView, task_views


def _members(cls) -> set[str]:
    """A class's public attributes and methods (its annotations included)."""
    names = set(typing.get_type_hints(cls)) if cls is TaskView else set()
    return names | {name for name in vars(cls) if not name.startswith("_")}


def test_the_env_view_has_the_contract_members_and_no_others():
    env, base = make("AgentAware/OpenOven-v0")
    env.reset(seed=0)
    view = base.task_view()
    env.close()
    assert isinstance(view, TaskView)
    assert _members(TaskView) == _members(EnvTaskView) | set(vars(view)) - {"_env"}


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_each_env_provides_the_view_of_its_task(env_id):
    env, base = make(env_id)
    _, info = env.reset(seed=3)
    view = base.task_view()
    assert isinstance(view, TaskView) and view.env_id == env_id and view.protocol == base.protocol.name
    assert (view.start, view.target) == (float(info["start_qpos"][0]), float(info["target_qpos"][0]))
    joint = view.object_model.spec.joint
    assert view.tolerance == get_protocol(view.protocol).target_tolerance(
        view.start, view.target, per_degree(joint.type, joint.range))
    assert view.task_direction == (1.0 if "/Open" in env_id else -1.0)
    assert isinstance(view.object_model, ObjectModel) and view.object_model.qpos == pytest.approx(view.start, abs=1e-6)
    assert RobotModel.from_description(view.robot).n == base.single_action_space.shape[0]
    assert view.elapsed_steps() == 0
    env.step(zero_action(base))
    assert view.elapsed_steps() == 1 and 1.0 / view.control_freq == pytest.approx(base.control_timestep)
    cloud = view.observe_cloud(np.random.default_rng(0))
    assert cloud["xyz"].shape[1] == 3 and len(cloud["movable_mask"]) == len(cloud["xyz"])
    assert view.contacts(base.agent.robot.get_qpos()[0].numpy()) is not None
    env.close()


def test_the_controller_reads_an_env_through_its_wrappers_or_a_task_source_and_nothing_else():
    env, base = make("AgentAware/OpenOven-v0")
    assert task_views(env).__self__ is base and task_views(base).__self__ is base
    env.close()
    with pytest.raises(TypeError, match="no task_view"):
        task_views(object())


# ------------------------------------------------------------------ a task that is no env


@dataclass
class StubView:
    """A task view held in plain data: an oven 1.6 m ahead of the robot, its door shut, to be opened."""

    object_model: ObjectModel
    robot: RobotDescription
    env_id: str = "stub"
    protocol: str = "full"
    control_freq: int = 50
    start: float = 0.0
    target: float = 1.2
    tolerance: float = float(np.radians(5.0))
    task_direction: float = 1.0
    contacts: None = None
    steps: int = 0
    clouds: list = field(default_factory=list)

    def elapsed_steps(self) -> int:
        return self.steps

    def observe_cloud(self, rng):
        self.clouds.append(rng)
        points = np.asarray(self.object_model.handle_point)[None] + rng.normal(0.0, 0.01, (64, 3))
        return dict(xyz=points, normal=np.tile(self.object_model.handle_normal, (64, 1)),
                    segmentation=np.ones(64, dtype=np.int32), movable_mask=np.ones(64, dtype=bool))


class StubTask:
    """A :class:`~policies.task_view.TaskSource` that is no env."""

    def __init__(self):
        pose = np.eye(4)
        pose[0, 3] = 1.6
        robot = RobotDescription(
            MOBILE_PANDA_FINGER, urdf.mobile_panda_finger_path(False), tuple(BASE_JOINTS + ARM_JOINTS),
            MobilePandaFinger.velocity_lower, MobilePandaFinger.velocity_upper, np.full(10, 10.0),
            base_frame_joints=tuple(BASE_JOINTS), shoulder_link="panda_link2",
            rest=np.concatenate([[0.0, 0.0, 0.0], ARM_REST]), posture_joints=tuple(ARM_JOINTS))
        spec = sample_object("oven", np.random.default_rng(0))
        self.view = StubView(ObjectModel.from_state(spec, pose, 0.0, 0.0), robot)

    def task_view(self) -> StubView:
        return self.view


@pytest.mark.parametrize("agent", ["oracle", "random"])
def test_the_controller_runs_on_a_stub_that_is_no_env(agent):
    task = StubTask()
    assert isinstance(task.view, TaskView)
    policy = MPPIPolicy(baselines.make_agent(agent), task, seed=0)
    q = np.concatenate([[0.0, 0.0, 0.0], ARM_REST]).astype(np.float32)
    obs = dict(agent=dict(qpos=q, qvel=np.zeros(10, np.float32)), extra=dict(object_qpos=np.zeros(1, np.float32)))
    policy.reset(obs)
    for _ in range(3):
        command = policy.act(obs)
        task.view.steps += 1
        assert command.shape == (10,) and np.all(np.isfinite(command))
        assert np.all(np.abs(command) <= MobilePandaFinger.velocity_upper + 1e-6)
    pose = policy.tried[0]
    assert np.linalg.norm(pose.point - task.view.object_model.handle_point) < 1.0  # a pose on the oven
    assert [h["time"] for h in policy.history] == [0.0, 0.02, 0.04]
    assert (len(task.view.clouds) == 1) == (agent == "random")  # the random agent looked, once; the oracle did not


def test_an_episode_result_names_the_view_of_its_task():
    env, base = make("AgentAware/CloseDishwasher-v0")
    result = run_episode(env, MPPIPolicy(baselines.make_agent("random"), env, seed=0), 2, "random", max_time_s=0.1)
    env.close()
    assert (result.env_id, result.protocol, result.joint_type) == ("AgentAware/CloseDishwasher-v0", "sample",
                                                                   "revolute")
