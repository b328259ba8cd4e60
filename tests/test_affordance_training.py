"""Collected episodes train the pose module end to end: data, epochs, checkpoints, resume."""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
import torch
from conftest import synthetic_collection
from test_affordance_network import TINY

from agent_aware_envs import TASKS
from baselines.affordance import inference, release
from baselines.affordance.collect import collect
from baselines.affordance.config import VALIDATION_LOSSES, CollectConfig, TrainConfig
from baselines.affordance.dataset import PoseDataset, rotation_to_quaternion, split_objects, to_batch
from baselines.affordance.inference import CHECKPOINT_DIR, shipped_checkpoint
from baselines.affordance.metrics import roc_auc
from baselines.affordance.network import AffordanceConfig, network_from_config, point_context
from baselines.affordance.train import EarlyStopping, changed_settings, train
from policies.poses import frame_along


def test_quaternions_of_rotations():
    rng = np.random.default_rng(0)
    for _ in range(20):
        rotation = frame_along(rng.normal(size=3), rng.normal(size=3))
        w, x, y, z = rotation_to_quaternion(rotation)
        back = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(back, rotation, atol=1e-6) and w >= 0


def test_early_stopping_measures_gains_from_the_last_epoch_that_cleared_the_bar():
    stopping = EarlyStopping(patience=3, threshold=0.05)
    # 1.0 sets the bar; 0.97 and 0.96 miss 5% of it, but 0.94 clears it: small gains add up
    for loss, stale in [(1.0, 0), (0.97, 1), (0.96, 2), (0.94, 0), (0.93, 1), (0.92, 2)]:
        stopping.step(loss)
        assert (stopping.stale, stopping.done) == (stale, False)
    assert stopping.reference == 0.94
    stopping.step(0.95)
    assert stopping.done


def test_balancing_drops_the_larger_class_or_repeats_the_smaller(tmp_path):
    synthetic_collection(tmp_path / "data", [1, 0, 0, 1, 0, 0, 0])
    everything = PoseDataset([tmp_path / "data"], points=64, balance=None)
    dropped, repeated = everything.subset(None, "dropping", 0), everything.subset(None, "repeating", 0)
    rewards = [[int(r["reward"]) for r in d.records] for d in (everything, dropped, repeated)]
    assert rewards == [[1, 0, 0, 1, 0, 0, 0], [1, 1, 0, 0], [1, 1, 1, 1, 1, 0, 0, 0, 0, 0]]
    # dropping keeps two of the five failures; repeating keeps every episode, each success at least twice
    assert len({r["object"] for r in dropped.records}) == 4 and set(everything.objects) == set(repeated.objects)
    copies = [i for i, r in enumerate(repeated.records) if r is repeated.records[0]]
    assert len(copies) >= 2  # a repeated episode: the same pose and reward, a new draw of its cloud
    first, second = (repeated[i] for i in copies[:2])
    assert torch.equal(first["quaternion"], second["quaternion"]) and first["reward"] == second["reward"] == 1
    assert not torch.equal(first["xyz"], second["xyz"])
    with pytest.raises(ValueError, match="balance is one of"):
        everything.subset(None, "oversampling", 0)
    with pytest.raises(ValueError, match="balance_by is one of"):
        TrainConfig(balance_by="oversampling")
    assert everything.subset(None, "repeating", 0).records == repeated.records  # seeded
    assert everything.subset({everything.objects[0]}, "repeating", 0).records == []  # one class: nothing to balance
    # a run from before balance_by balanced by dropping: resumed by repeating it differs, on its card it does not
    legacy = dataclasses.asdict(TrainConfig())
    del legacy["balance_by"]
    assert changed_settings(legacy, dataclasses.asdict(TrainConfig(balance_by="repeating"))) == {
        "balance_by": ("dropping", "repeating")}
    assert release.recipe_deviations(legacy) == "the paper's recipe"


def test_a_capped_training_set_keeps_half_of_the_cap_from_each_balanced_class(tmp_path):
    synthetic_collection(tmp_path / "data", [1, 0, 1, 0, 1, 0, 0, 1, 0, 0])
    everything = PoseDataset([tmp_path / "data"], points=64, balance=None)
    balanced = everything.subset(None, "dropping", 0)
    capped = everything.subset(None, "dropping", 0, cap=4)
    assert len(balanced) == 8 and [int(r["reward"]) for r in capped.records] == [1, 1, 0, 0]
    assert all(any(r is b for b in balanced.records) for r in capped.records)  # drawn from the balanced set
    assert capped.records == everything.subset(None, "dropping", 0, cap=4).records  # seeded
    assert everything.subset(None, "dropping", 0, cap=20).records == balanced.records  # a cap above: no change
    with pytest.raises(ValueError, match="needs a balance"):
        everything.subset(None, None, 0, cap=4)
    with pytest.raises(ValueError, match="max_training_samples is 0"):
        TrainConfig(max_training_samples=1)
    assert release.recipe_deviations(dataclasses.asdict(TrainConfig())) == "the paper's recipe"


def test_a_run_from_before_validation_loss_weighed_each_held_out_episode_once():
    with pytest.raises(ValueError, match="validation_loss is one of"):
        TrainConfig(validation_loss="weighted")
    legacy = dataclasses.asdict(TrainConfig())
    del legacy["validation_loss"]
    assert changed_settings(legacy, dataclasses.asdict(TrainConfig())) == {"validation_loss": ("natural", "balanced")}
    assert release.recipe_deviations(legacy) == (
        "differs from the paper's recipe in: validation_loss natural (paper balanced)")


def test_a_sample_is_labelled_by_its_recorded_reward_or_by_table_ones_sample_success(tmp_path):
    # the env's sample success holds for poses 0-2, but pose 1 was never reached (a push on its way)
    synthetic_collection(tmp_path / "data", [1, 1, 0, 0], reached=[True, False, True, True],
                         sample_success=[True, True, True, False])
    recorded = PoseDataset([tmp_path / "data"], points=64, balance=None)
    table_one = PoseDataset([tmp_path / "data"], points=64, balance=None, label="reached_success")
    assert [r["reward"] for r in recorded.records] == [1.0, 1.0, 0.0, 0.0]
    assert [r["reward"] for r in table_one.records] == [1.0, 0.0, 1.0, 0.0]
    # a card counts the data's successes as recorded and, where the records allow, as Table I counts them
    summary = release._collection_summary(tmp_path / "data", recorded.provenance[str(tmp_path / "data")])
    assert (summary["successes"], summary["reached_successes"]) == (2, 2)
    synthetic_collection(tmp_path / "old", [1, 0])
    old = PoseDataset([tmp_path / "old"], points=64, balance=None)
    assert release._collection_summary(tmp_path / "old",
                                       old.provenance[str(tmp_path / "old")])["reached_successes"] is None
    with pytest.raises(ValueError, match="before the sample success was kept"):
        PoseDataset([tmp_path / "old"], points=64, balance=None, label="reached_success")
    with pytest.raises(ValueError, match="label is one of"):
        TrainConfig(label="interaction")
    assert release.recipe_deviations(dataclasses.asdict(TrainConfig(label="reached_success"))) == (
        "differs from the paper's recipe in: label reached_success (paper reward)")


def test_collect_then_train_then_resume(tmp_path):
    data = tmp_path / "data"
    collect(CollectConfig(task="open", robot="floating_finger", episodes=9, shard_size=3), data, quiet=True)
    # the collection as it stood after its first two shards: the run starts on those 6 episodes
    whole = (data / "manifest.json").read_text()
    (data / "manifest.json").write_text(json.dumps({k: v for k, v in json.loads(whole).items()
                                                    if k != "shard-00002.jsonl"}))
    dataset = PoseDataset([data], points=128, balance=None)
    assert len(dataset) == 6 and len(dataset.objects) == 6  # every episode a new procedural object
    sample = dataset[0]
    assert sample["xyz"].shape == (128, 3) and torch.isclose(sample["quaternion"].norm(), torch.tensor(1.0))
    training, held_out = split_objects(dataset.objects, 0.34)
    assert len(held_out) == 2 and not training & held_out
    settings = TrainConfig(max_epochs=2, batch_size=2, points=128, validation=0.34, balance=False, learning_rate=1e-3)
    network = AffordanceConfig(encoder=TINY, hidden=16, proposals=2)
    out = tmp_path / "run"
    result = train([data], out, settings, network, quiet=True)
    assert result["epochs"] == 2
    state = torch.load(out / "last.pt", weights_only=True)
    held_out_successes = sum(r["reward"] > 0.5 for r in dataset.records if r["object"] in held_out)
    assert state["epoch"] == 2 and state["samples"] == {"training": 4, "validation": 2,
                                                        "validation_successes": held_out_successes}
    assert list(state["provenance"]) == [str(data)]
    assert len(state["provenance"][str(data)]["shards"]) == 2 and state["provenance"][str(data)]["episodes"] == 6
    restored = network_from_config(state["network"])
    restored.load_state_dict(state["weights"])
    best = torch.load(out / "best.pt", weights_only=True)
    assert best["epoch"] in (1, 2) and "optimizer" not in best and "schedule" not in best  # last.pt resumes
    assert "optimizer" in state and "schedule" in state
    assert state["best"] <= state["reference"] and state["stale"] in (0, 1)
    # why a run ended, as its card says: the cap here; early stopping, or unfinished when released mid-run
    assert release.stop_reason(state) == "stopped by the 2-epoch cap"
    assert release.stop_reason({**state, "stale": 12}) == "stopped by early stopping"
    assert release.stop_reason({**state, "stale": 3, "training": {**state["training"], "max_epochs": 5}}) == (
        "not finished: released with 3 of the 12 epochs without a 5% improvement that stop it")
    # a later run continues from the last epoch, on the episodes it started with though the collection has grown
    (data / "manifest.json").write_text(whole)
    train([data.resolve()], out, TrainConfig(**{**settings.__dict__, "max_epochs": 3}), network, quiet=True)
    with open(out / "log.csv") as log:
        rows = list(csv.DictReader(log))
    assert [int(row["epoch"]) for row in rows] == [1, 2, 3] and "val_affordance_auc" in rows[0]
    resumed = torch.load(out / "last.pt", weights_only=True)
    assert resumed["samples"] == state["samples"] and resumed["provenance"][str(data.resolve())]["episodes"] == 6
    with pytest.raises(ValueError, match="resume it with its own --data"):
        train([data, tmp_path / "other"], out, TrainConfig(**{**settings.__dict__, "max_epochs": 4}), network,
              quiet=True)


@pytest.mark.parametrize("validation_loss", sorted(VALIDATION_LOSSES))
def test_the_logged_validation_auc_and_loss_score_the_held_out_poses_with_the_epochs_network(tmp_path, validation_loss):
    synthetic_collection(tmp_path / "data", [1, 0, 1, 0, 0, 1, 0, 1, 1, 0, 0, 0])
    settings = TrainConfig(max_epochs=1, batch_size=4, points=64, validation=0.5, balance=False,
                           validation_loss=validation_loss)
    train([tmp_path / "data"], tmp_path / "run", settings, AffordanceConfig(encoder=TINY, hidden=16, proposals=2),
          quiet=True)
    state = torch.load(tmp_path / "run" / "last.pt", weights_only=True)
    network = network_from_config(state["network"])
    network.load_state_dict(state["weights"])
    network.eval()
    everything = PoseDataset([tmp_path / "data"], points=64, balance=None)
    held_out = everything.subset(split_objects(everything.objects, 0.5)[1], None, settings.seed + 1)
    batch = to_batch(torch.utils.data.default_collate([held_out[i] for i in range(len(held_out))]))
    with torch.no_grad():
        context = point_context(network, batch.xyz, batch.point[:, None], batch.task)[:, 0]
        scores = network.affordance_logit(context, batch.quaternion)
    expected = roc_auc(scores, batch.reward > 0.5)
    assert 0 < batch.reward.sum() < len(batch.reward) and not math.isnan(expected)
    assert math.isclose(state["metrics"]["val_affordance_auc"], expected, abs_tol=1e-9)
    # the affordance term: each episode once, or successes and failures (unequal in number here) half each
    each = torch.nn.functional.binary_cross_entropy_with_logits(scores, batch.reward.float(), reduction="none")
    success = batch.reward > 0.5
    assert int(success.sum()) * 2 != len(success)
    expected = each.mean() if validation_loss == "natural" else (each[success].mean() + each[~success].mean()) / 2
    metrics = state["metrics"]
    assert math.isclose(metrics["val_affordance"], float(expected), rel_tol=1e-5)
    assert math.isclose(metrics["val_total"], metrics["val_affordance"] + metrics["val_orientation"]
                        + metrics["val_actionability"], rel_tol=1e-6)


def test_a_trained_checkpoint_proposes_ranked_poses_and_serves_the_agents(tmp_path, monkeypatch):
    import gymnasium as gym

    import baselines
    from baselines.affordance.inference import AffordanceModel, quaternion_to_rotation
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    data = tmp_path / "data"
    collect(CollectConfig(task="open", robot="floating_finger", episodes=4, shard_size=4), data, quiet=True)
    out = tmp_path / "run"
    train([data], out, TrainConfig(max_epochs=1, batch_size=2, points=128, validation=0.25, balance=False),
          AffordanceConfig(encoder=TINY, hidden=16, proposals=2), quiet=True)
    model = AffordanceModel.load(out / "last.pt", orientations=8)
    env = gym.make("AgentAware/OpenOven-v0", obs_mode="pointcloud")
    obs, _ = env.reset(seed=3)
    cloud = {key: obs[key][0].numpy() for key in ("xyz", "normal", "movable_mask")}
    poses = model.best_poses(cloud, task=0.5, n=3)
    assert len(poses) == 3 and [p.score for p in poses] == sorted((p.score for p in poses), reverse=True)
    movable = cloud["xyz"][cloud["movable_mask"]]
    for pose in poses:  # at a movable point (plus the standoff), a proper rotation
        assert np.linalg.norm(movable - pose.point, axis=1).min() <= 0.0101
        assert np.allclose(pose.rotation @ pose.rotation.T, np.eye(3), atol=1e-5)
    q = torch.nn.functional.normalize(torch.randn(5, 4), dim=-1)
    assert torch.allclose(torch.det(quaternion_to_rotation(q)), torch.ones(5), atol=1e-5)
    # both agents run through the registry and the controller
    for name in ("agent_aware", "ee_aware"):
        agent = baselines.make_agent(name, checkpoint=str(out / "last.pt"), orientations=4)
        result = run_episode(env, MPPIPolicy(agent, env, seed=0), 3, name, max_time_s=0.5)
        assert result.reason == "time cap" and len(result.history) == 25

    # where no checkpoint ships, an agent without checkpoint=PATH is refused
    monkeypatch.setattr(inference, "CHECKPOINT_DIR", tmp_path / "none")
    with pytest.raises(ValueError, match="needs checkpoint=PATH"):
        baselines.make_agent("agent_aware")


@pytest.mark.parametrize("path", sorted(CHECKPOINT_DIR.glob("*.pt")), ids=lambda path: path.stem)
def test_a_shipped_checkpoint_loads_safely_has_its_card_and_proposes(path):
    import gymnasium as gym

    from baselines.affordance.inference import AffordanceModel

    assert path.stat().st_size <= 20 * 2**20 and path.with_suffix(".md").is_file()
    state = torch.load(path, weights_only=True)
    assert "optimizer" not in state and sum(data["episodes"] for data in state["data"].values()) >= 3000
    if state.get("kind") == "vatmart":  # VAT-Mart's networks: one checkpoint, conditioned on the task
        from baselines.vatmart.agent import SHIPPED_NAME, VatMartModel
        from baselines.vatmart.trajectory import WAYPOINTS

        assert path.stem == SHIPPED_NAME
        model, tasks = VatMartModel.load(path, proposals=10), ("open", "close")
    else:
        agent, task = path.stem.rsplit("-", 1)
        assert agent in ("agent_aware", "ee_aware") and task in ("open", "close")
        model, tasks = AffordanceModel.load(path, orientations=8), (task,)
    for task in tasks:
        env = gym.make(f"AgentAware/{task.capitalize()}Oven-v0", obs_mode="pointcloud")
        obs, _ = env.reset(seed=1)
        cloud = {key: obs[key][0].numpy() for key in ("xyz", "normal", "movable_mask")}
        signed = 0.5 if task == "open" else -0.5
        # the whole view, then a sliver of the part: one point that the uniform draw of fed points (each model's first
        # draw from its generator, seeded 0 here) misses
        size = len(cloud["xyz"])
        drawn = set(np.random.default_rng(0).choice(size, size=model.points, replace=size < model.points).tolist())
        missed = [i for i in np.flatnonzero(cloud["movable_mask"]) if i not in drawn]
        sliver = dict(cloud, movable_mask=np.zeros_like(cloud["movable_mask"]))
        sliver["movable_mask"][missed[0]] = True
        for seen, n in ((cloud, 2), (sliver, 1)):
            if state.get("kind") == "vatmart":
                pose = model.best_trajectory(seen, signed, np.random.default_rng(0))
                assert len(pose.waypoints) == WAYPOINTS and 0.0 <= pose.score <= 1.0
            else:
                poses = model.best_poses(seen, task=signed, n=n)
                assert len(poses) == n and poses[0].score >= poses[-1].score
                pose = poses[0]
        # on the sliver, the pose is at its point (the standoff off the surface aside)
        assert np.linalg.norm(pose.point - cloud["xyz"][sliver["movable_mask"]][0]) < 0.02
        env.close()


SHIPPED_PAIRS = [name for name in ("agent_aware", "ee_aware")
                 if all(shipped_checkpoint(name, task) for task in TASKS)]


@pytest.mark.parametrize("name", SHIPPED_PAIRS)
def test_an_agent_with_its_shipped_pair_needs_no_checkpoint_and_picks_the_model_by_direction(name):
    import gymnasium as gym

    import baselines
    from policies.episode import run_episode
    from policies.policy import MPPIPolicy

    env = gym.make("AgentAware/OpenOven-v0", obs_mode="pointcloud")
    agent = baselines.make_agent(name, orientations=4)
    for task in TASKS:
        shipped = torch.load(shipped_checkpoint(name, task), weights_only=True)["weights"]
        signed = 0.5 if task == "open" else -0.5
        assert all(torch.equal(agent.model_for(signed).network.state_dict()[k], shipped[k]) for k in shipped)
    result = run_episode(env, MPPIPolicy(agent, env, seed=0), 3, name, max_time_s=0.5)
    assert result.reason == "time cap" and result.history


def test_roc_auc():
    assert roc_auc([0.9, 0.8, 0.2, 0.1], [1, 1, 0, 0]) == 1.0
    assert roc_auc([0.1, 0.2, 0.8, 0.9], [1, 1, 0, 0]) == 0.0
    assert roc_auc([0.5, 0.5], [1, 0]) == 0.5 and roc_auc([0.3, 0.7, 0.4], [1, 0, 1]) == 0.0
    assert math.isnan(roc_auc([0.1, 0.2], [1, 1]))
