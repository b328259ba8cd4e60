"""Pose-module data collection: records, shards with checksums, workers, and resume after a kill."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from baselines.affordance.collect import CollectedEpisode, Collection, cloud_checksum, collect
from baselines.affordance.config import CollectConfig
from baselines.affordance.record import EpisodeRecord


def _episodes(directory) -> list[int]:
    collection = Collection.open(directory)
    return [record.episode for shard in collection.finished_shards() for record in collection.records(shard)]


def test_a_small_run_writes_checked_shards_of_whole_records(tmp_path):
    config = CollectConfig(task="close", robot="floating_finger", episodes=3, shard_size=2)
    result = collect(config, tmp_path, quiet=True)
    assert result["collected"] == 3 and result["total"] == 3 and _episodes(tmp_path) == [0, 1, 2]
    collection = Collection.open(tmp_path)
    assert collection.config == config
    shard = collection.shard_arrays(0)
    offsets = shard["offsets"]
    assert len(offsets) == 3 and offsets[-1] == len(shard["xyz"]) == len(shard["movable"])
    for i in range(2):  # every pose is at a movable point of its own cloud, within 45 deg of the inward normal
        cloud = slice(offsets[i], offsets[i + 1])
        point = shard["point"][i]
        assert shard["movable"][cloud][point]
        normal = shard["normal"][cloud][point].astype(float)
        finger = shard["rotation"][i][:, 2]
        assert float(finger @ -normal) / np.linalg.norm(normal) >= np.cos(np.radians(45.0)) - 1e-3
    assert shard["task"][0] < 0 and set(shard["reward"].tolist()) <= {0, 1}
    assert json.loads(str(shard["params"][0]))["category"] == "oven"
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert (shard["wall_s"] > 0).all()
    assert manifest["shard-00000.jsonl"]["seconds"] == pytest.approx(float(shard["wall_s"].sum()), rel=1e-5)
    # the floating finger starts at the pose: nothing refuses it
    assert shard["precheck"].tolist() == ["", ""]
    # what persists is small text; the clouds sit in a cache that stays out of version control
    assert (tmp_path / ".gitignore").read_text().splitlines()[0] == "clouds/"
    assert sum(path.stat().st_size for path in (tmp_path / "records").iterdir()) < 3 * 2000
    # a second run of the same settings has nothing left to do, also where the run's settings predate a setting
    # (it is at its default there); other settings are refused
    assert collect(config, tmp_path, quiet=True)["collected"] == 0
    settings = json.loads((tmp_path / "config.json").read_text())
    del settings["interaction"]
    (tmp_path / "config.json").write_text(json.dumps(settings))
    assert collect(config, tmp_path, quiet=True)["collected"] == 0
    with pytest.raises(ValueError, match="another run's settings"):
        Collection.create(tmp_path, CollectConfig(task="open", robot="floating_finger", episodes=3, shard_size=2))
    # a changed record is caught by its shard's checksum
    records = tmp_path / "records" / "shard-00001.jsonl"
    line = json.loads(records.read_text())
    records.write_text(json.dumps({**line, "reward": 1 - line["reward"]}) + "\n")
    with pytest.raises(ValueError, match="checksum mismatch"):
        Collection(tmp_path, config).verify()


def test_the_clouds_are_regenerated_from_the_records_and_checked(tmp_path):
    from baselines.affordance.collect import regenerate_clouds

    config = CollectConfig(task="open", robot="floating_finger", episodes=2, shard_size=2, seed=30)
    collect(config, tmp_path, quiet=True)
    collection = Collection.open(tmp_path)
    kept = collection.shard_arrays(0)
    # a new machine has the records only
    shutil.rmtree(tmp_path / "clouds")
    again = collection.shard_arrays(0)  # regenerates the missing clouds, each checked against its record
    assert all(np.array_equal(kept[key], again[key]) for key in ("xyz", "normal", "movable", "offsets", "point"))
    assert regenerate_clouds(collection, episodes=1, write=False).checked == 1
    # a cloud whose bytes do not come back as recorded is checked against its shard's reference
    records = tmp_path / "records" / "shard-00000.jsonl"
    lines = [json.loads(text) for text in records.read_text().splitlines()]
    lines[1]["cloud_sha256"] = "0" * 64
    records.write_text("".join(json.dumps(line) + "\n" for line in lines))
    done = regenerate_clouds(collection, [0], write=False)
    assert (done.identical, done.within_tolerance) == (1, 1)
    # and without one it is an error naming the episode
    collection.references_path(0).unlink()
    with pytest.raises(ValueError, match="episode 1 .env seed 31.: the regenerated cloud .* no reference"):
        regenerate_clouds(collection, [0], write=False)


def test_an_unfinished_shard_keeps_its_references_for_another_cpu(tmp_path):
    from baselines.affordance.collect import regenerate_clouds, run_collection_episode
    from baselines.affordance.references import load_references

    config = CollectConfig(task="open", robot="floating_finger", episodes=2, shard_size=2, seed=30)
    collection = Collection.create(tmp_path, config)
    envs: dict = {}
    collection.save_episode(0, 0, run_collection_episode(config, 0, envs))
    for env in envs.values():
        env.close()
    assert list(load_references(collection.references_path(0))) == [0]
    # handed over before the shard finished: the records and references only, on a CPU that rounds differently
    shutil.rmtree(tmp_path / "clouds")
    records = collection.records_path(0)
    records.write_text(json.dumps({**json.loads(records.read_text()), "cloud_sha256": "0" * 64}) + "\n")
    done = regenerate_clouds(collection, [0], write=False)
    assert (done.identical, done.within_tolerance) == (0, 1)


def test_killed_mid_way_and_restarted_yields_each_episode_once(tmp_path):
    command = [sys.executable, "-m", "aae", "collect", "--task", "open", "--robot", "floating_finger",
               "--episodes", "2", "--shard-size", "1", "--out", str(tmp_path)]
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.time() + 240
    while time.time() < deadline and not list(tmp_path.glob("records/shard-*.jsonl")):
        time.sleep(0.05)
    os.killpg(run.pid, signal.SIGKILL)  # mid-way: at least one episode written, not all
    run.wait()
    assert "2/2 episodes" not in run.stdout.read().decode()
    # an append cut short by the kill leaves a partial line: it is dropped and its episode collected again
    with open(tmp_path / "records" / "shard-00001.jsonl", "a") as handle:
        handle.write('{"episode": 1, "rew')
    out = subprocess.run(command, capture_output=True, text=True, timeout=600).stdout
    assert f"{tmp_path}: 2/2 episodes" in out
    assert _episodes(tmp_path) == [0, 1]
    assert Collection(tmp_path, CollectConfig(task="open", robot="floating_finger", episodes=2,
                                              shard_size=1)).verify() == 2
    assert not list(tmp_path.glob("clouds/shard-*/"))  # staging folders merged away
    assert all(text.startswith("{") and text.endswith("}") for text in
               (tmp_path / "records" / "shard-00001.jsonl").read_text().splitlines())


def test_parallel_workers_split_the_shards(tmp_path):
    config = CollectConfig(task="open", robot="floating_finger", episodes=4, shard_size=2, seed=10)
    result = collect(config, tmp_path, workers=2, quiet=True)
    assert result["collected"] == 4 and sorted(_episodes(tmp_path)) == [0, 1, 2, 3]
    assert [record.seed for record in Collection.open(tmp_path).records(1)] == [12, 13]


def test_workers_merging_shards_at_once_keep_every_manifest_entry(tmp_path):
    config = CollectConfig(task="open", robot="floating_finger", episodes=48, shard_size=1)
    collection = Collection.create(tmp_path, config)
    for episode in range(config.episodes):
        cloud = dict(xyz=np.zeros((2, 3), np.float16), normal=np.zeros((2, 3), np.float16), movable=np.ones(2, bool))
        record = EpisodeRecord(point=0, rotation=np.eye(3, dtype=np.float32), task=0.5, start_object=0.0, target=1.0,
                               start_robot=np.zeros(6, np.float32), episode=episode, seed=episode, params={},
                               reward=episode % 2, reached=True, cloud_points=2, cloud_sha256=cloud_checksum(cloud))
        collection.save_episode(episode, episode, CollectedEpisode(cloud, record))
    # four processes, each merging every fourth shard of the same collection
    merge = ("import sys; from baselines.affordance.collect import Collection; "
             "from baselines.affordance.config import CollectConfig; "
             f"c = Collection(sys.argv[1], {config!r}); "
             f"[c.finish_shard(k) for k in range(int(sys.argv[2]), {config.episodes}, 4)]")
    merging = [subprocess.Popen([sys.executable, "-c", merge, str(tmp_path), str(i)]) for i in range(4)]
    assert [run.wait(timeout=120) for run in merging] == [0, 0, 0, 0]
    assert sorted(_episodes(tmp_path)) == list(range(48)) and collection.verify() == 48


def test_the_full_robot_precheck_labels_a_refused_pose_a_failure_without_the_controller(tmp_path):
    from baselines.affordance.collect import run_collection_episode

    config = CollectConfig(task="close", robot="mobile_panda_finger", episodes=40, precheck="ik_collision")
    envs: dict = {}
    # the first of these seeds whose drawn pose the check refuses (the robot at its IK solution touches the oven)
    for episode in range(0, 40, 2):
        record = run_collection_episode(config, episode, envs).record
        if record.precheck:
            break
    assert record.precheck in ("ik", "footprint", "contact")
    assert record.reward == 0 and not record.reached and record.wall_s < 3.0
    for env in envs.values():
        env.close()


def test_label_repeatability_measures_how_far_rewards_are_the_poses():
    from baselines.affordance.metrics import label_repeatability, roc_auc

    rng = np.random.default_rng(0)
    # every pose's two runs agree: the reward is the pose's, nothing caps a predictor
    fixed = (rng.random(200) < 0.3).astype(int)
    same = label_repeatability(np.stack([fixed, fixed], 1), bootstrap=20)
    assert same["split"] == 0 and same["run_as_score_auc"] == 1 and same["ceiling_auc"] == 1
    # 30% successes, and as many poses succeed twice as independent runs of one p = 0.3 give: no ranking
    # beats chance
    pairs = [[1, 1]] * 9 + [[1, 0]] * 21 + [[0, 1]] * 21 + [[0, 0]] * 49
    coin = label_repeatability(np.array(pairs), bootstrap=20)
    assert coin["rate"] == pytest.approx(0.3) and coin["split"] == pytest.approx(0.42) and coin["ceiling_auc"] == 0.5
    # a uniform law of p attains the ceiling: it is the ROC-AUC of scoring by p itself against one run's rewards
    p = rng.uniform(0.1, 0.7, 4000)
    rewards = (rng.random((4000, 2)) < p[:, None]).astype(int)
    result = label_repeatability(rewards, bootstrap=50)
    assert abs(result["ceiling_auc"] - roc_auc(p, rewards[:, 0])) < 0.02
    assert result["ceiling_low"] < result["ceiling_auc"] < result["ceiling_high"] < 1
    assert result["run_as_score_auc"] < result["ceiling_auc"]  # another noisy run is a worse score than p
    # any other law stays below it: two kinds of pose, p = 0.05 or 0.6 (ideal ROC-AUC 0.814, ceiling 0.862)
    p = rng.choice([0.05, 0.6], 4000)
    rewards = (rng.random((4000, 2)) < p[:, None]).astype(int)
    result = label_repeatability(rewards, bootstrap=50)
    assert result["ceiling_auc"] > roc_auc(p, rewards[:, 0]) + 0.02
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        label_repeatability(np.zeros((4, 3)))


def test_the_sample_success_reward_labels_by_the_envs_success_and_both_are_recorded(tmp_path):
    config = CollectConfig(task="close", robot="floating_finger", episodes=3, shard_size=3, seed=50,
                           reward="sample_success")
    collect(config, tmp_path, quiet=True)
    records = Collection.open(tmp_path).records(0)
    assert [record.reward for record in records] == [int(record.sample_success) for record in records]
    assert all(record.moved_deg >= 5.0 for record in records if record.sample_success)
    with pytest.raises(ValueError, match="reward must be one of"):
        CollectConfig(reward="motion")
    with pytest.raises(ValueError, match="precheck must be one of"):
        CollectConfig(precheck="collision")


def test_the_sign_test_of_the_shipping_gate():
    from baselines.affordance.gate import sign_test

    assert sign_test(10, 0) == pytest.approx(2.0**-10)
    assert sign_test(0, 0) == 1.0 and sign_test(3, 3) == pytest.approx(0.65625)
    # the earlier close run's figures: 89 of 200 against 57 of 200 is significant only with enough discordant pairs
    assert sign_test(45, 13) < 0.01 < sign_test(20, 8)


def test_aae_gate_pits_a_checkpoints_top_proposal_against_the_random_pose(capsys, tmp_path):
    from aae.cli import main
    from baselines.affordance.collect import file_sha256
    from baselines.affordance.gate import ROW_KEYS
    from baselines.affordance.inference import CHECKPOINT_DIR

    main(["gate", "--checkpoint", str(CHECKPOINT_DIR / "ee_aware-close.pt"), "--task", "close", "--robot",
          "floating_finger", "--objects", "2", "--out", str(tmp_path / "gate.jsonl")])
    out = capsys.readouterr().out
    assert ("close, floating_finger: 2 unseen objects (env seeds 1000000...1000001); reached and moved: top proposal"
            in out)
    assert "sign test p = " in out and "(p < 0.01)" in out and "moved, reached or not: " in out
    rows = [json.loads(line) for line in (tmp_path / "gate.jsonl").read_text().splitlines()]
    assert [row["seed"] for row in rows] == [1000000, 1000001] and all(ROW_KEYS <= set(row) for row in rows)
    # each row names the checkpoint file it ran, so a model card is built from this checkpoint's gate alone
    assert {row["checkpoint_sha256"] for row in rows} == {file_sha256(CHECKPOINT_DIR / "ee_aware-close.pt")}
    # run again on one more object with the same file: only that object is tried, the first two are kept as they were
    main(["gate", "--checkpoint", str(CHECKPOINT_DIR / "ee_aware-close.pt"), "--task", "close", "--robot",
          "floating_finger", "--objects", "3", "--out", str(tmp_path / "gate.jsonl")])
    again = [json.loads(line) for line in (tmp_path / "gate.jsonl").read_text().splitlines()]
    assert again[:2] == rows and [row["seed"] for row in again] == [1000000, 1000001, 1000002]
    with pytest.raises(SystemExit, match="aae gate: error: .*holds another gate run"):
        main(["gate", "--checkpoint", str(CHECKPOINT_DIR / "ee_aware-open.pt"), "--task", "close", "--robot",
              "floating_finger", "--objects", "3", "--out", str(tmp_path / "gate.jsonl")])
    # another checkpoint's gate takes the random pose's outcome from this one where the drawn pose is the same, and
    # tries it where the recorded digest differs: a trial is deterministic, so the outcome tried again is the same
    assert all(row["config_sha256"] == again[0]["config_sha256"] and not row["random_reused"] for row in again)
    earlier = tmp_path / "earlier.jsonl"
    earlier.write_text("".join(json.dumps(dict(row, random_pose_sha256="0" * 64) if row["index"] == 1 else row) + "\n"
                               for row in again))
    main(["gate", "--checkpoint", str(CHECKPOINT_DIR / "ee_aware-open.pt"), "--task", "close", "--robot",
          "floating_finger", "--objects", "2", "--out", str(tmp_path / "other.jsonl"), "--random-from", str(earlier)])
    assert "random outcomes taken from an earlier gate: 1" in capsys.readouterr().out
    other = [json.loads(line) for line in (tmp_path / "other.jsonl").read_text().splitlines()]
    assert [row["random_reused"] for row in other] == [True, False]
    for row, before in zip(other, again[:2], strict=True):
        assert row["random_pose_sha256"] == before["random_pose_sha256"]
        assert (row["random"], row["random_reached"]) == (before["random"], before["random_reached"])
    with pytest.raises(SystemExit, match="aae gate: error: .*holds no gate row of these settings"):
        main(["gate", "--checkpoint", str(CHECKPOINT_DIR / "ee_aware-open.pt"), "--task", "open", "--robot",
              "floating_finger", "--objects", "1", "--random-from", str(earlier)])


def test_a_gate_counts_a_success_as_table_one_does_reached_and_moved():
    from baselines.affordance.gate import gate_counts

    def row(model, model_reached, random, random_reached):
        return dict(model=model, model_reached=model_reached, random=random, random_reached=random_reached)

    # a push during an unreached pose's reach moved the part: no success, though the env's sample success holds
    counts = gate_counts([row(True, True, True, False), row(True, True, False, True), row(False, False, True, True)])
    assert (counts["model"], counts["random"], counts["wins"], counts["losses"]) == (2, 1, 2, 1)
    assert (counts["model_moved"], counts["random_moved"]) == (2, 2)
    with pytest.raises(ValueError, match="from before the reach was recorded"):
        gate_counts([dict(model=True, random=False)])
