"""Objects from model directories (PartNet-Mobility layout) and from a user's own URDF."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import make, needs_render_device, run_substeps_with, zero_action
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from test_physics import _push_at_handle

from agent_aware_envs import CATEGORIES
from agent_aware_envs.objects.geometry import bounds
from agent_aware_envs.objects.partnet import AssetError, export_object, list_models, load_object
from agent_aware_envs.objects.procedural import sample_object
from agent_aware_envs.tasks.registration import env_id
from agent_aware_envs.wrappers import make_numpy_env


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Two procedural objects per category, exported: {category: [(spec, directory)]}."""
    root = tmp_path_factory.mktemp("assets")
    return {c: [(spec, export_object(spec, root, f"{c}_{seed}"))
                for seed in (0, 1) for spec in [sample_object(c, np.random.default_rng(seed))]] for c in CATEGORIES}


def test_exported_objects_load_back_as_they_were(exported):
    for category, models in exported.items():
        for spec, directory in models:
            back = load_object(directory)
            assert back.category == category and back.joint.type == spec.joint.type
            assert np.allclose(back.joint.limits, spec.joint.limits) and np.allclose(back.joint.axis, spec.joint.axis)
            assert np.allclose(back.joint.origin, spec.joint.origin, atol=1e-6)
            for ours, theirs in ((back.base_parts, spec.base_parts), (back.movable_parts, spec.movable_parts),
                                 (back.handle_parts, spec.handle_parts)):
                assert sorted(type(p).__name__ for p in ours) == sorted(type(p).__name__ for p in theirs)
            # boxes come back exactly, cylinders (32-sided meshes) to a fraction of a millimetre
            everything = lambda s: s.base_parts + s.movable_parts + s.handle_parts  # noqa: E731
            assert np.allclose(np.array(bounds(everything(back))), np.array(bounds(everything(spec))), atol=5e-4)
            assert np.allclose(back.handle_point, spec.handle_point) and back.physics == spec.physics


@pytest.mark.parametrize("category",
                         [c if c == "oven" else pytest.param(c, marks=pytest.mark.slow) for c in CATEGORIES])
def test_exported_objects_pass_check_env_in_every_task(exported, category):
    for task in ("open", "close"):
        env = make_numpy_env(env_id(task, category), asset_path=str(exported[category][0][1]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gym_check_env(env, skip_render_check=True)
            sb3_check_env(env, warn=False)
        base = env.unwrapped
        assert base.object_spec.params["source"] == str(exported[category][0][1])
        # the simulator collides with the model's own meshes (one convex shape per piece), as many as it has
        shapes = [s for link in base.object.links for s in link._objs[0].get_collision_shapes()]
        assert {type(s).__name__ for s in shapes} == {"PhysxCollisionShapeConvexMesh"}
        spec = base.object_spec
        assert len(shapes) == len(spec.base_parts) + len(spec.movable_parts) + len(spec.handle_parts)
        env.close()


def test_models_are_found_by_id_under_the_asset_dir(exported, monkeypatch):
    monkeypatch.setenv("AAE_ASSET_DIR", str(exported["oven"][0][1].parent))
    found = {asset_id: category for asset_id, category, _ in list_models()}
    assert found["oven_0"] == "oven" and found["washing_machine_1"] == "washing_machine"
    env, base = make("AgentAware/OpenOven-v0", asset_source="partnet", asset_ids=["oven_0", "oven_1"])
    sizes = set()
    for seed in range(6):
        env.reset(seed=seed)
        sizes.add(tuple(np.round(base.object_spec.size, 4)))
    assert len(sizes) == 2  # both models drawn


# a cabinet with a bottom-hinged door, written by hand: meshes, link names and frames of its own
def _box_obj(centre, half) -> str:
    corners = [[centre[i] + s[i] * half[i] for i in range(3)]
               for s in [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1),
                         (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]]
    faces = [(1, 3, 2), (1, 4, 3), (5, 6, 7), (5, 7, 8), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 4, 8),
             (3, 8, 7), (4, 1, 5), (4, 5, 8)]
    return "".join(f"v {x} {y} {z}\n" for x, y, z in corners) + "".join(f"f {a} {b} {c}\n" for a, b, c in faces)


HAND_URDF = """<?xml version="1.0"?>
<robot name="hand_made_cabinet">
  <link name="cabinet">
    <collision><geometry><mesh filename="meshes/shell_back.obj"/></geometry></collision>
    <collision><geometry><mesh filename="meshes/shell_top.obj"/></geometry></collision>
    <collision><geometry><mesh filename="meshes/shell_bottom.obj"/></geometry></collision>
    <collision><geometry><mesh filename="meshes/shell_left.obj"/></geometry></collision>
    <collision><geometry><mesh filename="meshes/shell_right.obj"/></geometry></collision>
  </link>
  <link name="front_door">
    <collision><origin xyz="0.015 0 0.2"/><geometry><mesh filename="meshes/door.obj"/></geometry></collision>
    <collision><origin xyz="0.07 0 0.33"/><geometry><mesh filename="meshes/bar.obj" scale="1 1 1"/>\
</geometry></collision>
  </link>
  <joint name="door_hinge" type="revolute">
    <origin xyz="0.25 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="cabinet"/>
    <child link="front_door"/>
    <limit lower="0" upper="1.5707963" effort="10" velocity="1"/>
  </joint>
</robot>
"""


@pytest.fixture
def hand_made(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    shell = {"back": ((-0.24, 0, 0), (0.01, 0.25, 0.2)), "top": ((0, 0, 0.19), (0.25, 0.25, 0.01)),
             "bottom": ((0, 0, -0.19), (0.25, 0.25, 0.01)), "left": ((0, 0.24, 0), (0.25, 0.01, 0.2)),
             "right": ((0, -0.24, 0), (0.25, 0.01, 0.2))}
    for name, (centre, half) in shell.items():
        (meshes / f"shell_{name}.obj").write_text(_box_obj(centre, half))
    (meshes / "door.obj").write_text(_box_obj((0, 0, 0), (0.015, 0.248, 0.2)))
    (meshes / "bar.obj").write_text(_box_obj((0, 0, 0), (0.01, 0.18, 0.01)))
    (tmp_path / "cabinet.urdf").write_text(HAND_URDF)
    return tmp_path / "cabinet.urdf"


def test_a_hand_made_urdf_behaves_like_an_object(hand_made):
    spec = load_object(hand_made, "oven")
    assert spec.joint.type == "revolute" and np.allclose(spec.joint.axis, [0, 1, 0]) and len(spec.base_parts) == 5
    # the door stays put untouched, from closed and from open ...
    for name, protocol in (("AgentAware/OpenOven-v0", "vatmart"), ("AgentAware/CloseOven-v0", "full")):
        env, base = make(name, protocol=protocol, asset_path=str(hand_made))
        env.reset(seed=0)
        start = float(base.object.get_qpos()[0, 0])
        for _ in range(10 * base.control_freq):
            *_, info = env.step(zero_action(base))
        assert abs(float(info["object_qpos"][0]) - start) < math.radians(0.5) and bool(info["physics_ok"][0])
    # ... and a push at the handle carries a light joint over its whole range, stably
    env, base = make("AgentAware/OpenOven-v0", protocol="full", asset_path=str(hand_made), joint_physics="calibrated")
    env.reset(seed=0)
    for _ in range(6):
        run_substeps_with(base, _push_at_handle(base, 20.0, 1.0), base.control_freq // 2)
        assert bool(base.get_info()["physics_ok"][0])
    assert float(base.object.get_qpos()[0, 0]) > spec.joint.limits[1] - 0.02 * spec.joint.range
    assert bool(base.get_info()["success"][0])


# ---------------------------------------------------------------------------- errors, one per class


def test_missing_directory_names_it(tmp_path):
    with pytest.raises(AssetError, match=f"{tmp_path / 'nowhere'}: no such model directory"):
        load_object(tmp_path / "nowhere")


def test_missing_and_malformed_urdf_name_the_file(exported, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(AssetError, match=f"{empty}: no mobility_cvx.urdf or mobility.urdf"):
        load_object(empty)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'></robot>")
    with pytest.raises(AssetError, match=f"{bad}: malformed URDF"):
        load_object(bad, "oven")


def test_missing_mesh_names_the_file(hand_made):
    (hand_made.parent / "meshes" / "door.obj").unlink()
    with pytest.raises(AssetError, match=r"link 'front_door' needs mesh .*door\.obj, which does not exist"):
        load_object(hand_made, "oven")


def test_no_movable_joint_names_the_urdf(hand_made):
    hand_made.write_text(HAND_URDF.replace('type="revolute"', 'type="fixed"'))
    with pytest.raises(AssetError, match=f"{hand_made}: no movable"):
        load_object(hand_made, "oven")


def test_unknown_category_names_it(exported, hand_made):
    directory = exported["safe"][0][1]
    meta = directory / "meta.json"
    text = meta.read_text()
    try:
        meta.write_text(text.replace('"Safe"', '"Refrigerator"'))
        with pytest.raises(AssetError, match=f"{meta}: unknown category 'Refrigerator'"):
            load_object(directory)
    finally:
        meta.write_text(text)
    with pytest.raises(AssetError, match="unknown category 'fridge'"):
        load_object(hand_made, "fridge")


def test_unknown_asset_id_names_it_and_where_it_looked(monkeypatch, tmp_path):
    monkeypatch.setenv("AAE_ASSET_DIR", str(tmp_path))
    with pytest.raises(AssetError, match=f"asset id '12345' not found; looked in .*{tmp_path / '12345'}"):
        make("AgentAware/OpenOven-v0", asset_source="partnet", asset_ids=["12345"])


def test_a_model_of_another_category_is_refused_before_anything_is_built(exported):
    with pytest.raises(AssetError, match="a safe model; this task needs a oven"):
        make("AgentAware/OpenOven-v0", asset_path=str(exported["safe"][0][1]))
    with pytest.raises(ValueError, match="unknown asset_source 'shapenet'"):
        make("AgentAware/OpenOven-v0", asset_source="shapenet")


# a model in PartNet-Mobility's own conventions: y-up meshes under an empty "base" turned z-up by a fixed joint,
# named visuals, a knob besides the door, labels in semantics.txt, unit-sphere scale, no aae.json
PARTNET_URDF = """<?xml version="1.0"?>
<robot name="partnet_fake">
  <link name="base"/>
  <link name="link_2">
    {body}
  </link>
  <joint name="joint_2" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/>
    <child link="link_2"/><parent link="base"/>
  </joint>
  <link name="link_0">
    <visual name="door-3"><origin xyz="0 0.6 0.8"/><geometry><mesh filename="textured_objs/original-3.obj"/>\
</geometry></visual>
    <visual name="handle-5"><origin xyz="0 0.6 0.8"/><geometry><mesh filename="textured_objs/original-5.obj"/>\
</geometry></visual>
    <collision><origin xyz="0 0.6 0.8"/><geometry><mesh filename="textured_objs/original-3.obj"/></geometry></collision>
    <collision><origin xyz="0 0.6 0.8"/><geometry><mesh filename="textured_objs/original-5.obj"/></geometry></collision>
  </link>
  <joint name="joint_0" type="revolute">
    <origin xyz="0 -0.6 -0.8"/><axis xyz="-1 0 0"/>
    <child link="link_0"/><parent link="link_2"/>
    <limit lower="0" upper="1.5707963"/>
  </joint>
  <link name="link_1">
    <visual name="knob-7"><geometry><mesh filename="textured_objs/original-7.obj"/></geometry></visual>
    <collision><geometry><mesh filename="textured_objs/original-7.obj"/></geometry></collision>
  </link>
  <joint name="joint_1" type="continuous">
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <child link="link_1"/><parent link="link_2"/>
  </joint>
</robot>
"""


def test_a_partnet_style_model_loads_with_the_papers_scale(tmp_path):
    model = tmp_path / "7221"
    (model / "textured_objs").mkdir(parents=True)
    # mesh frame: y up, the front (door, knob) toward -z; a unit-ish body 1.6 x 1.2 x 1.6
    body = {"0": ((0, 0, 0.7), (0.8, 0.6, 0.1)), "1": ((0, 0.5, 0), (0.8, 0.1, 0.8)),
            "2": ((0, -0.5, 0), (0.8, 0.1, 0.8)), "4": ((0.7, 0, 0), (0.1, 0.6, 0.8)),
            "6": ((-0.7, 0, 0), (0.1, 0.6, 0.8))}
    visuals = []
    for key, (centre, half) in body.items():
        (model / "textured_objs" / f"original-{key}.obj").write_text(_box_obj(centre, half))
        visuals.append(f'<visual name="body-{key}"><geometry><mesh filename="textured_objs/original-{key}.obj"/>'
                       '</geometry></visual>'
                       f'<collision><geometry><mesh filename="textured_objs/original-{key}.obj"/>'
                       '</geometry></collision>')
    (model / "textured_objs" / "original-3.obj").write_text(_box_obj((0, 0, -0.84), (0.79, 0.6, 0.04)))
    (model / "textured_objs" / "original-5.obj").write_text(_box_obj((0, 0.45, -0.95), (0.5, 0.03, 0.03)))
    (model / "textured_objs" / "original-7.obj").write_text(_box_obj((0.6, 0.55, -0.84), (0.05, 0.05, 0.05)))
    (model / "mobility.urdf").write_text(PARTNET_URDF.format(body="\n    ".join(visuals)))
    (model / "semantics.txt").write_text("link_0 hinge door\nlink_1 hinge knob\nlink_2 heavy oven_body\n")
    (model / "meta.json").write_text('{"model_cat": "Oven", "model_id": "fake", "anno_id": "7221"}')
    spec = load_object(model)
    # the door (not the knob) moves, about the world y axis at the bottom front edge, front toward +x
    assert spec.joint.type == "revolute" and np.allclose(np.abs(spec.joint.axis), [0, 1, 0], atol=1e-6)
    low, high = bounds(spec.base_parts + spec.movable_parts + spec.handle_parts)
    assert 0.6 * high[0] < spec.joint.origin[0] < high[0] and spec.joint.origin[2] == pytest.approx(low[2], abs=1e-6)
    assert len(spec.handle_parts) == 1 and len(spec.base_parts) == 6  # the frozen knob joins the base
    # scaled to a 0.5 m bounding sphere (the paper's ovens: 45-55% of the unit sphere)
    corners = np.concatenate([p.corners() for p in spec.base_parts + spec.movable_parts + spec.handle_parts])
    assert np.linalg.norm(corners - (low + high) / 2, axis=1).max() == pytest.approx(0.5, abs=0.01)
    assert spec.handle_point[0] == pytest.approx(high[0], abs=1e-6)
    env, base = make("AgentAware/OpenOven-v0", asset_path=str(model))
    # each episode scales it once more, by 0.9-1.1 (the paper's 45-55% of the unit sphere), uniformly
    factors = set()
    for seed in range(4):
        env.reset(seed=seed)
        factor = base.object_spec.size / spec.size
        assert np.allclose(factor, factor[0]) and 0.9 <= factor[0] <= 1.1
        assert base.object_spec.joint.limits == spec.joint.limits
        factors.add(round(float(factor[0]), 6))
    assert len(factors) == 4


def test_split_names_draw_every_model_found_of_the_category(exported, monkeypatch):
    monkeypatch.setenv("AAE_ASSET_DIR", str(exported["oven"][0][1].parent))
    _, base = make("AgentAware/OpenDishwasher-v0", asset_source="partnet", asset_ids="train")
    assert sorted(base._models) == sorted(str(d) for _, d in exported["dishwasher"])
    _, base = make("AgentAware/CloseSafe-v0", asset_source="partnet", asset_ids="all")
    assert len(base._models) == 2
    with pytest.raises(AssetError, match="safe is in the paper's 'test' split, not 'train'"):
        make("AgentAware/OpenSafe-v0", asset_source="partnet", asset_ids="train")


def test_the_where2act_test_split_takes_the_ids_found(tmp_path, monkeypatch):
    from agent_aware_envs.objects.partnet import WHERE2ACT_TEST_IDS

    assert {k: len(v) for k, v in WHERE2ACT_TEST_IDS.items()} == {"safe": 29, "table": 95, "washing_machine": 16}
    monkeypatch.setenv("AAE_ASSET_DIR", str(tmp_path))
    with pytest.raises(AssetError, match="none of Where2Act's 29 safe test ids found"):
        make("AgentAware/OpenSafe-v0", asset_source="partnet", asset_ids="where2act_test")
    export_object(sample_object("safe", np.random.default_rng(0)), tmp_path, "101363")  # one of them, as a stand-in
    _, base = make("AgentAware/OpenSafe-v0", asset_source="partnet", asset_ids="where2act_test")
    assert base._models == [str(tmp_path / "101363")]
    with pytest.raises(AssetError, match="no oven models"):
        make("AgentAware/OpenOven-v0", asset_source="partnet", asset_ids="where2act_test")


@needs_render_device
def test_a_models_own_visual_meshes_and_materials_are_what_sapien_draws(hand_made):
    meshes = hand_made.parent / "meshes"
    (meshes / "red.mtl").write_text("newmtl red\nKd 1.0 0.0 0.0\n")
    (meshes / "door_visual.obj").write_text("mtllib red.mtl\nusemtl red\n" + _box_obj((0, 0, 0), (0.015, 0.248, 0.2)))
    visual = ('<visual><origin xyz="0.015 0 0.2"/><geometry><mesh filename="meshes/door_visual.obj"/>'
              '</geometry></visual>')
    hand_made.write_text(HAND_URDF.replace('<link name="front_door">', f'<link name="front_door">\n    {visual}'))
    spec = load_object(hand_made, "oven")
    assert [(Path(m.path).name, m.part) for m in spec.visual_meshes] == [("door_visual.obj", "movable")]
    images = {}
    for backend in ("auto", "none"):
        env, base = make("AgentAware/CloseOven-v0", asset_path=str(hand_made), render_mode="rgb_array",
                         render_backend=backend)
        env.reset(seed=0)
        images[backend] = env.render()[0].numpy().astype(int)
        env.close()
    red = lambda image: ((image[..., 0] > 100) & (image[..., 0] > 3 * image[..., 1])  # noqa: E731
                         & (image[..., 0] > 3 * image[..., 2]))
    assert red(images["auto"]).sum() > 500 and red(images["none"]).sum() == 0
