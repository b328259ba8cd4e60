"""The VAT-Mart-style agent's parts: trajectories, their collection, the networks and the agent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import make

import baselines
from baselines.affordance.collect import Collection, collect, regenerate_clouds
from baselines.affordance.config import CollectConfig
from baselines.vatmart.trajectory import WAYPOINTS, TrajectorySampling, guided_offsets, sample_offsets, waypoint_poses

EXACT = TrajectorySampling(translation_noise=0.0, rotation_noise=0.0)


@pytest.fixture(scope="module")
def door():
    env, base = make("AgentAware/CloseOven-v0", protocol="vatmart")
    env.reset(seed=3)
    model = base.object_model
    env.close()
    return model


def test_a_guided_trajectory_carries_the_contact_point_along_the_doors_arc(door):
    point = door.handle_point
    offsets = guided_offsets(door, point, -0.4, np.random.default_rng(0), EXACT)
    assert offsets.shape == (WAYPOINTS, 6)
    radius = np.linalg.norm(np.cross(point - door.origin, door.axis))
    for k, offset in enumerate(offsets, start=1):
        moved = point + offset[:3]
        assert np.linalg.norm(np.cross(moved - door.origin, door.axis)) == pytest.approx(radius, abs=1e-9)
        assert np.allclose(offset[3:], door.axis * -0.4 * k / WAYPOINTS)  # the finger turns with the door
    # the last waypoint is where the point goes when the door turns by the whole task
    turned = door.movable_transform(door.qpos - 0.4) @ np.linalg.inv(door.movable_transform(door.qpos))
    assert np.allclose(point + offsets[-1, :3], turned[:3, :3] @ point + turned[:3, 3], atol=1e-9)


def test_sampled_trajectories_mix_guided_and_uniform_ones_within_their_bounds(door):
    rng = np.random.default_rng(1)
    drawn = [sample_offsets(door, door.handle_point, -0.4, rng) for _ in range(400)]
    guided = np.array([g for _, g in drawn])
    assert 0.6 < guided.mean() < 0.8  # TrajectorySampling.guided_share = 0.7
    uniform = np.array([o for o, g in drawn if not g])
    sampling = TrajectorySampling()
    assert np.abs(uniform[..., :3]).max() <= sampling.uniform_translation
    assert np.abs(uniform[..., 3:]).max() <= sampling.uniform_rotation


def test_waypoint_poses_offset_the_start_pose():
    rotation = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    offsets = np.zeros((WAYPOINTS, 6))
    offsets[1, :3] = [0.1, 0.0, 0.0]
    offsets[2, 3:] = [0.0, 0.0, np.pi / 2]
    poses = waypoint_poses(np.array([1.0, 2.0, 3.0]), rotation, offsets)
    assert np.allclose(poses[0, :3, 3], [1, 2, 3]) and np.allclose(poses[0, :3, :3], rotation)
    assert np.allclose(poses[1, :3, 3], [1.1, 2, 3])
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(poses[2, :3, :3], quarter @ rotation)


def test_a_trajectory_collection_records_the_trajectory_and_the_motion_it_achieved(tmp_path):
    config = CollectConfig(task="close", robot="floating_finger", episodes=3, shard_size=3, seed=100,
                           interaction="trajectory", joint_physics="calibrated")  # light: some trajectory moves it
    collect(config, tmp_path, quiet=True)
    collection = Collection.open(tmp_path)
    lines = collection.records(0)
    assert [len(line.waypoints) for line in lines] == [WAYPOINTS] * 3
    assert all(len(offset) == 6 for line in lines for offset in line.waypoints)
    assert collection.shard_arrays(0)["waypoints"].shape == (3, WAYPOINTS, 6)
    assert all(isinstance(line.guided, bool) for line in lines)
    # VAT-Mart's rule: a success achieved the episode's task within 15%
    for line in lines:
        assert line.reward == int(abs(line.achieved - line.task) <= 0.15 * abs(line.task))
    assert any(abs(line.achieved) > 0.05 for line in lines)  # the finger moved the door
    # the clouds come back from the seeds under the vatmart protocol's start
    assert regenerate_clouds(collection, [0], write=False).checked == 3
    with pytest.raises(ValueError, match="floating finger"):
        CollectConfig(interaction="trajectory")


def _tiny_network(**kwargs):
    import torch
    from test_affordance_network import TINY

    from baselines.vatmart.network import VatMartConfig, VatMartNetwork

    torch.manual_seed(0)
    return VatMartNetwork(VatMartConfig(encoder=TINY, hidden=16, latent=4, proposals=12, top=3, **kwargs))


def test_the_networks_shapes_and_the_actionability_target_is_the_mean_of_the_top_scores():
    import torch

    from baselines.vatmart.network import TRAJECTORY_SIZE

    network = _tiny_network()
    xyz = torch.rand(2, 128, 3) * 2 - 1
    context = network.context(xyz, torch.tensor([[0, 5], [3, 7]]), torch.tensor([0.3, -0.5]))
    assert context.shape == (2, 2, network.encoder.feature_size + 4)
    proposals = network.propose(context, 12, torch.Generator().manual_seed(1))
    assert proposals.shape == (2, 2, 12, TRAJECTORY_SIZE)
    target = network.actionability_target(context, torch.Generator().manual_seed(1))
    repeated = context[..., None, :].expand(2, 2, 12, -1)
    scores = torch.sigmoid(network.score_logit(repeated, proposals))
    assert torch.allclose(target, scores.sort(-1, descending=True).values[..., :3].mean(-1))
    assert ((network.actionability_score(context) >= 0) & (network.actionability_score(context) <= 1)).all()


def test_the_losses_train_every_head_and_a_start_orientation_comes_back_orthonormal():
    import torch

    from baselines.vatmart.network import TRAJECTORY_SIZE, TrajectoryBatch, losses, orientation_from_columns

    network = _tiny_network()
    batch = TrajectoryBatch(xyz=torch.rand(4, 128, 3) * 2 - 1, trajectory=torch.randn(4, TRAJECTORY_SIZE),
                            task=torch.tensor([0.2, -0.4, 0.6, -0.1]), label=torch.tensor([1.0, 0.0, 1.0, 0.0]))
    terms, logit = losses(network, batch, torch.Generator().manual_seed(0))
    assert set(terms) == {"scorer", "reconstruction", "kl", "actionability", "total"} and logit.shape == (4,)
    terms["total"].backward()
    for head in (network.proposal_encoder, network.proposal_decoder, network.scorer, network.actionability,
                 network.encoder):
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in head.parameters())
    rotation = orientation_from_columns(torch.randn(5, 6))
    assert torch.allclose(rotation.transpose(-1, -2) @ rotation, torch.eye(3).expand(5, 3, 3), atol=1e-5)
    assert torch.allclose(torch.linalg.det(rotation), torch.ones(5), atol=1e-5)


def test_the_policy_tracks_a_proposals_waypoints_open_loop_and_ends_the_task_after_the_last():
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy
    from policies.poses import InteractionPose

    class PushAlongTheArc:
        """The oracle's first push pose, with waypoints that carry it along the door's closing arc."""

        def __init__(self):
            self.oracle = baselines.make_agent("oracle")

        def propose(self, observation, context):
            pose = self.oracle.propose(observation, context)[0]
            task = context.target - context.object_model.qpos
            offsets = guided_offsets(context.object_model, pose.point, task, np.random.default_rng(0), EXACT)
            return [InteractionPose(pose.point, pose.rotation, pose.score,
                                    tuple(waypoint_poses(pose.point, pose.rotation, offsets)))]

    env, base = make("AgentAware/CloseOven-v0", protocol="vatmart", robot_uids="floating_finger",
                     joint_physics="calibrated")
    policy = MPPIPolicy(PushAlongTheArc(), env, closed_loop=False, seed=0)
    result = run_episode(env, policy, seed=4)
    assert result.reason in ("trajectory done", "target reached"), result.reason
    assert result.reached == [True] and result.interactions == 1
    phases = [step["phase"] for step in result.history]
    assert phases[0] == "reaching" and "interacting" in phases and "backing_off" not in phases
    assert policy.waypoint == WAYPOINTS or result.reason == "target reached"
    assert abs(result.final - result.target) < abs(result.start - result.target)  # the door closed some way
    env.close()


def test_trajectory_pairs_are_labelled_in_hindsight_and_aae_train_trains_the_networks_on_them(tmp_path, capsys):
    import torch

    from aae.cli import main
    from baselines.vatmart.dataset import MIN_MOTION, TrajectoryDataset, shifted_task
    from baselines.vatmart.network import TRAJECTORY_SIZE

    data = tmp_path / "vat_mart-close"
    collect(CollectConfig(task="close", robot="floating_finger", episodes=8, shard_size=8, seed=200,
                          interaction="trajectory"), data, quiet=True)
    lines = Collection.open(data).records(0)
    pairs = TrajectoryDataset([data], points=64, balance=None)
    moved = [line for line in lines if abs(line.achieved) >= MIN_MOTION]
    assert moved and len(pairs) == len(lines) + len(moved)  # a moving trajectory gives a positive and a negative
    positives = [r for r in pairs.records if r["reward"] == 1.0]
    assert sorted(r["task"] for r in positives) == pytest.approx(sorted(line.achieved for line in moved))
    sample = pairs[0]
    assert sample["xyz"].shape == (64, 3) and sample["trajectory"].shape == (TRAJECTORY_SIZE,)
    rng = np.random.default_rng(0)
    for achieved in (-0.5, 0.05, 0.9):
        task = shifted_task(achieved, rng)
        assert MIN_MOTION <= abs(task) <= 1.0 and abs(achieved - task) > 0.15 * abs(task)
    run = tmp_path / "run"
    main(["train", "--model", "vatmart", "--data", str(data), "--out", str(run), "--epochs", "2", "--points", "64",
          "--validation", "0.25", "--balance-by", "repeating"])
    assert f"{run}: 2 epochs" in capsys.readouterr().out
    state = torch.load(run / "last.pt", weights_only=True)
    assert state["kind"] == "vatmart" and "val_scorer_auc" in state["metrics"]
    assert "--model vatmart" in (run / "commands.txt").read_text()
    # released like a pose module, it keeps its kind, and its card says what the networks are
    from baselines.affordance.inference import AffordanceModel

    main(["release", "--run", str(run), "--name", "vat_mart", "--dir", str(tmp_path / "shipped")])
    assert torch.load(tmp_path / "shipped" / "vat_mart.pt", weights_only=True)["kind"] == "vatmart"
    card = (tmp_path / "shipped" / "vat_mart.md").read_text()
    assert card.startswith("# VAT-Mart-style networks `vat_mart`") and "| scorer_auc |" in card
    assert "Where it departs from VAT-Mart" in card and "--interaction trajectory" in card
    with pytest.raises(ValueError, match="holds vatmart networks, not a pose module"):
        AffordanceModel.load(tmp_path / "shipped" / "vat_mart.pt")
    # the agent: the most actionable point's best-scored trajectory, as a pose with its waypoints
    from baselines.vatmart.agent import VatMartModel, VatMartProposer
    from policies.policy import MPPIPolicy
    from policies.poses import ProposalContext

    agent = VatMartProposer(tmp_path / "shipped" / "vat_mart.pt", proposals=20)
    env, base = make("AgentAware/CloseOven-v0", protocol="vatmart")
    obs, _ = env.reset(seed=5)
    cloud = base.sensor.observe(np.random.default_rng(1))
    context = ProposalContext(base.object_model, float(base.target_qpos[0]), base.task_direction,
                              np.random.default_rng(0), observe_cloud=lambda: cloud)
    (pose,) = agent.propose(obs, context)
    again = agent.propose(obs, ProposalContext(base.object_model, float(base.target_qpos[0]), base.task_direction,
                                               np.random.default_rng(0), observe_cloud=lambda: cloud))[0]
    assert np.array_equal(pose.matrix, again.matrix) and len(pose.waypoints) == WAYPOINTS
    assert np.allclose(pose.rotation.T @ pose.rotation, np.eye(3), atol=1e-6) and 0.0 <= pose.score <= 1.0
    assert cloud["movable_mask"][np.argmin(np.linalg.norm(cloud["xyz"] - pose.point, axis=1))]
    policy = MPPIPolicy(agent, env, closed_loop=False, seed=0)
    policy.reset(obs, None)
    assert np.all(np.isfinite(policy.act(obs))) and policy.pose.waypoints
    with pytest.raises(ValueError, match="not VAT-Mart networks"):
        VatMartModel.load(next(iter(sorted((Path(baselines.__file__).parent / "affordance" / "checkpoints")
                                           .glob("*.pt")))))
    env.close()
