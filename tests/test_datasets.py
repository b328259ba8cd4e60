"""Datasets that survive a new machine: records in the repository, clouds regenerated from the seeds and checked."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil

import numpy as np
import pytest
import torch

from aae.cli import main
from agent_aware_envs.objects.physics import DEFAULT_JOINT_PHYSICS
from baselines.affordance.collect import ROTATION_ATOL, Collection, collect, shipped_datasets
from baselines.affordance.config import CollectConfig
from baselines.affordance.inference import CHECKPOINT_DIR
from baselines.affordance.references import CloudReference, load_references, sample_indices, save_references


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    directory = tmp_path_factory.mktemp("datasets") / "ee_aware-close"
    # a light joint: the random poses of 6 episodes close some doors, so training sees both classes
    collect(CollectConfig(task="close", robot="floating_finger", episodes=6, shard_size=3, seed=40,
                          joint_physics="calibrated"), directory, quiet=True)
    return directory


def test_the_dataset_commands_list_verify_and_regenerate(dataset, capsys):
    main(["dataset", "list", str(dataset)])
    out = capsys.readouterr().out
    assert f"{dataset}: close, floating_finger, check ik; 6/6 episodes in 2 finished shards" in out
    assert "clouds regenerated for 2/2 shards" in out
    main(["dataset", "verify", str(dataset), "--episodes", "4"])
    assert (f"{dataset}: records of 6 episodes match their checksums; the clouds of the first 4 regenerated from their "
            "seeds match theirs") in capsys.readouterr().out
    shutil.rmtree(dataset / "clouds")
    main(["dataset", "list", str(dataset)])
    assert "clouds regenerated for 0/2 shards" in capsys.readouterr().out
    main(["dataset", "regenerate", str(dataset)])
    assert f"{dataset}: the clouds of 6 episodes in 2 shards regenerated and checked" in capsys.readouterr().out
    assert Collection.open(dataset).shard_arrays(1)["seed"].tolist() == [43, 44, 45]


def _edited_copy(dataset, copy, edit, rehash=True):
    """A records-only copy of ``dataset`` whose first record ``edit`` changed, its manifest rehashed if ``rehash``."""
    shutil.copytree(dataset, copy, ignore=shutil.ignore_patterns("clouds"))
    records = copy / "records" / "shard-00000.jsonl"
    lines = [json.loads(text) for text in records.read_text().splitlines()]
    edit(lines[0])
    records.write_text("".join(json.dumps(line) + "\n" for line in lines))
    if rehash:
        manifest = json.loads((copy / "manifest.json").read_text())
        manifest["shard-00000.jsonl"]["sha256"] = hashlib.sha256(records.read_bytes()).hexdigest()
        (copy / "manifest.json").write_text(json.dumps(manifest))
    return copy


def _shift_point(line):
    line["point"] += 1


def test_a_changed_record_fails_verification_with_its_episode(dataset, tmp_path):
    with pytest.raises(SystemExit, match="checksum mismatch"):
        main(["dataset", "verify", str(_edited_copy(dataset, tmp_path / "unhashed", _shift_point, rehash=False))])
    with pytest.raises(SystemExit, match="episode 0 .env seed 40.: the regenerated pose differs"):
        main(["dataset", "verify", str(_edited_copy(dataset, tmp_path / "rehashed", _shift_point))])


@pytest.mark.parametrize("shift, verifies", [(0.5 * ROTATION_ATOL, True), (1e-3, False)])
def test_a_recorded_rotation_verifies_within_its_tolerance_only(dataset, tmp_path, capsys, shift, verifies):
    """Rounding in the last bits (another CPU's vector math) verifies; a rotation off by more does not."""
    def tilt(line):
        line["rotation"][0][0] += shift

    copy = _edited_copy(dataset, tmp_path / "copy", tilt)
    if verifies:
        main(["dataset", "verify", str(copy)])
        assert "regenerated from their seeds match theirs" in capsys.readouterr().out
    else:
        with pytest.raises(SystemExit, match="episode 0 .env seed 40.: the regenerated pose differs"):
            main(["dataset", "verify", str(copy)])


def test_a_finished_shard_keeps_references_of_its_clouds_and_its_numerics(dataset):
    collection = Collection.open(dataset)
    arrays = collection.shard_arrays(1)
    references = load_references(collection.references_path(1))
    assert sorted(references) == [3, 4, 5]
    first = arrays["offsets"][0], arrays["offsets"][1]
    cloud = {key: arrays[key][first[0]:first[1]] for key in ("xyz", "normal", "movable")}
    assert references[3].differences(cloud) == [] and references[3].points == len(cloud["xyz"])
    entry = json.loads((dataset / "manifest.json").read_text())["shard-00001.jsonl"]
    assert entry["numerics"]["cpu"] and entry["numerics"]["format"] == 1


def test_a_reference_accepts_a_float16_step_and_names_what_lies_further():
    rng = np.random.default_rng(0)
    cloud = dict(xyz=rng.uniform(-2, 2, (500, 3)).astype(np.float16),
                 normal=rng.uniform(-1, 1, (500, 3)).astype(np.float16), movable=rng.random(500) < 0.3)
    reference = CloudReference.of(cloud)
    sampled = sample_indices(500)[2]
    one_step = {**cloud, "xyz": cloud["xyz"].copy()}
    one_step["xyz"][sampled, 0] = np.nextafter(one_step["xyz"][sampled, 0], np.float16(9))
    assert reference.differences(one_step) == []
    moved = {**cloud, "xyz": cloud["xyz"] + np.array([0.01, 0.0, 0.0], np.float16)}
    assert any("the points' mean 9.8" in p for p in reference.differences(moved))  # 1 cm in float16 steps
    assert any("8 of 8 sampled points off" in p for p in reference.differences(moved))
    one_turned = {**cloud, "normal": cloud["normal"].copy()}
    one_turned["normal"][sampled] = -one_turned["normal"][sampled]  # a ray along an edge, the other face hit
    assert reference.differences(one_turned) == []
    two_turned = {**one_turned, "normal": one_turned["normal"].copy()}
    two_turned["normal"][sample_indices(500)[5]] *= -1
    assert any("2 of 8 sampled points off" in p for p in reference.differences(two_turned))
    flipped = {**cloud, "movable": ~cloud["movable"]}
    assert any("points on the movable part" in p for p in reference.differences(flipped))
    one_flipped = {**cloud, "movable": cloud["movable"].copy()}
    one_flipped["movable"][0] = not one_flipped["movable"][0]  # a ray along the door's edge
    assert reference.differences(one_flipped) == []
    assert reference.differences({key: value[:-1] for key, value in cloud.items()}) == ["499 points, the reference 500"]


def _other_bytes(line):
    line["cloud_sha256"] = "0" * 64  # as a cloud regenerated on a CPU that rounds one value the other way


def test_a_cloud_whose_bytes_differ_verifies_within_its_reference_only(dataset, tmp_path, capsys):
    copy = _edited_copy(dataset, tmp_path / "other-cpu", _other_bytes)
    main(["dataset", "verify", str(copy)])
    assert "(5 to the byte, 1 within tolerance of their references)" in capsys.readouterr().out
    path = Collection.open(copy).references_path(0)
    references = load_references(path)
    shifted = references[0]
    references[0] = CloudReference(shifted.points, shifted.movable, shifted.mean + 0.005, shifted.xyz, shifted.normal)
    save_references(path, sorted(references), [references[e] for e in sorted(references)])
    with pytest.raises(SystemExit,
                       match=r"episode 0 .env seed 40.: .* beyond tolerance: the points' mean 8.660 mm off"):
        main(["dataset", "verify", str(copy)])
    path.unlink()
    with pytest.raises(SystemExit, match="episode 0 .env seed 40.: .*the shard has no reference"):
        main(["dataset", "verify", str(copy)])


def test_a_point_that_changed_sides_moves_the_draw_one_place_along_the_part(dataset, monkeypatch, capsys):
    """A ray along the door's edge hits the frame on another CPU: the draw's k-th movable point is the next one."""
    import baselines.affordance.collect as collect_module

    seen = collect_module.object_cloud

    def one_point_off_the_part(base, rng, max_points):
        cloud = seen(base, rng, max_points)
        cloud["movable"][np.flatnonzero(cloud["movable"])[0]] = False
        return cloud

    monkeypatch.setattr(collect_module, "object_cloud", one_point_off_the_part)
    main(["dataset", "verify", str(dataset), "--episodes", "1"])
    assert "(0 to the byte, 1 within tolerance of their references)" in capsys.readouterr().out


def test_training_reads_a_dataset_from_its_records_alone_and_names_it(dataset, tmp_path, capsys):
    records_only = tmp_path / "records-only"
    shutil.copytree(dataset, records_only, ignore=shutil.ignore_patterns("clouds"))
    run = tmp_path / "run"
    main(["train", "--data", str(records_only), "--out", str(run), "--epochs", "2", "--points", "64",
          "--data-episodes", "4", "--validation", "0.25"])
    assert f"{run}: 2 epochs" in capsys.readouterr().out
    state = torch.load(run / "last.pt", weights_only=True)
    assert state["provenance"] == {str(records_only): dict(
        shards={name: entry["sha256"] for name, entry in json.loads((dataset / "manifest.json").read_text()).items()},
        episodes=4)}
    assert state["samples"]["training"] + state["samples"]["validation"] <= 4
    assert (records_only / "clouds" / "shard-00000.npz").exists()  # regenerated on the way


def test_every_shipped_dataset_regenerates_its_first_50_clouds(capsys):
    """The fresh-clone check of the committed data: each dataset's records and the clouds of its first 50 episodes."""
    datasets = shipped_datasets()
    if datasets:
        main(["dataset", "verify", "--episodes", "50"])
        out = capsys.readouterr().out
        assert out.count("regenerated from their seeds match theirs") == len(datasets)
    for directory in datasets:  # every finished shard has its clouds' references, to verify on any CPU
        collection = Collection.open(directory)
        assert all(collection.references_path(shard).exists() for shard in collection.finished_shards()), directory
    total = sum(path.stat().st_size for directory in datasets for path in directory.rglob("*")
                if path.is_file() and "clouds" not in path.parts)
    assert total <= 128 * 2**20, f"the committed datasets hold {total / 2**20:.1f} MB, over 128 MB"


def test_every_shipped_checkpoint_trained_on_a_committed_dataset_names_it():
    names = {path.name for path in shipped_datasets()}
    for checkpoint in sorted(CHECKPOINT_DIR.glob("*.pt")):
        provenance = torch.load(checkpoint, weights_only=True)["provenance"]
        named = [path for path, entry in provenance.items() if isinstance(entry, dict) and "shards" in entry]
        for path in named:
            assert (path.startswith("baselines/affordance/datasets/")
                    and path.split("/")[-1] in names), (checkpoint, path)


def test_a_dataset_names_its_joint_physics_and_one_from_before_the_setting_reads_as_collected(tmp_path):
    assert CollectConfig().joint_physics == DEFAULT_JOINT_PHYSICS
    with pytest.raises(ValueError, match="calibrated-balanced"):
        CollectConfig(joint_physics="rubbery")
    settings = dataclasses.asdict(CollectConfig(task="close"))
    del settings["joint_physics"]  # a config.json written before the setting
    (tmp_path / "config.json").write_text(json.dumps(settings))
    assert Collection.open(tmp_path).config.joint_physics == "calibrated-balanced"
    Collection.create(tmp_path, CollectConfig(task="close", joint_physics="calibrated-balanced"))  # the same run
    with pytest.raises(ValueError, match="another run's settings"):
        Collection.create(tmp_path, CollectConfig(task="close"))
