"""Agents as pose proposers, their registry, and the MPPI policy's contract."""

from __future__ import annotations

import math
import sys
import textwrap

import numpy as np
import pytest
import torch
from conftest import make

import baselines
from agent_aware_envs import ObjectModel
from baselines.proposers import times_tried
from baselines.registry import register_agent
from policies.episode import run_episode
from policies.geometry import PrimitiveSet, min_signed_distance
from policies.policy import ControllerConfig, MPPIPolicy
from policies.poses import InteractionPose, NoPoseError, ProposalContext
from policies.robot_model import RobotModel
from policies.scheduler import SchedulerConfig


def _sets(primitives):
    return [PrimitiveSet.from_primitives(primitives, kind, torch.float64) for kind in ("box", "cylinder")]


def test_registry_lists_makes_and_rejects():
    assert {"random", "oracle"} <= set(baselines.list_agents())
    with pytest.raises(ValueError, match="valid agents"):
        baselines.make_agent("telepathic")
    with pytest.raises(ValueError, match="already registered"):
        register_agent("random")(object)


def test_agents_from_entry_points(tmp_path, monkeypatch):
    package = tmp_path / "third_party_agent.py"
    package.write_text(textwrap.dedent("""
        class Proposer:
            def __init__(self, boost=1):
                self.boost = boost
    """))
    dist = tmp_path / "third_party_agent-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: third-party-agent\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{baselines.ENTRY_POINT_GROUP}]\nthird = third_party_agent:Proposer\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "third" in baselines.list_agents()
    agent = baselines.make_agent("third", boost=3)
    assert agent.boost == 3
    sys.modules.pop("third_party_agent", None)


def test_random_proposals_lie_on_the_observed_movable_part_and_point_into_it(oven):
    _, base = oven
    cloud = base.sensor.observe(np.random.default_rng(0))
    context = ProposalContext(base.object_model, 1.0, 1.0, np.random.default_rng(0), observe_cloud=lambda: cloud)
    poses = baselines.make_agent("random", candidates=50).propose(None, context)
    movable, normals = cloud["xyz"][cloud["movable_mask"]], cloud["normal"][cloud["movable_mask"]]
    assert len(poses) == 50
    for pose in poses:
        # 1 cm off an observed movable point, along its normal (another point may lie nearer: a handle's back, say)
        nearest = int(np.argmin(np.linalg.norm(movable + 0.01 * normals - pose.point, axis=1)))
        assert np.linalg.norm(movable[nearest] + 0.01 * normals[nearest] - pose.point) < 1e-6
        assert np.allclose(pose.rotation.T @ pose.rotation, np.eye(3), atol=1e-9)
        # the finger points into the surface, within the 45 degree cone
        assert float(-normals[nearest] @ pose.direction) >= math.cos(math.radians(45.0)) - 1e-6
    # the same generator gives the same poses; a cloud without the part gives none
    again = baselines.make_agent("random", candidates=50).propose(None, ProposalContext(
        base.object_model, 1.0, 1.0, np.random.default_rng(0), observe_cloud=lambda: cloud))
    assert all(np.array_equal(a.matrix, b.matrix) for a, b in zip(poses, again, strict=True))
    hidden = {**cloud, "movable_mask": np.zeros_like(cloud["movable_mask"])}
    with pytest.raises(NoPoseError, match="none of the movable part"):
        baselines.make_agent("random").propose(None, ProposalContext(base.object_model, 1.0, 1.0,
                                                                      observe_cloud=lambda: hidden))


def test_oracle_hooks_to_open_and_pushes_the_outer_face_to_close():
    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    env.reset(seed=0)
    model = base.object_model
    opener = baselines.make_agent("oracle").propose(None, ProposalContext(model, 1.5, 1.0))[0]
    assert np.allclose(opener.point, model.hook_point)
    tilt = math.degrees(math.acos(abs(opener.direction @ model.hook_direction)))  # along or against the entry
    assert tilt <= 66.0 and opener.direction @ model.handle_normal <= 1e-9  # never tilted away from the face
    # ranked by clearance: the chosen entry keeps the finger off the object
    candidates = baselines.make_agent("oracle").propose(None, ProposalContext(model, 1.5, 1.0))
    assert opener.score == max(p.score for p in candidates) and opener.score > 0.0
    env, base = make("AgentAware/CloseOven-v0", protocol="full")
    env.reset(seed=0)
    model = base.object_model
    closer = baselines.make_agent("oracle").propose(None, ProposalContext(model, 0.0, -1.0))[0]
    sets = _sets(model.movable_geometry)
    assert float(min_signed_distance(sets, torch.tensor(closer.point))) == pytest.approx(0.01, abs=1e-6)
    assert float(min_signed_distance(sets, torch.tensor(closer.point + 0.02 * closer.direction))) < 0.0


def test_mppi_policy_contract_and_determinism():
    actions = []
    for _ in range(2):
        env, base = make("AgentAware/OpenOven-v0", protocol="full")
        obs, info = env.reset(seed=1)
        policy = MPPIPolicy(baselines.make_agent("oracle"), env, seed=5)
        policy.reset(obs, info)
        run = []
        for step in range(15):
            action, state = policy.predict(obs, state=None, episode_start=np.array([step == 0]))
            assert action.shape == (10,) and state is None
            assert np.all(action >= base.single_action_space.low - 1e-6)
            assert np.all(action <= base.single_action_space.high + 1e-6)
            obs, *_ = env.step(action)
            run.append(action)
        actions.append(np.stack(run))
        assert policy.report.interactions == 0 and policy.history[-1]["phase"] == "reaching"
    assert np.array_equal(actions[0], actions[1])


def test_the_scheduler_stops_where_the_protocol_counts_success():
    for protocol, rule in (("vatmart", lambda start, target: 0.15 * abs(target - start)),
                           ("full", lambda start, target: math.radians(5.0))):
        env, _ = make("AgentAware/CloseOven-v0", protocol=protocol)
        obs, info = env.reset(seed=2)
        policy = MPPIPolicy(baselines.make_agent("oracle"), env, seed=0)
        policy.reset(obs, info)
        # not the 5 degrees of "full" under vatmart: the task would stop short of its 15%-of-task success
        assert policy.scheduler.tolerance == pytest.approx(rule(float(info["start_qpos"][0]),
                                                                float(info["target_qpos"][0])))
        env.close()


class _Blind:
    """A proposer that sees no pose ``blind_for`` times, then delegates to the oracle."""

    def __init__(self, blind_for: int):
        self.oracle, self.blind_for, self.calls = baselines.make_agent("oracle"), blind_for, 0

    def propose(self, observation, context):
        self.calls += 1
        if self.calls <= self.blind_for:
            raise NoPoseError("the arm hides the movable part")
        return self.oracle.propose(observation, context)


def _short_reobservation():
    return ControllerConfig(scheduler=SchedulerConfig(reobserve_s=0.2, max_reobservations=2))


def test_a_proposer_without_a_pose_ends_the_episode_with_its_reason_not_an_exception():
    env, _ = make("AgentAware/OpenOven-v0", protocol="full")
    proposer = _Blind(blind_for=10**6)
    result = run_episode(env, MPPIPolicy(proposer, env, config=_short_reobservation(), seed=0), seed=3)
    assert not result.success and result.reason == "no pose: the arm hides the movable part"
    assert proposer.calls == 3 and result.reached == [] and result.time_s == pytest.approx(2 * 0.2, abs=0.05)
    assert {step["phase"] for step in result.history} == {"backing_off", "done"}
    env.close()


def test_an_empty_proposal_counts_as_no_pose():
    class Empty:
        def propose(self, observation, context):
            return []

    env, _ = make("AgentAware/OpenOven-v0", protocol="full")
    result = run_episode(env, MPPIPolicy(Empty(), env, config=_short_reobservation(), seed=0), seed=3)
    assert result.reason == "no pose: the agent proposed no pose"
    env.close()


def test_after_a_missing_pose_the_robot_retreats_and_the_next_proposal_is_reached_for():
    env, _ = make("AgentAware/OpenOven-v0", protocol="full")
    obs, info = env.reset(seed=3)
    policy = MPPIPolicy(_Blind(blind_for=1), env, config=_short_reobservation(), seed=0)
    policy.reset(obs, info)
    for _ in range(20):
        obs, *_ = env.step(policy.act(obs))
    phases = [step["phase"] for step in policy.history]
    assert phases[:10] == ["backing_off"] * 10 and phases[-1] == "reaching"
    assert len(policy.tried) == 1 and policy.scheduler.phase.value == "reaching"
    env.close()


def test_the_reobservation_turns_the_base_to_the_object_and_folds_the_arm_back():
    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    obs, info = env.reset(seed=3)
    policy = MPPIPolicy(_Blind(blind_for=10**6), env, seed=0)  # the default 3 s retreat
    policy.reset(obs, info)
    obs, *_ = env.step(policy.act(obs))  # the first step's pose is the start the arm returns to
    start = policy.start_q.clone()
    q = base.agent.robot.get_qpos().clone()
    q[0, 2] += math.radians(60.0)  # the base turned away from the object, the arm stretched out
    q[0, 3:] += 0.5
    base.agent.robot.set_qpos(q)
    obs = base.get_obs()
    for _ in range(int(2.9 * base.control_freq)):
        obs, *_ = env.step(policy.act(obs))
    assert policy.scheduler.phase.value == "backing_off"
    q = base.agent.robot.get_qpos()[0]
    centre = base.object_model.pose[:2, 3]
    facing = math.atan2(centre[1] - float(q[1]), centre[0] - float(q[0]))
    assert abs(math.remainder(float(q[2]) - facing, math.tau)) < math.radians(5.0)
    assert float((q[3:] - start[3:]).abs().max()) < 0.05
    env.close()


def test_unknown_dynamics_is_rejected(oven):
    env, _ = oven
    with pytest.raises(ValueError, match="valid: \\['kinematic', 'physx'\\]"):
        MPPIPolicy(baselines.make_agent("oracle"), env, dynamics="mujoco")


def test_policy_acts_with_the_physx_model():
    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    obs, info = env.reset(seed=1)
    policy = MPPIPolicy(baselines.make_agent("oracle"), env, dynamics="physx", seed=1)
    policy.reset(obs, info)
    for _ in range(3):
        action = policy.act(obs)
        obs, *_ = env.step(action)
    assert action.shape == (10,) and np.all(np.abs(action) <= policy.robot.velocity_upper.numpy() + 1e-6)
    assert len(policy.dynamics.robots) == policy.mppi.config.num_samples


def test_oracle_pushes_an_ajar_door_open_from_inside():
    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    env.reset(seed=0)
    closed = base.object_model
    oracle = baselines.make_agent("oracle")

    def pushes_outward(model):
        outward = model.movable_geometry[0].pose[:3, 0]  # the door's outer normal
        return [p for p in oracle.propose(None, ProposalContext(model, 1.5, 1.0)) if p.direction @ outward > 0.5]

    assert pushes_outward(closed) == []  # a closed door is hooked only
    ajar = ObjectModel.from_state(closed.spec, closed.pose, math.radians(30.0), 0.0)
    pushes = pushes_outward(ajar)
    assert len(pushes) == 27
    sets = _sets(ajar.movable_geometry)
    for pose in pushes:  # just off the inner face, pushing into it
        assert float(min_signed_distance(sets, torch.tensor(pose.point))) == pytest.approx(0.01, abs=1e-6)
        assert float(min_signed_distance(sets, torch.tensor(pose.point + 0.02 * pose.direction))) < 0.0


def test_oracle_with_the_robot_ranks_candidates_by_a_reach_check():
    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    obs, _ = env.reset(seed=1)
    oracle = baselines.make_agent("oracle")
    model = base.object_model
    robot = RobotModel.from_agent(base.agent)
    context = ProposalContext(model, 1.5, 1.0, robot_q=obs[0, :10].numpy(), robot=robot)
    ranked = oracle.propose(obs, context)
    scores = [p.score for p in ranked]
    assert scores == sorted(scores, reverse=True) and len(ranked) == 30
    assert scores[0] > 0.0  # the best entry is reached with the whole robot clear of the oven
    assert np.allclose(ranked[0].point, model.hook_point)
    # a re-query after a failure offers something else first; the tried pose goes to the back
    again = oracle.propose(obs, ProposalContext(model, 1.5, 1.0, robot_q=obs[0, :10].numpy(), tried=(ranked[0],),
                                                robot=robot))
    assert again[0].direction @ ranked[0].direction < math.cos(math.radians(10.0)) or \
        np.linalg.norm(again[0].point - ranked[0].point) > 0.02
    position = next(i for i, p in enumerate(again) if np.allclose(p.rotation, ranked[0].rotation))
    untried = sum(times_tried(p, (ranked[0],)) == 0 for p in again)
    assert position >= untried  # behind every candidate unlike it
    far = oracle.rank_by_reach([InteractionPose(np.array([9.0, 9.0, 3.0]), np.eye(3))], model, robot,
                               obs[0, :10].numpy())
    assert far[0].score < -1.0  # out of reach: minus one minus the remaining error
    # closing tries pushes on the outer face and hooks behind the handle
    closing = oracle.propose(obs, ProposalContext(model, 0.0, -1.0, robot_q=obs[0, :10].numpy(), robot=robot))
    assert len(closing) == 27 + 30


def test_the_policy_uses_the_callers_config_as_given(oven):
    from policies.mppi import MPPIConfig

    env, _ = oven
    oracle = baselines.make_agent("oracle")
    paper = MPPIPolicy(oracle, env)
    assert torch.allclose(paper.mppi.noise_std ** 2,
                          torch.tensor([0.05] * 3 + [0.25] * 7, dtype=paper.mppi.noise_std.dtype))
    chosen = MPPIPolicy(oracle, env, config=ControllerConfig(mppi=MPPIConfig(noise_variance=0.1)))
    assert torch.allclose(chosen.mppi.noise_std ** 2, torch.full((10,), 0.1, dtype=chosen.mppi.noise_std.dtype))
    assert (paper.scheduler.config.closed_loop
            and not MPPIPolicy(oracle, env, closed_loop=False).scheduler.config.closed_loop)
    fixed = ControllerConfig(scheduler=SchedulerConfig(closed_loop=False))
    assert not MPPIPolicy(oracle, env, config=fixed).scheduler.config.closed_loop
    with pytest.raises(ValueError, match="closed_loop=True contradicts config.scheduler.closed_loop=False"):
        MPPIPolicy(oracle, env, closed_loop=True, config=fixed)


def test_a_hooked_finger_pulls_by_the_law_led_a_little_and_a_pushing_one_is_left_to_mppi():
    from agent_aware_envs.protocols import per_degree

    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    obs, _ = env.reset(seed=1)
    from policies.policy import PullLawConfig

    oracle = baselines.make_agent("oracle")
    policy = MPPIPolicy(oracle, env, config=ControllerConfig(pull_law=PullLawConfig()), seed=0)
    policy.reset(obs)
    state, model = policy.observed_state(obs), base.object_model
    hook = oracle._hook_poses(model)[0]  # behind the handle: opening pulls it against the finger's axis
    push = oracle._push_poses(model, -1)[0]  # on the inner face: opening pushes it along the finger's axis
    policy.pose_object_q = state.object_q
    policy.pose = push
    assert not policy._pulls(state)
    policy.pose = hook
    assert policy._pulls(state)
    lead = policy.config.pull_law.lead_deg * per_degree(base.object_spec.joint.type, base.object_spec.joint.range)
    aim = policy._part_motion(lead) @ hook.matrix  # the target is 90 degrees on: the lead caps the aim
    expected = policy.pull_law.velocity(state.q, torch.from_numpy(aim.astype(np.float32)))
    assert torch.equal(policy._pull_command(state), expected)
    env.close()


@pytest.mark.parametrize("pull_law", [True, False])
def test_the_interacting_command_is_the_pull_law_or_mppis(pull_law):
    from policies.policy import PullLawConfig

    env, base = make("AgentAware/OpenOven-v0", protocol="full")
    assert ControllerConfig().pull_law is None  # the paper's controller by default
    config = ControllerConfig(pull_law=PullLawConfig() if pull_law else None)
    policy = MPPIPolicy(baselines.make_agent("oracle"), env, config=config, seed=0)
    result = run_episode(env, policy, seed=2, agent="oracle", max_time_s=30.0)
    env.close()
    interacting = [step["cost"] for step in policy.history if step["phase"] == "interacting"]
    assert result.success and interacting
    # the oracle hooks the closed door: the law pulls it and runs no rollout (its steps' cost is NaN); MPPI's
    # interacting mode scores every step
    costless = [math.isnan(cost) for cost in interacting]
    assert all(costless) if pull_law else not any(costless)
