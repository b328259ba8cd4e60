"""The loader's stages, each on its own.

Read, the link tree, the joint, the placement, the fitted parts, the joint spec.
"""

from __future__ import annotations

import ast
import inspect
import json
import math

import numpy as np
import pytest
from asset_models import write_models

from agent_aware_envs.objects import convex, handle, partnet
from agent_aware_envs.objects.partnet import (
    AssetError,
    UrdfJoint,
    _chosen_joint,
    _convex_parts,
    _fitted_parts,
    _joint_frame,
    _joint_spec,
    _link_tree,
    _placement,
    _read_urdf,
    _source,
)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return write_models(tmp_path_factory.mktemp("models"))


def _stages(directory, category=None, joint=None):
    model = _source(directory, category)
    links, _, joints = _read_urdf(model.urdf)
    tree = _link_tree(model.urdf, links, joints)
    pieces, _ = _convex_parts(links, tree, model.extra, convex.COACD_THRESHOLD)
    return model, links, joints, tree, pieces, _chosen_joint(model, links, joints, tree, pieces, joint)


def test_urdf_joints_are_read_as_typed_joints_that_round_trip_through_json(models):
    _, _, joints = _read_urdf(models["cavity_oven"] / "mobility.urdf")
    hinge = next(j for j in joints if j.name == "door_hinge")
    assert ((hinge.type, hinge.kind, hinge.movable, hinge.parent, hinge.child)
            == ("revolute", "revolute", True, "body", "door"))
    assert hinge.limits == pytest.approx((0.0, 1.5707963)) and hinge.dynamics == (1.5, 0.8)
    assert [j.movable for j in joints].count(True) == 1 and all(j.kind == "revolute" for j in joints)
    for j in joints:
        again = UrdfJoint.from_json(json.loads(json.dumps(j.to_json())))
        assert (again.name, again.type, again.limits, again.dynamics) == (j.name, j.type, j.limits, j.dynamics)
        assert np.array_equal(again.origin, j.origin) and np.array_equal(again.axis, j.axis)
    with pytest.raises(ValueError, match="a URDF joint of schema 2; this version reads 1"):
        UrdfJoint.from_json(dict(hinge.to_json(), schema=2))


def test_the_link_tree_poses_links_through_turned_fixed_joints_and_knows_what_moves(models):
    urdf = models["cavity_oven"] / "mobility.urdf"
    links, _, joints = _read_urdf(urdf)
    tree = _link_tree(urdf, links, joints)
    # world -> base -> mount (turned by pi about z, 0.1 m along x) -> body (by pi / 2 more, 0.05 m along y); the
    # URDF writes pi to 9 digits
    assert np.allclose(tree.poses["body"][:3, 3], [0.1, -0.05, 0.0]) and np.allclose(
        tree.poses["body"][:3, 0], [0.0, -1.0, 0.0], atol=1e-6)
    hinge = next(j for j in joints if j.name == "door_hinge")
    assert tree.below("door", hinge) and not tree.below("body", hinge) and not tree.below("world", hinge)
    with pytest.raises(AssetError, match=r"expected one root link, found \['world', 'stray'\]"):
        _link_tree(urdf, dict(links, stray=[]), joints)
    dangling = UrdfJoint("loose", "fixed", "nowhere", "stray", np.eye(4), np.array([1.0, 0, 0]))
    with pytest.raises(AssetError, match=r"joints \['loose'\] hang off no link of the tree"):
        _link_tree(urdf, dict(links, stray=[]), [*joints, dangling])


def test_the_chosen_joint_moves_the_door_and_every_other_link_joins_the_base(models):
    *_, (chosen, why, roles) = _stages(models["basket_dishwasher"])
    assert (chosen.name, why) == ("door_hinge", "the only revolute joint")
    assert roles == {"tub": "base", "door": "movable", "basket_0": "base", "basket_1": "base"}
    *_, (chosen, why, roles) = _stages(models["basket_dishwasher"], joint="basket_1_slide")
    assert (chosen.name, why, roles["basket_1"], roles["door"]) == ("basket_1_slide", "named by asset_joint=",
                                                                    "movable", "base")


def test_the_placement_turns_the_front_to_plus_x_and_scales_as_the_source_asks(models):
    for source, category, facing, scale_from in (
            (models["cavity_oven"], None, "-y", "the paper's: a 0.5 m bounding sphere"),
            (models["cavity_oven"] / "mobility.urdf", "oven", "-y", "life-size, as a bare URDF is taken"),
            (models["primitive_oven"], None, "+x", "the paper's: a 0.5 m bounding sphere")):
        model, _, _, tree, pieces, (chosen, _, roles) = _stages(source, category)
        frame, axis, lower, upper = _joint_frame(model.urdf, chosen, tree)
        placement = _placement(model, chosen, frame, axis, pieces, roles, None, None)
        assert (placement.facing, placement.scale_from) == (facing, scale_from)
        # the door, turned, opens toward +x
        moving = np.concatenate([p.vertices for p in pieces if roles[p.link] == "movable"])
        middle = placement.turn[:3, :3] @ ((moving.min(0) + moving.max(0)) / 2 - frame[:3, 3])
        assert (np.cross(placement.turn[:3, :3] @ axis, middle)[0] > 0
                and (lower, upper) == pytest.approx((0, 1.5707963)))
    assert _placement(model, chosen, frame, axis, pieces, roles, 0.8, "+y").scale_from == "given"


def test_fitted_parts_find_the_bar_of_a_part_named_as_its_own_handle(models):
    for name, found in (("handle_link_oven", "standing off the face (the moving part is named as its own handle)"),
                        ("bar_oven_40", "by name"), ("bar_oven_70", "standing off the face")):
        model, _, _, tree, pieces, (chosen, _, roles) = _stages(models[name] / "mobility.urdf", "oven")
        parts, found_handle = _fitted_parts(pieces, roles, np.eye(4))
        assert found_handle["found"] == found and len(parts["movable"]) == 1 and len(parts["handle"]) >= 3


def test_the_joint_spec_keeps_a_door_to_90_degrees_and_scales_a_drawer():
    frame, axis = np.eye(4), np.array([0.0, 0.0, 1.0])
    assert _joint_spec("revolute", frame, axis, 0.0, 2 * math.pi, 0.5).limits == pytest.approx((0.0, math.pi / 2))
    assert _joint_spec("revolute", frame, axis, 0.0, 1.0, 0.5).limits == (0.0, 1.0)
    assert _joint_spec("prismatic", frame, axis, 0.0, 0.4, 0.5).limits == (0.0, 0.2)


def test_load_object_and_every_function_it_calls_are_under_60_lines():
    modules = (partnet, convex, handle)
    functions = {}
    for module in modules:
        for node in ast.walk(ast.parse(inspect.getsource(module))):
            if isinstance(node, ast.FunctionDef):
                functions.setdefault(node.name, node)
    seen, todo = set(), ["load_object"]
    while todo:
        name = todo.pop()
        if name in seen or name not in functions:
            continue
        seen.add(name)
        todo += [call.func.id if isinstance(call.func, ast.Name) else call.func.attr
                 for call in ast.walk(functions[name]) if isinstance(call, ast.Call)
                 and isinstance(call.func, ast.Name | ast.Attribute)]
    lengths = {name: functions[name].end_lineno - functions[name].lineno + 1 for name in seen}
    assert {"_source", "_link_tree", "_chosen_joint", "_placement", "_fitted_parts", "_handle", "handle_room",
            "convex_pieces"} <= seen
    assert {name: n for name, n in lengths.items() if n >= 60} == {}
