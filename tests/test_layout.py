"""Layouts drawn per demo set: inside their regions, deterministic, JSON both ways, reachable
by both arms, recorded in meta.json, and the robot executing in the layout it was shown."""

import json

import mujoco
import numpy as np
import pytest

from prvd.cli import main
from prvd.errors import PrvdError, SceneError
from prvd.program import parse_program
from prvd.robot.execute import execute_program
from prvd.robot.workcell import build_scene
from prvd.sim import StereoRigSpec, generate_demos, glove_markers
from prvd.world import TASKS as TASKS_ALL
from prvd.world import ObjectPlacement, TaskLayout, compile_model, compose_world, get_task
from prvd.world.tasks import (
    BASE_BLOCK_HEIGHT,
    BLOCK_HEIGHT_RANGE,
    BLOCK_WIDTH_RANGE,
    GOAL_TOLERANCE,
    MARKER_COLOUR_DISTANCE,
    MIN_TRAVEL,
    PICK_REGION,
    PLACE_REGION,
    recorded_layout,
)

TASKS = ("pick_place", "stack")
SEEDS = range(40)


def _drawn(task, seed):
    return get_task(task).layout(np.random.default_rng(seed))


def _inside(xy, region):
    (x0, y0), (x1, y1) = region
    return x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1


@pytest.mark.parametrize("task", TASKS)
def test_drawn_layouts_lie_in_their_regions(task):
    markers = np.array([m.rgb for m in glove_markers()], float)  # the sim's reading of the glove
    for seed in SEEDS:
        layout = _drawn(task, seed)
        block = next(o for o in layout.objects if o.name == layout.manipulated)
        assert _inside(block.pos, PICK_REGION) and _inside(layout.goal, PLACE_REGION), (seed, layout)
        assert np.linalg.norm(np.subtract(layout.goal[:2], block.pos[:2])) >= MIN_TRAVEL
        width, depth, height = block.size
        assert width == depth and BLOCK_WIDTH_RANGE[0] <= width <= BLOCK_WIDTH_RANGE[1]
        assert BLOCK_HEIGHT_RANGE[0] <= height <= BLOCK_HEIGHT_RANGE[1]
        assert layout.object_size == block.size
        assert block.pos[2] == pytest.approx(height / 2)  # resting on the table
        for obj in layout.objects:
            rgb = 255 * np.array(obj.rgba[:3])
            assert np.linalg.norm(markers - rgb, axis=1).min() >= MARKER_COLOUR_DISTANCE, (seed, obj)
        if task == "stack":
            base = next(o for o in layout.objects if o.name == "base")
            assert base.pos[:2] == layout.goal[:2] and layout.goal[2] == BASE_BLOCK_HEIGHT
        else:
            assert layout.targets == (("goal", layout.goal),) and layout.goal[2] == 0.0


def test_nominal_layouts_stay_as_they_were():
    pick = get_task("pick_place").layout(None)
    assert pick == TaskLayout(objects=(ObjectPlacement("block", "block", (-0.12, -0.03, 0.02)),),
                              targets=(("goal", (0.13, 0.07, 0.0)),), manipulated="block",
                              object_size=(0.035, 0.035, 0.04), goal=(0.13, 0.07, 0.0))
    stack = get_task("stack").layout(None)
    assert stack.objects == (ObjectPlacement("block", "block", (-0.11, -0.05, 0.02)),
                             ObjectPlacement("base", "base_block", (0.11, 0.05, 0.02)))
    assert stack.goal == (0.11, 0.05, 0.04) and stack.targets == ()
    # No override: the world's XML is the one the models give.
    plain = compose_world(pick.objects, pick.targets).to_xml_string()
    assert "rgba" not in plain.split("<worldbody>")[1]


@pytest.mark.parametrize("task", TASKS)
def test_layouts_are_deterministic_per_seed_and_round_trip_through_json(task):
    assert _drawn(task, 7) == _drawn(task, 7)
    assert len({_drawn(task, s) for s in SEEDS}) == len(SEEDS)
    for layout in [get_task(task).layout(None), _drawn(task, 7)]:
        doc = json.loads(json.dumps(layout.to_json()))
        assert TaskLayout.from_json(doc, "meta.json: layout") == layout


def test_every_tasks_nominal_layout_round_trips_through_json():
    for name, task in TASKS_ALL.items():
        layout = task.layout(None)
        assert TaskLayout.from_json(json.loads(json.dumps(layout.to_json())), name) == layout, name


@pytest.mark.parametrize("change, key", [
    (lambda d: d.update(colour=1), "colour"),
    (lambda d: d.pop("goal"), "goal"),
    (lambda d: d.update(goal=[0.1, 0.2]), "goal"),
    (lambda d: d["objects"][0].update(pos=[0.0, "a", 0.0]), "objects[0].pos[1]"),
    (lambda d: d["objects"][0].update(size=[0.03, 0.03, -0.01]), "size"),
    (lambda d: d.update(manipulated="ball"), "ball"),
])
def test_malformed_layouts_are_refused_by_key(change, key):
    doc = _drawn("pick_place", 1).to_json()
    change(doc)
    with pytest.raises(SceneError, match="^demo_000/meta.json: layout") as info:
        TaskLayout.from_json(doc, "demo_000/meta.json: layout")
    assert key in str(info.value)


def test_object_overrides_are_applied_when_composing():
    block = ObjectPlacement("block", "block", (0.0, 0.0, 0.02), size=(0.03, 0.03, 0.044),
                            rgba=(0.2, 0.4, 0.6, 1.0))
    model = compile_model(compose_world([block]))
    geom = model.geom("block/block")
    np.testing.assert_allclose(geom.size, [0.015, 0.015, 0.022])
    rgba = model.mat_rgba[geom.matid[0]] if geom.matid[0] >= 0 else geom.rgba
    np.testing.assert_allclose(rgba, block.rgba, atol=1e-6)
    # Same beech as the 35 x 35 x 40 mm, 50 g model: the mass scales with the volume.
    volume_ratio = (0.03 * 0.03 * 0.044) / (0.035 * 0.035 * 0.04)
    assert model.body("block/block").mass[0] == pytest.approx(0.05 * volume_ratio)
    with pytest.raises(SceneError, match="size must be 3 positive lengths"):
        ObjectPlacement("block", "block", (0, 0, 0), size=(0.03, 0.0, 0.04))
    with pytest.raises(SceneError, match="rgba must be 4 numbers in"):
        ObjectPlacement("block", "block", (0, 0, 0), rgba=(1.2, 0, 0, 1))


# Tool pointing down (program x = approach = -z), fingers closing along world x, as in
# tests/test_execute.py; the pads reach 17.5 mm below the TCP.
DOWN = "0 90 90"


def _pick_and_place(start, goal, height) -> str:
    (x0, y0), (x1, y1) = start[:2], goal[:2]
    grasp, put = height - 0.016, goal[2] + height - 0.014
    return f"""
PROGRAM corners
MOVE {x0} {y0} 0.15 {DOWN}
OPEN 0.065
SPEED 0.1
MOVES {x0} {y0} {grasp} {DOWN}
CLOSE 0.03
MOVES {x0} {y0} 0.15 {DOWN}
MOVES {x1} {y1} 0.15 {DOWN}
MOVES {x1} {y1} {put} {DOWN}
OPEN 0.065
MOVES {x1} {y1} 0.15 {DOWN}
"""


@pytest.mark.parametrize("robot", ["ur5e", "puma560"])
@pytest.mark.parametrize("corners", [((0, 1), (1, 1)), ((0, 0), (1, 0))], ids=["far", "near"])
def test_region_corners_are_reached_by_both_arms(robot, corners):
    """The farthest corners of both regions (away from and towards the arms), the tallest,
    widest block: picked and placed by a top-down program on each arm."""
    (pi, pj), (qi, qj) = corners
    start = (PICK_REGION[pi][0], PICK_REGION[pj][1])
    goal = (PLACE_REGION[qi][0], PLACE_REGION[qj][1], 0.0)
    size = (BLOCK_WIDTH_RANGE[1], BLOCK_WIDTH_RANGE[1], BLOCK_HEIGHT_RANGE[1])
    layout = TaskLayout(objects=(ObjectPlacement("block", "block", (*start, size[2] / 2), size=size),),
                        targets=(("goal", goal),), manipulated="block", object_size=size, goal=goal)
    report = execute_program(parse_program(_pick_and_place(start, goal, size[2])), robot, "pick_place",
                             layout=layout)
    assert report.success and report.object_error_mm < 1e3 * GOAL_TOLERANCE, report
    assert report.collision_steps == 0, report


@pytest.fixture(scope="module")
def drawn_set(tmp_path_factory):
    """Two stack demos in the layout of seed 3, tiny views (physics does not depend on them)."""
    out = tmp_path_factory.mktemp("layout") / "stack"
    return generate_demos("stack", demos=2, seed=0, out=out, rig=StereoRigSpec(width=64, height=48), fps=10.0,
                          progress=False, layout_seed=3)


def test_a_drawn_layout_demo_puts_the_block_on_the_drawn_goal(drawn_set):
    layout = _drawn("stack", 3)
    assert layout != get_task("stack").layout(None)
    for path in drawn_set:
        meta = json.loads((path / "meta.json").read_text())
        assert meta["layout_seed"] == 3
        task, recorded = recorded_layout(meta, str(path / "meta.json"))
        assert task == "stack" and recorded == layout  # every demo of the set shares it
        assert meta["placement_error_m"] < GOAL_TOLERANCE
        truth = np.load(path / "truth.npz")
        np.testing.assert_array_equal(truth["goal"], layout.goal)
        # The block started where the layout put it (it settles by well under a millimetre).
        start = truth["objects"][0, list(truth["object_names"]).index("block"), :3]
        np.testing.assert_allclose(start, layout.objects[0].pos, atol=1e-3)


def test_execute_builds_the_layout_of_the_demo(drawn_set, tmp_path):
    layout = recorded_layout(json.loads((drawn_set[0] / "meta.json").read_text()))[1]
    scene = build_scene("ur5e", "stack", layout=layout)
    mujoco.mj_forward(scene.model, scene.data)
    for obj in layout.objects:
        np.testing.assert_allclose(scene.data.xpos[scene.model.body(f"{obj.name}/").id], obj.pos, atol=1e-9)
    np.testing.assert_allclose(scene.model.geom("block/block").size, np.array(layout.object_size) / 2)
    # prvd execute --demo runs in the demo's layout: a program written for it succeeds there and
    # fails in the nominal layout, where no block stands at its start.
    block = layout.objects[0]
    program = tmp_path / "p.prvd"
    program.write_text(_pick_and_place(block.pos, layout.goal, layout.object_size[2]))
    report = tmp_path / "report.json"
    assert main(["execute", str(program), "--demo", str(drawn_set[0]), "--out", str(report), "-q"]) == 0
    assert json.loads(report.read_text())["success"]
    nominal = execute_program(parse_program(program.read_text()), "ur5e", "stack")
    assert not nominal.success


def test_bad_layout_requests_are_refused(drawn_set, tmp_path, capsys):
    for bad in (-1, 2.5, True):
        with pytest.raises(PrvdError, match="layout_seed must be an integer >= 0"):
            generate_demos("pick_place", demos=1, out=tmp_path / "d", layout_seed=bad, progress=False)
    assert not (tmp_path / "d").exists()
    assert main(["generate", "--out", str(tmp_path / "g"), "--layout-seed", "-2", "-q"]) == 2
    assert "--layout-seed: -2 is below 0" in capsys.readouterr().err and not (tmp_path / "g").exists()
    program = tmp_path / "p.prvd"
    program.write_text("PROGRAM p\nOPEN 0.05\n")
    out = tmp_path / "r.json"
    assert main(["execute", str(program), "--demo", str(drawn_set[0]), "--task", "pick_place",
                 "--out", str(out), "-q"]) == 2
    assert "shows the task stack" in capsys.readouterr().err and not out.exists()
    old = tmp_path / "old"
    old.mkdir()
    for name in ("rig.json", "markers.json"):
        (old / name).write_text((drawn_set[0] / name).read_text())
    meta = json.loads((drawn_set[0] / "meta.json").read_text())
    del meta["layout"]
    (old / "meta.json").write_text(json.dumps(meta))
    (old / "left").mkdir()
    (old / "right").mkdir()
    assert main(["execute", str(program), "--demo", str(old), "--out", str(out), "-q"]) == 2
    assert "records no layout" in capsys.readouterr().err and not out.exists()
