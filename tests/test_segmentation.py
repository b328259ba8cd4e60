"""The paper's segmentation pipeline gets the movable part back from a displaced, noisy, cluttered cloud."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make

from agent_aware_envs.objects.geometry import rotation_about
from agent_aware_envs.sensors import SEGMENTATION_IDS
from agent_aware_envs.sensors.segmentation import (
    expected_cloud,
    object_box_mask,
    register,
    segment_movable_part,
    transfer_mask,
)


def _observed(env_id: str, seed: int):
    env, base = make(env_id, obs_mode="pointcloud", protocol="full")
    obs, _ = env.reset(seed=seed)
    return base, {key: value[0].numpy() for key, value in obs.items()}


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


IDS = ["OpenOven", "CloseOven", "OpenDishwasher", "CloseDishwasher", "OpenSafe", "CloseSafe", "OpenTable",
       "CloseTable", "OpenWashingMachine", "CloseWashingMachine"]


def _displaced(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random rigid transform about the cloud's centre (<= 20 cm, <= 15 deg), 3 mm noise, 10% outliers appended."""
    axis = rng.normal(size=3)
    rotation = rotation_about(axis / np.linalg.norm(axis), np.radians(rng.uniform(-15.0, 15.0)))
    shift = rng.normal(size=3)
    shift *= rng.uniform(0.0, 0.2) / np.linalg.norm(shift)
    centre = points.mean(0)
    moved = (points - centre) @ rotation.T + centre + shift + rng.normal(0.0, 0.003, size=points.shape)
    outliers = rng.uniform(moved.min(0) - 0.1, moved.max(0) + 0.1, size=(len(moved) // 9, 3))  # 10% of the result
    return np.concatenate([moved, outliers])


@pytest.mark.parametrize("clouds", [10, pytest.param(40, marks=pytest.mark.slow)])
def test_a_displaced_noisy_cloud_gets_its_movable_part_back(clouds):
    scores = {}
    for i in range(clouds):
        env_id, seed = f"AgentAware/{IDS[i % 10]}-v0", 100 + i
        base, obs = _observed(env_id, seed)
        on_object = np.isin(obs["segmentation"], [SEGMENTATION_IDS["object_base"], SEGMENTATION_IDS["movable"]])
        points, truth = obs["xyz"][on_object], obs["movable_mask"][on_object]
        if truth.sum() < 100:  # the part hardly in view (e.g. a drawer seen edge-on): nothing to get back
            continue
        cloud = _displaced(points, np.random.default_rng(seed))
        truth = np.concatenate([truth, np.zeros(len(cloud) - len(truth), dtype=bool)])
        expected, expected_mask = expected_cloud(base.object_model, base.camera_config, base.sensor.camera_pose())
        transform = register(expected, cloud)
        registered = expected @ transform[:3, :3].T + transform[:3, 3]
        scores[(env_id, seed)] = _iou(transfer_mask(cloud, registered, expected_mask), truth)
    assert len(scores) >= 3 * clouds // 4  # a few drawers are seen edge-on
    assert min(scores.values()) >= 0.9, scores


def test_the_object_box_selects_the_object_from_the_scene():
    base, obs = _observed("AgentAware/OpenWashingMachine-v0", 6)  # floor-standing: the floor is cut off
    inside = object_box_mask(obs["xyz"], base.object_model)
    on_object = np.isin(obs["segmentation"], [SEGMENTATION_IDS["object_base"], SEGMENTATION_IDS["movable"]])
    assert bool(np.all(inside[on_object & (obs["xyz"][:, 2] > 0.01)]))  # all but what touches the floor
    assert (inside & ~on_object).sum() < 0.02 * on_object.sum()
    # the whole pipeline on the undisturbed scene cloud
    mask = segment_movable_part(obs["xyz"], base.object_model, base.camera_config, base.sensor.camera_pose())
    assert _iou(mask, obs["movable_mask"]) >= 0.9
