"""The kinematic rollout model predicts what the simulator does, from the object model alone."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import configurations_in_front, make
from test_physics import TABLE_DRAWER_SEED, _place_floating_finger

from agent_aware_envs.objects.physics import HOLD_BAND
from policies.dynamics import CLEARANCE_EXACT_WITHIN, KinematicDynamics, State, evaluated_steps
from policies.physx_dynamics import PhysxDynamics
from policies.robot_model import RobotModel


def _predict_and_simulate(base, env, action: np.ndarray, steps: int, model=None):
    """The rollout and the simulated object values at the steps the rollout evaluates."""
    robot = RobotModel.from_agent(base.agent)
    dynamics = KinematicDynamics(robot, base.object_model) if model is None else model(robot, base.object_model, 1)
    state = State(base.agent.robot.get_qpos()[0], float(base.object.get_qpos()[0, 0]))
    inputs = torch.tensor(action).expand(1, steps, -1).contiguous()
    rollout = dynamics.rollout(state, inputs, 1.0 / base.control_freq, interacting=True)
    simulated = []
    for _ in range(steps):
        *_, info = env.step(action)
        simulated.append(float(info["object_qpos"][0]))
    index, _ = evaluated_steps(steps, KinematicDynamics(robot, base.object_model).cost_stride)
    return rollout, np.array(simulated)[index.numpy()]


def test_finger_pushing_a_drawer_is_predicted():
    env, base = make("AgentAware/CloseTable-v0", robot_uids="floating_finger", protocol="full",
                     joint_physics="calibrated")
    env.reset(seed=TABLE_DRAWER_SEED)
    _place_floating_finger(base, base.object_model.handle_point + np.array([0.05, 0.0, 0.0]), math.pi, 0.0)
    rollout, simulated = _predict_and_simulate(base, env, np.array([-0.2, 0, 0, 0, 0, 0], dtype=np.float32), 90)
    predicted = rollout.object_q[0].numpy()
    assert simulated[-1] < simulated[0] - 0.2  # the drawer really moved
    assert np.abs(predicted - simulated).max() < 0.03  # within 3 cm all along


@pytest.mark.parametrize("model", ["kinematic", "physx"])
def test_finger_lifting_a_door_is_predicted(model):
    env, base = make("AgentAware/CloseOven-v0", robot_uids="floating_finger", protocol="full",
                     joint_physics="calibrated")
    env.reset(seed=0)
    door = base.object_model.movable_geometry[0]
    underside = door.pose[:3, 3] + door.pose[:3, :3] @ np.array([door.half_size[0], 0.0, 0.6 * door.half_size[2]])
    _place_floating_finger(base, underside - np.array([0.0, 0.0, 0.03]), 0.0, -math.pi / 2)
    dynamics = PhysxDynamics if model == "physx" else None
    rollout, simulated = _predict_and_simulate(base, env, np.array([0, 0, 0.25, 0, 0, 0], dtype=np.float32), 60,
                                               dynamics)
    predicted = rollout.object_q[0].numpy()
    assert predicted[-1] < math.radians(60) and simulated[-1] < math.radians(70)
    assert np.abs(predicted - simulated).max() < math.radians(12)


def test_reaching_rollouts_leave_the_object_still_and_see_collisions(oven):
    env, base = oven
    dynamics = KinematicDynamics(RobotModel.from_agent(base.agent), base.object_model)
    q0 = base.agent.robot.get_qpos()[0]
    inputs = torch.zeros(2, 30, 10)
    inputs[1, :, 0] = 0.5  # drive straight at the object (the robot faces it)
    rollout = dynamics.rollout(State(q0, 0.3), inputs, 0.1, interacting=False)
    assert torch.all(rollout.object_q == 0.3)
    # every 4th step evaluated (and the last): 8 steps standing for 30
    assert rollout.q.shape == (2, 8, 10) and rollout.ee_pose.shape == (2, 8, 4, 4)
    assert rollout.step_weight.tolist() == [4] * 7 + [2]
    # standing still, far away: no collision (rollouts give exact values below 0 only, and clearance() below
    # CLEARANCE_EXACT_WITHIN: beyond it, a lower bound)
    assert float(rollout.clearance[0].min()) > 0.0
    assert float(dynamics.clearance(rollout.q[0], rollout.object_q[0]).min()) > CLEARANCE_EXACT_WITHIN
    assert float(rollout.clearance[1, -1]) < 0.0  # 1.5 m later the base is inside the object


def test_the_finger_inside_the_part_is_a_collision_and_at_the_standoff_is_not():
    env, base = make("AgentAware/OpenOven-v0", robot_uids="floating_finger", protocol="full")
    env.reset(seed=0)
    door = base.object_model.movable_geometry[0]
    face = door.pose[:3, 3] + door.pose[:3, 0] * door.half_size[0]
    dynamics = KinematicDynamics(RobotModel.from_agent(base.agent), base.object_model)
    clearance = {}
    for offset in (-0.02, 0.01):  # the tip 2 cm inside the closed door's front face, or 1 cm in front of it
        _place_floating_finger(base, face + offset * door.pose[:3, 0], math.pi, 0.0)
        state = State(base.agent.robot.get_qpos()[0], 0.0)
        rollout = dynamics.rollout(state, torch.zeros(1, 4, 6), 0.015, interacting=False)
        clearance[offset] = (float(rollout.clearance.min()), float(dynamics.clearance(state.q, 0.0)))
    # the finger's 8 mm spheres end at the tip, so the clearance is the tip's signed distance; rollouts give
    # it exactly where it is negative (all the collision cost needs), a lower bound of at least 0 elsewhere
    assert clearance[-0.02][0] == pytest.approx(-0.02, abs=0.002) and clearance[-0.02][1] == clearance[-0.02][0]
    assert clearance[0.01][1] == pytest.approx(0.01, abs=0.002) and 0.0 <= clearance[0.01][0] <= clearance[0.01][1]



def test_clearance_is_exact_near_the_object_and_a_lower_bound_far_from_it(oven):
    _, base = oven
    geometry = KinematicDynamics(RobotModel.from_agent(base.agent), base.object_model).object
    points = torch.rand(4000, 3) * torch.tensor([1.6, 1.6, 1.6]) - torch.tensor([0.8, 0.8, 0.0])
    values = torch.rand(4000) * 1.5
    exact = torch.minimum(geometry.movable_distance(points[:, None], values),
                          geometry.base_distance(points[:, None]))[:, 0]
    # one point per joint value
    fast = geometry.distance_in_frames(points[:, None], geometry.to_closed_part(points[:, None], values), 0.1)[:, 0]
    near = exact < 0.1
    assert int(near.sum()) > 100
    assert torch.allclose(fast[near], exact[near], atol=1e-5)
    assert bool((fast[~near] <= exact[~near] + 1e-5).all())


def test_evaluated_steps_end_on_the_last_and_cover_every_step():
    index, weight = evaluated_steps(67, 4)
    assert index.tolist() == list(range(3, 67, 4)) + [66] and int(weight.sum()) == 67
    assert evaluated_steps(8, 4)[0].tolist() == [3, 7] and evaluated_steps(3, 4)[0].tolist() == [2]
    assert evaluated_steps(5, 1)[1].tolist() == [1] * 5
    with pytest.raises(ValueError, match="stride"):
        evaluated_steps(10, 0)


def test_robot_clearance_matches_every_sphere_checked_exactly(oven):
    _, base = oven
    robot = RobotModel.from_agent(base.agent)
    dynamics = KinematicDynamics(robot, base.object_model)
    geometry = dynamics.object
    generator = torch.Generator().manual_seed(0)
    q = configurations_in_front(base, robot, 400, generator)
    values = 1.5 * torch.rand(400, generator=generator)
    fast = dynamics.clearance(q, values)
    centres = geometry.to_object_frame(robot.sphere_centres(robot.chain.frames(q)))
    radii = robot.spheres.radii
    exact = torch.minimum(geometry.movable_distance(centres, values), geometry.base_distance(centres)) - radii
    world = robot.sphere_centres(robot.chain.frames(q))
    floor = robot.spheres.link_index > robot.chain.link_index("base_link")  # what stands on the floor does not count
    exact = torch.minimum(exact.min(-1).values, (world[..., floor, 2] - radii[floor]).min(-1).values)
    near = exact < CLEARANCE_EXACT_WITHIN
    assert int(near.sum()) > 50 and int((~near).sum()) > 50
    assert torch.allclose(fast[near], exact[near], atol=1e-5)
    assert bool((fast[~near] <= exact[~near] + 1e-5).all())


def test_the_floor_is_an_obstacle_except_for_the_base_standing_on_it(oven):
    _, base = oven
    dynamics = KinematicDynamics(RobotModel.from_agent(base.agent), base.object_model)
    q = base.agent.robot.get_qpos()[0].clone()
    q[:2] = torch.tensor([2.5, 2.5])  # far from the object: only the floor is near
    # the base's own spheres do not count (they would give ~0); far from everything the value is a lower bound
    assert float(dynamics.clearance(q, torch.tensor(0.0))) > 0.15
    env, finger = make("AgentAware/OpenOven-v0", robot_uids="floating_finger")
    env.reset(seed=0)
    floating = KinematicDynamics(RobotModel.from_agent(finger.agent), finger.object_model)
    q = finger.agent.robot.get_qpos()[0].clone()
    q[:3] = torch.tensor([2.0, 2.0, 0.01])  # the mount 1 cm above the floor, pointing sideways
    assert float(floating.clearance(q, torch.tensor(0.0))) < 0.0
    q[2] = 0.5
    assert float(floating.clearance(q, torch.tensor(0.0))) > 0.3


def test_physx_copies_track_the_inputs_like_the_kinematic_model(oven):
    _, base = oven
    robot = RobotModel.from_agent(base.agent)
    state = State(base.agent.robot.get_qpos()[0], 0.0)
    inputs = torch.zeros(3, 40, 10)
    inputs[1, :, 0], inputs[1, :, 2], inputs[2, :, 5] = 0.3, 0.4, -0.5  # drive and turn; bend the arm
    physx = PhysxDynamics(robot, base.object_model, 3).rollout(state, inputs, 0.015, interacting=False)
    kinematic = KinematicDynamics(robot, base.object_model).rollout(state, inputs, 0.015, interacting=False)
    assert torch.allclose(physx.q, kinematic.q, atol=5e-3)
    assert bool((physx.object_q.abs() < HOLD_BAND["revolute"]).all())  # far from the oven: nothing moves it
    with pytest.raises(ValueError, match="copies"):
        PhysxDynamics(robot, base.object_model, 2).rollout(state, inputs, 0.015, interacting=False)


@pytest.mark.parametrize("env_id", ["AgentAware/OpenOven-v0", "AgentAware/OpenTable-v0"])
def test_the_policys_part_motion_is_the_rollout_models(env_id):
    from baselines.registry import make_agent
    from policies.policy import MPPIPolicy

    env, _ = make(env_id, protocol="full")
    for seed in range(4):  # tables: doors and drawers
        obs, info = env.reset(seed=seed)
        policy = MPPIPolicy(make_agent("oracle"), env)
        policy.reset(obs, info)
        for change in (-0.2, 0.05, 0.4):
            assert np.allclose(policy._part_motion(change), policy.part.part_motion(torch.tensor(change)).numpy(),
                               atol=1e-5)


@pytest.mark.parametrize("joint_physics", ["paper-weighted", "damping-weighted"])
def test_physx_copies_move_an_untouched_door_as_the_simulator_does(joint_physics):
    """The rollout model's joint physics is the task's: a held door stays, a door without friction falls open."""
    env, base = make("AgentAware/OpenOven-v0", protocol="full", joint_physics=joint_physics)
    env.reset(seed=0)
    base.place_object(math.radians(45))
    robot = RobotModel.from_agent(base.agent)
    steps = 40
    state = State(base.agent.robot.get_qpos()[0], float(base.object.get_qpos()[0, 0]))
    predicted = PhysxDynamics(robot, base.object_model, 1).rollout(state, torch.zeros(1, steps, 10),
                                                                   1 / base.control_freq,
                                                                   interacting=True).object_q[0, -1]
    for _ in range(steps):
        *_, info = env.step(np.zeros(10, dtype=np.float32))
    simulated = float(info["object_qpos"][0])
    assert abs(float(predicted) - simulated) < math.radians(2), (float(predicted), simulated)
    if joint_physics == "paper-weighted":
        assert abs(simulated - math.radians(45)) < 1e-3
    else:
        assert simulated > math.radians(50)
