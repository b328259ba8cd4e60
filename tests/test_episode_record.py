"""``EpisodeRecord``, a collection's record: every committed line reads, and writes back byte for byte."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.affordance.collect import shipped_datasets
from baselines.affordance.record import EpisodeRecord, PoseOutcome, TrajectoryOutcome


def test_every_committed_record_line_reads_and_writes_back_the_same():
    read, same_bytes = 0, 0
    for dataset in shipped_datasets():
        for path in sorted((dataset / "records").glob("shard-*.jsonl")):
            texts = path.read_text().splitlines()
            if texts and not texts[-1].endswith("}"):
                texts.pop()  # a collection under way is writing it
            for text in texts:
                line = json.loads(text)
                record = EpisodeRecord.from_json(line)
                assert record.to_json() == line, f"{path}: episode {record.episode}"
                # byte for byte, but for the first collections' lines, which held the reward before the task
                if list(line)[2] != "reward":
                    assert json.dumps(record.to_json()) == text, f"{path}: episode {record.episode}"
                    same_bytes += 1
                read += 1
    assert read >= 40_000 and same_bytes >= read - 3100  # the shipped datasets' episodes


def _fields(**changes) -> dict:
    fields = dict(point=np.int32(4), rotation=np.eye(3, dtype=np.float32) / np.float32(3.0), task=np.float32(0.1),
                  start_object=np.float32(0.2), target=np.float32(1.3), start_robot=np.arange(10, dtype=np.float32),
                  episode=5, seed=5, params={"category": "oven", "width": np.float64(0.61)},
                  cloud_points=100, cloud_sha256="ab" * 32)
    return {**fields, **changes}


def test_a_record_keeps_float32_values_exactly_and_leaves_out_what_its_kind_lacks():
    pose = EpisodeRecord.of(PoseOutcome.refused(), **_fields(), wall_s=np.float32(1.25), precheck="ik")
    line = pose.to_json()
    assert list(line) == ["point", "rotation", "task", "start_object", "target", "start_robot", "episode", "seed",
                          "params", "reward", "reached", "moved_deg", "reach_moved_deg", "sample_success", "wall_s",
                          "precheck", "cloud_points", "cloud_sha256"]
    assert np.float32(line["task"]) == np.float32(0.1) and line["rotation"][0][0] == float(np.float32(1 / 3))
    assert EpisodeRecord.from_json(json.loads(json.dumps(line))).to_json() == line
    arrays = pose.arrays()
    assert arrays["rotation"].dtype == np.float32 and arrays["reward"].dtype == np.int8
    assert json.loads(str(arrays["params"]))["width"] == 0.61 and str(arrays["precheck"]) == "ik"
    trajectory = EpisodeRecord.of(TrajectoryOutcome(waypoints=np.zeros((5, 6), np.float32), guided=True,
                                                    achieved=0.25, reward=1, reached=True), **_fields())
    assert "precheck" not in trajectory.to_json() and "moved_deg" not in trajectory.to_json()
    assert trajectory.arrays()["waypoints"].shape == (5, 6) and str(trajectory.arrays()["precheck"]) == ""


def test_a_record_line_of_another_layout_is_refused_with_what_is_wrong():
    line = EpisodeRecord.of(PoseOutcome.refused(), **_fields()).to_json()
    with pytest.raises(ValueError, match="unknown fields \\['colour'\\]"):
        EpisodeRecord.from_json({**line, "colour": "red"})
    with pytest.raises(ValueError, match="without a field it needs"):
        EpisodeRecord.from_json({key: value for key, value in line.items() if key != "reward"})
    with pytest.raises(ValueError, match="schema 2; this version reads 1"):
        EpisodeRecord.from_json(line, schema=2)
