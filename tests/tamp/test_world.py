"""Scene and robot loaders: every rule of spec/scene-format.md gets one clear error."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from tamp.errors import SceneError
from tamp.robot_file import load_robot
from tamp.world import load_scene, robot_pose_candidates
from tests.conftest import ROOT, SCENE_NAMES

BASE = yaml.safe_load((ROOT / "configs" / "scenes" / "g.yaml").read_text())


def _write(tmp_path: Path, data: dict, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _edit(fn):
    data = copy.deepcopy(BASE)
    fn(data)
    return data


# (case, edit of the g scene, field named in the error, words of the rule)
RULES = [
    ("format", lambda d: d.update(format="tamp-scene/9"), "format", "unknown format"),
    ("finite", lambda d: d["objects"][0].update(pose=[float("nan"), 0.0, 0.0]), "objects[0].pose[0]", "finite"),
    (
        "positive size",
        lambda d: d["objects"][0]["shape"].update(radius=-0.01),
        "objects[0].shape.radius",
        "greater than 0",
    ),
    (
        "positive box size",
        lambda d: d["objects"][2]["shape"].update(size=[0.08, 0.0, 0.25]),
        "objects[2].shape.size[1]",
        "greater than 0",
    ),
    (
        "convex footprint",
        lambda d: d["objects"][2].update(
            shape={
                "type": "prism",
                "height": 0.1,
                "footprint": [[0, 0], [0.04, 0], [0.01, 0.01], [0.04, 0.04], [0, 0.04]],
            }
        ),
        "objects[2].shape.footprint",
        "convex and counter-clockwise",
    ),
    (
        "counter-clockwise footprint",
        lambda d: d["objects"][2].update(
            shape={"type": "prism", "height": 0.1, "footprint": [[0, 0], [0, 0.04], [0.04, 0.04], [0.04, 0]]}
        ),
        "objects[2].shape.footprint",
        "convex and counter-clockwise",
    ),
    (
        "object inside workspace",
        lambda d: d["objects"][0].update(pose=[0.64, 0.0, 0.0]),
        "objects[0].pose",
        "does not fit inside the workspace",
    ),
    (
        "object height",
        lambda d: d["objects"][0]["shape"].update(height=0.5),
        "objects[0].shape",
        "taller than the workspace",
    ),
    (
        "target inside workspace",
        lambda d: d["target"].update(pose=[0.98, 0.0, 0.0]),
        "target.pose",
        "does not fit inside the workspace",
    ),
    ("no overlap", lambda d: d["objects"][1].update(pose=[0.72, 0.09, 0.0]), "objects[1].pose", "overlaps 'bottle_1'"),
    ("target overlap", lambda d: d["target"].update(pose=[0.70, 0.08, 0.0]), "target.pose", "overlaps 'bottle_1'"),
    ("unique ids", lambda d: d["objects"][1].update(id="bottle_1"), "objects[1].id", "not unique"),
    ("robot exists", lambda d: d.update(robot="no_such_robot"), "robot", "does not exist"),
    ("unknown key", lambda d: d["objects"][0].update(colour="red"), "objects[0].colour", "not a known key"),
    ("unknown top-level key", lambda d: d.update(extra=1), "extra", "not a known key"),
    ("required key", lambda d: d.pop("workspace"), "workspace", "is required"),
    (
        "workspace order",
        lambda d: d["workspace"].update(min=[0.985, -0.275, 0.93], max=[0.635, 0.275, 1.27]),
        "workspace.min[0]",
        "must be below",
    ),
    (
        "shape type",
        lambda d: d["objects"][0].update(shape={"type": "sphere", "radius": 0.03}),
        "objects[0].shape",
        "type",
    ),
]


@pytest.mark.parametrize("case,edit,field,rule", RULES, ids=[r[0] for r in RULES])
def test_scene_rule_gives_one_clear_error(tmp_path, case, edit, field, rule):
    path = _write(tmp_path, _edit(edit))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    exc = info.value
    assert exc.file == str(path)
    assert exc.field == field
    assert rule in exc.rule
    assert str(exc).startswith(f"{path}: {field}: ")


def test_invalid_robot_file_names_robot_file(tmp_path):
    robot = yaml.safe_load((ROOT / "configs" / "robots" / "ario.yaml").read_text())
    robot["gripper"]["spread_max_m"] = 0.01  # below spread_min_m
    robot["urdf"] = str(ROOT / "configs" / "robots" / "ario.urdf")
    rpath = _write(tmp_path, robot, "bad_robot.yaml")
    spath = _write(tmp_path, _edit(lambda d: d.update(robot=str(rpath))))
    with pytest.raises(SceneError) as info:
        load_scene(spath)
    assert info.value.file == str(rpath)
    assert info.value.field == "gripper.spread_min_m"


def test_yaml_syntax_error_names_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("format: tamp-scene/1\nname: [unclosed\n")
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "not valid YAML" in info.value.rule


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_shipped_scenes_load(scene_paths, name):
    scene = load_scene(scene_paths[name])
    assert scene.name == name
    assert scene.target.pose is not None
    assert 3 <= len(scene.objects) <= 5


def test_robot_config_matches_thesis_numbers():
    robot = load_robot(ROOT / "configs" / "robots" / "ario.yaml")
    assert robot.planning.n_poses == 3
    assert robot.planning.d_wr_m == pytest.approx(0.635)
    t = robot.planning.action_times_s
    assert (t.move, t.grasp_place, t.push_aside) == (45.0, 80.0, 60.0)
    assert robot.urdf_path.is_file()
    assert len(robot.arm.joints) == 5


def test_pose_candidates_follow_equation_4_1(scene_paths):
    scene = load_scene(scene_paths["g"])
    poses = robot_pose_candidates(scene.workspace, scene.objects, 3, 0.635)
    # x_r = 0.635 - 0.635; y_i = i/4 * (-0.275) + (4 - i)/4 * 0.275.
    assert [p.x_m for p in poses.poses] == pytest.approx([0.0, 0.0, 0.0])
    assert [p.y_m for p in poses.poses] == pytest.approx([0.1375, 0.0, -0.1375])
    # Each faces the mean object position (4.2): bottles at (0.70, +-0.08), box at (0.82, 0).
    mx, my = (0.70 + 0.70 + 0.82) / 3, 0.0
    for p in poses.poses:
        expected = math.degrees(math.atan2(my - p.y_m, mx - p.x_m)) % 360
        assert p.yaw_deg == pytest.approx(expected, abs=1e-5)
    assert poses.start == 1  # the middle candidate stands at the start position


def test_side_candidates_stand_beyond_the_side_boards_after_the_thesis_candidates(scene_paths):
    scene = load_scene(scene_paths["g"])
    thesis = robot_pose_candidates(scene.workspace, scene.objects, 3, 0.635)
    poses = robot_pose_candidates(scene.workspace, scene.objects, 3, 0.635, side_m=0.2)
    assert poses.poses[:3] == thesis.poses and poses.start == thesis.start == 1
    # On the candidates' line, 0.2 m beyond the side boards at y = -+0.275, facing the mean object.
    assert [c for p in poses.poses[3:] for c in (p.x_m, p.y_m)] == pytest.approx([0.0, -0.475, 0.0, 0.475])
    mx = (0.70 + 0.70 + 0.82) / 3
    for p in poses.poses[3:]:
        assert p.yaw_deg == pytest.approx(math.degrees(math.atan2(-p.y_m, mx)) % 360, abs=1e-5)
    # the robot file's default is the thesis's candidates only
    assert scene.robot.planning.side_pose_offset_m == 0.0


def test_even_pose_count_appends_start_pose(scene_paths):
    scene = load_scene(scene_paths["g"])
    poses = robot_pose_candidates(scene.workspace, scene.objects, 2, 0.635)
    assert len(poses.poses) == 3 and poses.start == 2
    assert (poses.poses[2].x_m, poses.poses[2].y_m) == (0.0, 0.0)
