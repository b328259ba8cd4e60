"""Procedural objects.

Enough distinct valid variants, they load in SAPIEN, and the object model matches the simulator.
"""

from __future__ import annotations

import numpy as np
import pytest
import sapien
from conftest import make, zero_action

from agent_aware_envs import CATEGORIES, ObjectModel, sample_object
from agent_aware_envs.objects.geometry import bounds
from agent_aware_envs.tasks.registration import env_id

REALISTIC_SIZE = dict(  # (min, max) of the largest dimension, metres
    oven=(0.5, 0.9), dishwasher=(0.44, 0.65), safe=(0.35, 0.85), table=(0.8, 1.45), washing_machine=(0.8, 0.95),
)


@pytest.mark.parametrize("category", CATEGORIES)
def test_at_least_100_distinct_valid_variants(category):
    specs = [sample_object(category, np.random.default_rng(seed)) for seed in range(120)]  # validates each
    assert len({spec.variant_key for spec in specs}) >= 100
    lo, hi = REALISTIC_SIZE[category]
    for spec in specs:
        assert lo <= spec.size.max() <= hi, spec.size
    handle_types = {spec.params["handle_type"] for spec in specs}
    assert len(handle_types) >= 2
    if category in ("safe", "washing_machine", "table"):
        assert {spec.params.get("hinge_side") for spec in specs} >= {"left", "right"}
    if category == "table":
        assert {spec.joint.type for spec in specs} == {"revolute", "prismatic"}


@pytest.mark.parametrize("category", CATEGORIES)
def test_sampled_variants_load_and_match_their_spec(category):
    env, base = make(env_id("open", category))
    for seed in range(4):
        env.reset(seed=seed)
        spec = base.object_spec
        assert base.object.max_dof == 1
        joint = base.object.active_joints[0]
        limits = joint.get_limits()[0].numpy()
        assert np.allclose(limits, spec.joint.limits, atol=1e-5)
        assert joint.type[0] == spec.joint.type
        # the simulated collision shapes span the spec's geometry
        links = base.object.links_map
        n_shapes = sum(len(link._objs[0].get_collision_shapes()) for link in (links["base"], links["movable"]))
        assert n_shapes == len(spec.base_parts) + len(spec.movable_parts) + len(spec.handle_parts)


@pytest.mark.parametrize("category", CATEGORIES)
def test_object_model_follows_the_simulated_link(category):
    env, base = make(env_id("open", category), protocol="vatmart")
    env.reset(seed=5)
    movable = base.object.links_map["movable"]
    spec = base.object_spec
    for q in np.linspace(*spec.joint.limits, 4):
        base.object.set_qpos(np.array([[q]], dtype=np.float32))
        model = base.object_model
        assert isinstance(model, ObjectModel) and model.qpos == pytest.approx(q, abs=1e-6)
        link_pose = movable.pose.raw_pose[0].numpy()
        link_matrix = sapien.Pose(link_pose[:3], link_pose[3:]).to_transformation_matrix()
        assert np.allclose(link_matrix, model.movable_transform(q), atol=1e-4)
        expected_handle = link_matrix[:3, :3] @ spec.handle_point + link_matrix[:3, 3]
        assert np.allclose(model.handle_point, expected_handle, atol=1e-4)
        # the joint axis passes through the hinge: points on it do not move
        if model.joint_type == "revolute":
            assert np.allclose(model.movable_transform(q)[:3, :3] @ spec.joint.origin
                               + model.movable_transform(q)[:3, 3],
                               model.origin, atol=1e-5)
        lo, hi = bounds(model.movable_geometry)
        assert np.all(hi > lo)


def test_object_placement_follows_the_paper(oven):
    env, base = oven
    for seed in range(10):
        env.reset(seed=seed)
        centre = base.object_model.pose[:3, 3]
        assert abs(centre[0]) < 1e-6 and -0.3 <= centre[1] <= 0.3 and 0.75 <= centre[2] <= 0.95
        x, y, yaw = base.agent.robot.get_qpos()[0, :3].numpy()
        assert 1.75 <= np.hypot(x, y) <= 3.0
        assert abs(np.degrees(np.arctan2(y, x))) <= 20.0 + 1e-4
        facing = np.array([np.cos(yaw), np.sin(yaw)])
        assert facing @ (-np.array([x, y]) / np.hypot(x, y)) == pytest.approx(1.0, abs=1e-5)


def test_floor_standing_objects_stand_on_the_floor():
    env, base = make("AgentAware/OpenWashingMachine-v0")
    env.reset(seed=0)
    lo, _ = bounds(base.object_model.base_geometry)
    assert lo[2] == pytest.approx(0.0, abs=1e-4)


def test_info_keys(oven):
    env, base = oven
    *_, info = env.step(zero_action(base))
    for key in ("success", "object_qpos", "target_qpos", "progress", "moved_toward_target", "physics_ok"):
        assert key in info and info[key].shape == (1,)
    assert bool(info["physics_ok"][0]) and not bool(info["success"][0])


def test_exploding_state_is_flagged_and_ends_the_episode(oven):
    env, base = oven
    qvel = np.zeros((1, 10), dtype=np.float32)
    qvel[0, 0] = 1e3  # a base flung at 1 km/s: PhysX clamps it at the next step, the flag sees it now
    base.agent.robot.set_qvel(qvel)
    assert not bool(base.get_info()["physics_ok"][0])
    base.agent.robot.set_qvel(np.full((1, 10), np.nan, dtype=np.float32))  # a solver blow-up
    _, _, terminated, _, info = env.step(zero_action(base))
    assert not bool(info["physics_ok"][0]) and bool(info["fail"][0]) and bool(terminated[0])


@pytest.mark.parametrize("category", CATEGORIES)
def test_opening_swings_the_part_out_toward_the_robot(category):
    for seed in range(20):
        spec = sample_object(category, np.random.default_rng(seed))
        _, body_hi = bounds(spec.base_parts)
        closed_lo, _ = bounds(spec.movable_parts)
        opened = [p.moved(spec.joint.motion(spec.joint.limits[1])) for p in spec.movable_parts]
        open_lo, open_hi = bounds(opened)
        # opened, the part reaches out in front of the body and no part of it went backwards
        assert open_hi[0] > body_hi[0] + 0.1
        assert open_lo[0] >= closed_lo[0] - 0.07


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_handle_leaves_room_to_hook_the_finger_behind_it(category):
    import torch

    from policies.geometry import PrimitiveSet, min_signed_distance

    for seed in range(30):
        spec = sample_object(category, np.random.default_rng(seed))
        parts = spec.movable_parts + spec.handle_parts
        sets = [PrimitiveSet.from_primitives(parts, kind, torch.float64) for kind in ("box", "cylinder")]
        hook = torch.tensor(spec.hook_point)
        assert float(min_signed_distance(sets, hook)) >= 0.009, (spec.params, float(min_signed_distance(sets, hook)))
        # the way in is free for the finger's length, and pulling outward (+x) meets the handle within 6 cm
        entry = torch.tensor(spec.hook_direction)
        approach = torch.stack([hook - entry * d for d in np.linspace(0.0, 0.07, 15)])
        assert float(min_signed_distance(sets, approach).min()) >= 0.008, spec.params
        pull = torch.stack([hook + torch.tensor([d, 0.0, 0.0], dtype=torch.float64) for d in np.linspace(0, 0.06, 25)])
        assert float(min_signed_distance(sets, pull).min()) < 0.0, spec.params
