"""Models in the forms third-party models come in (tests/asset_models.py): loaded, still, pushed, opened, closed."""

from __future__ import annotations

import itertools
import math
import re
import warnings

import numpy as np
import pytest
import trimesh
from asset_models import CATEGORY, HANDLE_ROOM, MODELS, cell_mesh, write_models
from conftest import make, run_substeps_with
from gymnasium.utils.env_checker import check_env as gym_check_env
from test_physics import _push_at_handle

import baselines
from agent_aware_envs.objects.convex import THIN_PANEL, convex_pieces
from agent_aware_envs.objects.geometry import Box
from agent_aware_envs.objects.partnet import AssetError, load_object
from agent_aware_envs.tasks.registration import env_id
from agent_aware_envs.wrappers import make_numpy_env
from policies.episode import run_episode
from policies.policy import MPPIPolicy

UNDERSTOOD = {  # what the loader must make of each model
    "primitive_oven": dict(front="+x", handle="by name", convex_decomposed=0, convex_flat=0, frozen=[],
                           physics="calibrated defaults", joint="hinge"),
    "cavity_oven": dict(front="-y", handle="standing off the face", convex_decomposed=1, convex_flat=1, frozen=[],
                        physics="URDF <dynamics>", joint="door_hinge"),
    "basket_dishwasher": dict(front="-y", handle="by name", convex_decomposed=0, convex_flat=0,
                              frozen=["basket_0_slide", "basket_1_slide"], physics="calibrated defaults",
                              joint="door_hinge"),
    **{name: dict(front="+x", handle=handle, convex_decomposed=1, convex_flat=0, frozen=[],
                  physics="calibrated defaults", joint="hinge") for name, handle in (
        ("bar_oven_40", "by name"), ("bar_oven_50", "by name"), ("bar_oven_70", "standing off the face"),
        ("handle_link_oven", "standing off the face (the moving part is named as its own handle)"))},
}


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return write_models(tmp_path_factory.mktemp("models"))


def _inside(primitive, point) -> bool:
    local = np.linalg.inv(primitive.pose) @ np.append(point, 1.0)
    return isinstance(primitive, Box) and bool(np.all(np.abs(local[:3]) <= np.asarray(primitive.half_size)))


@pytest.mark.parametrize("name", MODELS)
def test_each_model_loads_from_its_directory_and_as_a_bare_urdf(models, name):
    for source in (models[name], models[name] / "mobility.urdf"):
        spec = load_object(source, CATEGORY[name])
        asset = spec.params["asset"]
        assert {key: asset[key] for key in UNDERSTOOD[name]} == UNDERSTOOD[name], source
        assert spec.joint.type == "revolute" and spec.joint.limits == pytest.approx((0.0, math.pi / 2))
        # turned to face the robot: the door opens toward +x, as the procedural objects' do
        centre = np.mean([p.pose[:3, 3] for p in spec.movable_parts], axis=0)
        assert np.cross(spec.joint.axis, centre - spec.joint.origin)[0] > 0
        # the hook point is free space between the door's face and the handle's bar, entered across the bar, and
        # the room there is the room the model was built with
        assert asset["handle_gap"] / spec.params["scale"] == pytest.approx(HANDLE_ROOM[name], abs=0.005)
        assert not any(_inside(p, spec.hook_point) for p in spec.movable_parts + spec.handle_parts + spec.base_parts)
        assert spec.hook_point[0] > max(p.corners()[:, 0].max() for p in spec.movable_parts)
    physics = load_object(models["cavity_oven"], "oven").physics
    assert (physics.friction, physics.damping) == (0.8, 1.5)


def test_the_controller_sees_the_cavity_and_a_flat_panel_blocks(models):
    spec = load_object(models["cavity_oven"] / "mobility.urdf", "oven")
    low = np.min([p.corners().min(0) for p in spec.base_parts], axis=0)
    high = np.max([p.corners().max(0) for p in spec.base_parts], axis=0)
    # the middle of the body, 10 cm in from its open front, is inside no fixed primitive: the finger can reach in
    inside = np.array([high[0] - 0.1, (low[1] + high[1]) / 2, (low[2] + high[2]) / 2])
    assert not any(_inside(p, inside) for p in spec.base_parts)
    # the walls are there: a point in the back wall is
    assert any(_inside(p, np.array([low[0] + 0.005, inside[1], inside[2]])) for p in spec.base_parts)
    # the control panel, a quad without thickness, is a 4 mm box on the top
    panel = [p for p in spec.base_parts if isinstance(p, Box) and min(p.half_size) == pytest.approx(THIN_PANEL / 2)]
    assert len(panel) == 1


def test_a_cavity_mesh_is_cut_once_and_read_back_from_the_cache(convex_cache):
    body = cell_mesh([0.0, 0.02, 0.5], [0.0, 0.02, 0.58, 0.6], [0.0, 0.02, 0.4, 0.42],
                     lambda i, j, k: not (i == 1 and j == 1 and k == 1))
    assert body.is_watertight and body.convex_hull.volume > 3 * body.volume
    cut = convex_pieces(body, threshold=0.1)
    assert cut.decomposed == 1 and len(cut.files) >= 5 and not cut.cached and cut.seconds > 0
    volume = sum(trimesh_hull(v).volume for v in cut.vertices)
    assert volume == pytest.approx(body.volume, rel=0.25)  # the cavity stays empty
    again = convex_pieces(body, threshold=0.1)
    assert again.cached and again.files == cut.files and again.seconds == cut.seconds
    assert all(np.array_equal(a, b) for a, b in zip(again.vertices, cut.vertices, strict=True))
    # an open triangle soup whose vertices all lie on its hull (an exported box missing a face) is its hull, uncut
    box = trimesh.creation.box(extents=(0.3, 0.2, 0.1))
    soup = convex_pieces(trimesh.Trimesh(box.vertices, box.faces[:-2], process=False))
    assert ((soup.decomposed, len(soup.files)) == (0, 1)
            and trimesh_hull(soup.vertices[0]).volume == pytest.approx(0.006))


def trimesh_hull(vertices):
    return trimesh.Trimesh(vertices).convex_hull


@pytest.mark.parametrize("name", MODELS)
def test_an_untouched_door_stands_still_and_a_20_n_push_at_its_handle_carries_it_to_its_limits(models, name):
    category = CATEGORY[name]
    for task, protocol in (("open", "vatmart"), ("close", "full")):  # from part open, then from open
        # a light joint, counterbalanced: the model's own 0.8 N m could not hold a weighted door left part open
        env, base = make(env_id(task, category), protocol=protocol, asset_path=str(models[name]),
                         joint_physics="calibrated")
        env.reset(seed=0)
        start = float(base.object.get_qpos()[0, 0])
        for _ in range(10 * base.control_freq):
            *_, info = env.step(np.zeros(base.single_action_space.shape, dtype=np.float32))
        assert abs(float(info["object_qpos"][0]) - start) < math.radians(0.5) and bool(info["physics_ok"][0])
        env.close()
    env, base = make(env_id("open", category), protocol="full", asset_path=str(models[name]),
                     joint_physics="calibrated")
    env.reset(seed=0)
    lo, hi = base.object_spec.joint.limits
    for direction, limit in ((1.0, hi), (-1.0, lo)):
        run_substeps_with(base, _push_at_handle(base, 20.0, direction), 4 * base.control_freq)
        assert abs(float(base.object.get_qpos()[0, 0]) - limit) < 0.02 * (hi - lo)
        assert bool(base.get_info()["physics_ok"][0])
    env.close()


def _oracle_successes(directory, category, task, seeds) -> int:
    env, _ = make(env_id(task, category), protocol="full", asset_path=str(directory))
    try:
        return sum(run_episode(env, MPPIPolicy(baselines.make_agent("oracle"), env, closed_loop=True, seed=seed),
                               seed, "oracle").success for seed in seeds)
    finally:
        env.close()


@pytest.mark.parametrize("name", MODELS)
def test_the_oracle_fully_opens_and_closes_each_door(models, name):
    for task in ("open", "close"):
        assert _oracle_successes(models[name], CATEGORY[name], task, [0]) == 1


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_the_oracle_fully_opens_and_closes_each_door_in_3_of_4_seeds(models, name):
    for task in ("open", "close"):
        assert _oracle_successes(models[name], CATEGORY[name], task, range(4)) >= 3


def test_agent_aware_proposes_a_pose_on_each_model_and_each_passes_check_env(models):
    from policies.poses import ProposalContext

    agent = baselines.make_agent("agent_aware")
    for name in MODELS:
        for task, obs_mode in itertools.product(("open", "close"), ("state", "pointcloud")):
            env = make_numpy_env(env_id(task, CATEGORY[name]), obs_mode=obs_mode, asset_path=str(models[name]))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gym_check_env(env, skip_render_check=True)
            env.close()
        env, base = make(env_id("close", CATEGORY[name]), asset_path=str(models[name]))
        obs, _ = env.reset(seed=0)
        cloud = base.sensor.observe(np.random.default_rng(0))
        context = ProposalContext(base.object_model, float(base.target_qpos[0]), base.task_direction,
                                  np.random.default_rng(0), observe_cloud=lambda cloud=cloud: cloud)
        (pose,) = agent.propose(obs, context)
        assert np.all(np.isfinite(pose.matrix))
        env.close()


def test_aae_assets_check_says_what_was_understood(models, capsys):
    from aae.cli import main

    main(["assets", "check", str(models["cavity_oven"]), "--seconds", "2"])
    out = capsys.readouterr().out
    assert "joint: door_hinge, revolute, 0.0deg to 90.0deg (the only candidate); frozen: none" in out
    assert "front: -y (the side the part opens toward)" in out and "handle: standing off the face" in out
    assert ("1 cut by CoACD (threshold 0.05, parts under 0.4 across at 0.02) in " in out
            and "1 flat made 4 mm boxes" in out)
    assert "joint physics (URDF <dynamics>): friction 0.8 N m, damping 1.5 N m s/rad" in out
    assert re.search(r"untouched for 2 s, it moved from closed \d+\.\d\d deg, from open \d+\.\d\d deg: stands still "
                     r"\(limit 0\.50 deg\)", out)
    main(["assets", "check", str(models["basket_dishwasher"] / "mobility.urdf"), "--category", "dishwasher",
          "--joint", "basket_0_slide", "--seconds", "1"])
    out = capsys.readouterr().out
    assert "joint: basket_0_slide, prismatic, 0.0cm to 35.0cm (named by asset_joint=); frozen: basket_1_slide, " \
           "door_hinge" in out


@pytest.mark.parametrize("name", [name for name in MODELS if name.startswith(("bar_oven", "handle_link"))])
def test_aae_assets_check_reports_the_room_the_handle_was_built_with(models, name, capsys):
    from aae.cli import main

    main(["assets", "check", str(models[name] / "mobility.urdf"), "--category", CATEGORY[name], "--seconds", "0.5"])
    bare = re.search(r"; (\d+\.\d) cm of room behind its bar, the hook point", capsys.readouterr().out)
    main(["assets", "check", str(models[name]), "--seconds", "0.5"])
    own = re.search(r" cm of room behind its bar \((\d+\.\d) cm at the model's own scale\)", capsys.readouterr().out)
    for found in (bare, own):
        assert float(found.group(1)) / 100 == pytest.approx(HANDLE_ROOM[name], abs=0.005)


def test_an_upward_opening_lid_needs_its_front_named(models, tmp_path):
    urdf = (models["primitive_oven"] / "mobility.urdf").read_text()
    # the hinge turned to lie along y at the top back edge: the door now lifts like a lid
    lid = urdf.replace('axis xyz="0 0 -1"', 'axis xyz="0 1 0"')
    (models["primitive_oven"] / "lid.urdf").write_text(lid)
    with pytest.raises(AssetError, match=r"cannot tell the front: joint 'hinge' moves its part toward .* "
                                         r"mostly (up|down); "
                                         r"name the side that faces the robot with asset_front="):
        load_object(models["primitive_oven"] / "lid.urdf", "oven")
    spec = load_object(models["primitive_oven"] / "lid.urdf", "oven", front="+x")
    assert spec.params["asset"]["front"] == "+x" and spec.params["asset"]["front_given"]


def test_unreadable_geometry_a_missing_door_and_a_tie_name_what_to_fix(models, tmp_path):
    source = (models["basket_dishwasher"] / "mobility.urdf").read_text()
    cases = {
        "capsule.urdf": (source.replace('<box size="0.4 0.02 0.02"', '<capsule radius="0.01" length="0.4"', 2),
                         "dishwasher",
                         r"link 'door' has a <capsule> collision; "
                         r"URDF geometry is a <box>, <cylinder>, <sphere> or <mesh>"),
        "flat_box.urdf": (source.replace('<box size="0.4 0.02 0.02"', '<box size="0.4 0.02"', 2), "dishwasher",
                          r"link 'door': <box size='0.4 0.02'> needs 3 positive numbers"),
        # the door welded shut: a dishwasher has no door left, and a table's two equal baskets tie
        "no_door.urdf": (source.replace('type="revolute"', 'type="fixed"'), "dishwasher",
                         r"a dishwasher moves a door \(a revolute joint\); movable joints: \[\('basket_0_slide', "
                         r"'prismatic'\), \('basket_1_slide', 'prismatic'\)\]; name another with asset_joint="),
        "tie.urdf": (source.replace('type="revolute"', 'type="fixed"'), "table",
                     r"joints \['basket_0_slide', 'basket_1_slide'\] move parts of the same size; choose one with "
                     r"asset_joint="),
    }
    for name, (text, category, message) in cases.items():
        (models["basket_dishwasher"] / name).write_text(text)
        with pytest.raises(AssetError, match=message):
            load_object(models["basket_dishwasher"] / name, category)
    spec = load_object(models["basket_dishwasher"] / "tie.urdf", "table", joint="basket_1_slide")
    assert spec.joint.type == "prismatic" and spec.params["asset"]["frozen"] == ["basket_0_slide"]
