"""Physical sanity of robots, low-level control and object joints (CPU backend, no render device)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import make, run_substeps_with, zero_action

from agent_aware_envs.objects.calibration import measure_joint_response
from agent_aware_envs.objects.physics import HOLD_BAND, JOINT_PHYSICS_PRESETS, dragged_anchor, dragged_anchor32, preset
from agent_aware_envs.objects.procedural import CATEGORIES
from agent_aware_envs.robots import ROBOT_UIDS
from agent_aware_envs.tasks.registration import env_id

DOCS = Path(__file__).parents[1] / "docs"
TABLE_DRAWER_SEED = 3  # seed whose table variant is a drawer (prismatic); seed 0 gives a door


def _finger_tip(base) -> np.ndarray:
    return base.agent.ee_link.pose.p[0].numpy().copy()


@pytest.mark.parametrize("robot", ROBOT_UIDS)
def test_zero_command_holds_robot(robot):
    env, base = make(robot_uids=robot)
    env.reset(seed=1)
    tip0, q0 = _finger_tip(base), base.agent.robot.get_qpos()[0].numpy().copy()
    for _ in range(5 * base.control_freq):
        env.step(zero_action(base))
    drift = np.linalg.norm(_finger_tip(base) - tip0)
    assert drift < 0.01, f"finger tip drifted {drift * 1000:.1f} mm in 5 s"
    assert np.abs(base.agent.robot.get_qpos()[0].numpy()[:2] - q0[:2]).max() < 0.01


def _base_frame_velocity(qpos, qvel):
    yaw = qpos[2]
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * qvel[0] + s * qvel[1], -s * qvel[0] + c * qvel[1], qvel[2]])


@pytest.mark.parametrize("robot", ROBOT_UIDS)
def test_constant_velocity_reference_is_tracked(robot):
    env, base = make(robot_uids=robot)
    env.reset(seed=2)
    if robot == "mobile_panda_finger":
        reference = np.array([0.25, -0.15, 0.4, 0.3, -0.3, 0.3, 0.4, -0.5, 0.5, 0.6], dtype=np.float32)
    else:
        reference = np.array([-0.2, 0.15, 0.1, 0.5, -0.4, 0.6], dtype=np.float32)
    for _ in range(base.control_freq // 2):  # 0.5 s
        env.step(reference)
    qpos = base.agent.robot.get_qpos()[0].numpy()
    qvel = base.agent.robot.get_qvel()[0].numpy()
    measured = qvel.copy()
    if robot == "mobile_panda_finger":
        measured[:3] = _base_frame_velocity(qpos, qvel)
    error = np.abs(measured - reference) / np.abs(reference)
    assert error.max() <= 0.10, f"relative tracking errors {np.round(error, 3)}"


DEFAULT_CATEGORIES = ("oven", "table")
"""The categories the default run checks (a door and, with the table, a drawer); every one under ``-m slow``."""


def _categories() -> list:
    return [c if c in DEFAULT_CATEGORIES else pytest.param(c, marks=pytest.mark.slow) for c in CATEGORIES]


@pytest.mark.parametrize("category", _categories())
def test_untouched_object_stays_put(category):
    # an intermediate start (vatmart) and a start at the open limit (closing, full protocol)
    cases = [(env_id("open", category), "vatmart"), (env_id("close", category), "full")]
    seeds = (0, TABLE_DRAWER_SEED) if category == "table" else (0, 1)
    for (name, protocol), seed in ((case, seed) for case in cases for seed in seeds):
        env, base = make(name, protocol=protocol)
        env.reset(seed=seed)
        start = float(base.object.get_qpos()[0, 0])
        for _ in range(10 * base.control_freq):
            *_, info = env.step(zero_action(base))
        moved = abs(float(info["object_qpos"][0]) - start)
        limit = (math.radians(0.5) if base.object_spec.joint.type == "revolute"
                 else 0.5 / 90 * base.object_spec.joint.range)
        assert moved < limit, f"{name} {protocol} seed {seed}: moved {moved:.5f} in 10 s"
        env.close()


def _push_at_handle(base, magnitude: float, direction: float):
    """Hook applying ``magnitude`` N at the handle, along the handle's motion when opening (x direction)."""
    link = base.object.links_map["movable"]._objs[0]

    def hook():
        model = base.object_model
        point = model.handle_point
        if model.joint_type == "prismatic":
            tangent = model.axis
        else:
            tangent = np.cross(model.axis, point - model.origin)
            tangent /= np.linalg.norm(tangent)
        link.add_force_at_point(direction * magnitude * tangent, point)

    return hook


@pytest.mark.parametrize("category", _categories())
@pytest.mark.parametrize("task", ["open", "close"])
@pytest.mark.parametrize("joint_physics, push", [("calibrated", 20.0), ("paper", 250.0)])
def test_pushed_part_travels_its_full_range(category, task, joint_physics, push):
    """A push at the handle, well above the friction, carries the part from end to end (its weight on under paper)."""
    env, base = make(env_id(task, category), protocol="full", joint_physics=joint_physics)
    for seed in (0, TABLE_DRAWER_SEED) if category == "table" else (0,):
        env.reset(seed=seed)
        lo, hi = base.object_spec.joint.limits
        direction = 1.0 if task == "open" else -1.0
        max_speed = 0.0
        for _ in range(6):  # 6 x 0.5 s
            run_substeps_with(base, _push_at_handle(base, push, direction), base.control_freq // 2)
            info = base.get_info()
            assert bool(info["physics_ok"][0])
            max_speed = max(max_speed, abs(float(base.object.get_qvel()[0, 0])))
        final = float(info["object_qpos"][0])
        end = hi if task == "open" else lo
        assert abs(final - end) < 0.02 * (hi - lo), f"{category} seed {seed}: ended at {final:.3f}, limit {end:.3f}"
        assert bool(info["success"][0])
        assert max_speed < 20.0


@pytest.mark.parametrize(
    "joint, seed, applied, seconds",
    [("revolute", 0, 3.0, 0.6), ("revolute", 0, 5.0, 0.5), ("prismatic", TABLE_DRAWER_SEED, 4.5, 2.0)],
)
def test_joint_friction_and_damping_calibration(joint, seed, applied, seconds):
    """Under a constant push the part settles where push = friction + damping * speed.

    PhysX's force-limited drive resists somewhat more than its nominal limit (measured
    5-25%, the calibration table in docs/objects-and-assets.md), hence the band on the friction.
    """
    env, base = make("AgentAware/OpenTable-v0")
    env.reset(seed=seed)
    assert base.object_spec.joint.type == joint
    physics = preset("calibrated").for_joint(joint)
    speed = measure_joint_response("AgentAware/OpenTable-v0", seed, applied, seconds, "calibrated").speed
    resisting = applied - physics.damping * speed
    assert physics.friction <= resisting <= 1.3 * physics.friction, (speed, resisting)


@pytest.mark.parametrize("joint, seed", [("revolute", 0), ("prismatic", TABLE_DRAWER_SEED)])
@pytest.mark.parametrize("joint_physics", ["calibrated", "paper"])
def test_push_below_friction_leaves_the_part_where_it_is(joint, seed, joint_physics):
    physics = preset(joint_physics).for_joint(joint)
    response = measure_joint_response("AgentAware/OpenTable-v0", seed, 0.9 * physics.friction, 2.0, joint_physics)
    assert abs(response.travel) < HOLD_BAND[joint]


@pytest.mark.parametrize("env_id, seed", [("AgentAware/OpenOven-v0", 1_100_000),
                                          ("AgentAware/OpenDishwasher-v0", 1_100_001)])
def test_a_door_under_its_weight_stands_still_for_a_minute_when_its_friction_holds_it(env_id, seed):
    """The paper's friction holds a bottom-hinged door left half open; without friction it falls open."""
    half_open = math.radians(45)
    held = measure_joint_response(env_id, seed, 0.0, 60.0, "paper-weighted", start=half_open)
    assert abs(held.travel) < HOLD_BAND["revolute"]
    fallen = measure_joint_response(env_id, seed, 0.0, 5.0, "damping-weighted", start=half_open)
    assert fallen.travel > math.radians(40)
    balanced = measure_joint_response(env_id, seed, 0.0, 5.0, "damping-balanced", start=half_open)
    assert abs(balanced.travel) < 1e-4


def test_every_joint_physics_preset_is_in_the_documented_table():
    table = (DOCS / "objects-and-assets.md").read_text()
    missing = [name for name in JOINT_PHYSICS_PRESETS if f"`{name}`" not in table]
    assert not missing, f"docs/objects-and-assets.md does not list {missing}"


def _place_floating_finger(base, tip: np.ndarray, yaw: float, pitch: float):
    """Put the floating finger's tip at ``tip``, pointing along yaw/pitch (pitch -90 deg points up)."""
    along = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), -math.sin(pitch)])
    root = tip - along * (0.01 + 0.07)
    base.agent.robot.set_qpos(np.array([[*root, yaw, pitch, 0.0]], dtype=np.float32))
    base.agent.controller.reset()
    assert np.allclose(base.agent.ee_link.pose.p[0].numpy(), tip, atol=1e-4)


def test_finger_pushes_a_drawer_shut():
    env, base = make("AgentAware/CloseTable-v0", robot_uids="floating_finger", protocol="full")
    env.reset(seed=TABLE_DRAWER_SEED)
    model = base.object_model
    assert model.joint_type == "prismatic" and model.qpos == pytest.approx(model.limits[1])
    _place_floating_finger(base, model.handle_point + np.array([0.05, 0.0, 0.0]), math.pi, 0.0)
    push = np.array([-0.2, 0, 0, 0, 0, 0], dtype=np.float32)
    for _ in range(150):
        *_, info = env.step(push)
        if bool(info["success"][0]):
            break
    assert bool(info["success"][0]) and bool(info["physics_ok"][0])


def test_finger_lifts_an_open_oven_door():
    env, base = make("AgentAware/CloseOven-v0", robot_uids="floating_finger", protocol="full",
                     joint_physics="calibrated")
    env.reset(seed=0)
    model = base.object_model
    door = model.movable_geometry[0]
    rotation, centre = door.pose[:3, :3], door.pose[:3, 3]
    # the open door lies flat; its outer face looks down: push up under its outer half
    underside = centre + rotation @ np.array([door.half_size[0], 0.0, 0.6 * door.half_size[2]])
    _place_floating_finger(base, underside - np.array([0.0, 0.0, 0.03]), 0.0, -math.pi / 2)
    lift = np.array([0, 0, 0.25, 0, 0, 0], dtype=np.float32)
    for _ in range(100):
        *_, info = env.step(lift)
    assert model.qpos - float(info["object_qpos"][0]) > math.radians(30)
    assert bool(info["moved_toward_target"][0]) and bool(info["physics_ok"][0])


def test_noisy_full_range_commands_never_destabilize_the_robot():
    """Commands that jump across their whole range every step (as sampling controllers send) stay stable."""
    env, base = make()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    low, high = base.single_action_space.low, base.single_action_space.high
    fastest = 0.0
    for _ in range(5 * base.control_freq):
        *_, info = env.step(rng.uniform(low, high).astype(np.float32))
        assert bool(info["physics_ok"][0])
        fastest = max(fastest, float(base.agent.robot.get_qvel().abs().max()))
    assert fastest < 5.0, fastest


def test_the_scalar_anchor_drag_gives_the_array_one_to_the_bit():
    """The one-CPU-env sub-step's float32 scalar form against the array form, on random and edge values."""
    rng = np.random.default_rng(0)
    special = np.array([0.0, -0.0, 1e-3, -1e-3, 1e-30, np.nan, np.inf, -np.inf, 1.5707964], dtype=np.float32)
    anchors = np.concatenate([rng.uniform(-2, 2, 3000), rng.choice(special, 500)]).astype(np.float32)
    qs = np.concatenate([anchors[:3000] + rng.normal(0, 2e-3, 3000), rng.choice(special, 500)]).astype(np.float32)
    band = np.float32(HOLD_BAND["revolute"])
    with np.errstate(invalid="ignore"):  # infinity minus infinity, on purpose
        expected = dragged_anchor(anchors, qs, band)
        got = np.array([dragged_anchor32(a, q, band) for a, q in zip(anchors, qs, strict=True)], dtype=np.float32)
    assert got.view(np.uint32).tolist() == expected.view(np.uint32).tolist()
