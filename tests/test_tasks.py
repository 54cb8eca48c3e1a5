"""The tasks that need the wrist, ``pour`` and ``insert``: their worlds step cleanly, the scripted
hand does them in physics, their monitors judge hand-made outcomes right, and a program learned
from two demonstrations (truth tracks) does them on the UR5e-like arm.

Kept small: two demos per task at 15 Hz on a 64 x 48 rig (the physics does not depend on the
image size), shared by the tests through a module fixture.
"""

import mujoco
import numpy as np
import pytest

from prvd import DemoReader
from prvd.geometry import rotation_angle, rpy_to_quaternion
from prvd.pipeline import learn_to_folder
from prvd.program import Close, Curve, Move, MoveS, Rotate, load_program
from prvd.robot.execute import execute_program
from prvd.sim import StereoRigSpec, generate_demos
from prvd.sim.scripts import INSERT_PHASES, POUR_PHASES
from prvd.world import compile_model, compose_world, get_task
from prvd.world.insert import FORCE_BOUND, MIN_DEPTH, block_of
from prvd.world.pour import MIN_BALLS_FRACTION, UPRIGHT_TOLERANCE, ball_names, bowl_of

RIG = StereoRigSpec(width=64, height=48)
FPS = 15.0


def _warnings(data) -> dict:
    return {mujoco.mjtWarning(i).name: int(data.warning[i].number)
            for i in range(len(data.warning)) if data.warning[i].number}


def _world(task: str):
    layout = get_task(task).layout(None)
    model = compile_model(compose_world(layout.objects, layout.targets))
    return layout, model, mujoco.MjData(model)


def _free_qpos(model, name: str) -> int:
    """qpos address of the free joint of object ``name`` (compose_world names it ``free``)."""
    body = model.body(f"{name}/").id
    return int(model.jnt_qposadr[model.body_jntadr[body]])


def _set_pose(model, data, name: str, pos, quat=(1.0, 0.0, 0.0, 0.0)) -> None:
    adr = _free_qpos(model, name)
    data.qpos[adr : adr + 3] = pos
    data.qpos[adr + 3 : adr + 7] = quat


def _settle(model, data, seconds: float = 0.5) -> None:
    mujoco.mj_forward(model, data)
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """Two scripted demonstrations of each task."""
    root = tmp_path_factory.mktemp("tasks")
    return {task: generate_demos(task, demos=2, seed=1, out=root / task, rig=RIG, fps=FPS, progress=False)
            for task in ("pour", "insert")}


@pytest.mark.parametrize("task", ["pour", "insert"])
def test_world_steps_without_warnings_and_starts_unsolved(task):
    layout, model, data = _world(task)
    monitor = get_task(task).monitor(layout, model)
    monitor.step(data)
    _settle(model, data, 1.0)
    assert not _warnings(data), _warnings(data)
    result = monitor.result(data)
    assert not result.success
    if task == "pour":
        # The beads lie on the cup's floor, the cup stands upright on the table.
        assert result.metrics["balls_in_cup"] == len(ball_names()) and result.metrics["balls_in_bowl"] == 0
        assert result.metrics["cup_final_tilt_deg"] < 1.0
    else:
        assert result.metrics["insertion_depth_mm"] == 0.0


def _final_state(demo_dir, task: str):
    """The world with every object where the demonstration left it."""
    truth = DemoReader(demo_dir).truth()
    layout, model, data = _world(task)
    for k, name in enumerate(truth["object_names"]):
        _set_pose(model, data, str(name), truth["objects"][-1, k, :3], truth["objects"][-1, k, 3:])
    mujoco.mj_kinematics(model, data)
    return truth, layout, model, data


def test_scripted_pour_tilts_the_cup_and_fills_the_bowl(demos):
    for path in demos["pour"]:
        truth, layout, model, data = _final_state(path, "pour")
        assert tuple(truth["phase_names"]) == POUR_PHASES
        assert list(np.unique(truth["phase"])) == list(range(len(POUR_PHASES)))
        assert set(np.diff(truth["phase"])) <= {0, 1}
        # The cup went past 90° while pouring, and came back upright.
        cup = list(truth["object_names"]).index("cup")
        tilt = [rotation_angle(truth["objects"][0, cup, 3:], q) for q in truth["objects"][:, cup, 3:]]
        pour = truth["phase"] == POUR_PHASES.index("pour")
        assert np.degrees(np.min(np.asarray(tilt)[pour])) > 90.0
        result = get_task("pour").monitor(layout, model).result(data)
        assert result.metrics["balls_in_bowl_fraction"] >= MIN_BALLS_FRACTION, result
        assert result.metrics["cup_upright"] == 1.0 and result.success, result


def test_scripted_insert_puts_the_peg_in_the_hole(demos):
    for path in demos["insert"]:
        truth, layout, model, data = _final_state(path, "insert")
        assert tuple(truth["phase_names"]) == INSERT_PHASES
        result = get_task("insert").monitor(layout, model).result(data)
        assert result.metrics["insertion_depth_mm"] >= 1e3 * MIN_DEPTH, result
        # Turned by the hole's 45° on the way, within the hole's play (3 mm over 20 mm).
        assert result.metrics["peg_yaw_error_deg"] < 8.5, result


def test_pour_monitor_on_hand_made_outcomes():
    layout, model, data = _world("pour")
    bowl = np.asarray(bowl_of(layout).pos)
    cup = next(o for o in layout.objects if o.name == "cup")
    # Success: every ball on the bowl's floor, the cup back upright where it stood.
    rng = np.random.default_rng(0)
    for k, name in enumerate(ball_names()):
        a, r = 2 * np.pi * k / len(ball_names()), 0.02 + 0.03 * rng.random()
        _set_pose(model, data, name, bowl + [r * np.cos(a), r * np.sin(a), 0.0])
    _settle(model, data)
    monitor = get_task("pour").monitor(layout, model)
    good = monitor.result(data)
    assert good.success and good.metrics["balls_in_bowl_fraction"] == 1.0, good
    # Failure: the same balls in the bowl, but the cup lying on its side.
    _set_pose(model, data, "cup", (cup.pos[0], cup.pos[1], 0.025), rpy_to_quaternion(np.pi / 2, 0.0, 0.0))
    _settle(model, data)
    lying = monitor.result(data)
    assert not lying.success and lying.metrics["cup_final_tilt_deg"] > np.degrees(UPRIGHT_TOLERANCE), lying
    # Failure: the cup upright, but the balls left in it (the world as it starts).
    _, model, data = _world("pour")
    _settle(model, data)
    full = get_task("pour").monitor(layout, model).result(data)
    assert not full.success and full.metrics["balls_in_bowl"] == 0, full


def test_insert_monitor_on_hand_made_outcomes():
    layout, model, data = _world("insert")
    block = block_of(layout)
    half = np.asarray(layout.object_size) / 2
    down = rpy_to_quaternion(0.0, 0.0, block.yaw)
    # Success: the peg standing on the hole's bottom, lined up with it.
    _set_pose(model, data, "peg", (block.pos[0], block.pos[1], half[2]), down)
    monitor = get_task("insert").monitor(layout, model)
    _settle(model, data)
    monitor.step(data)
    ok = monitor.result(data)
    # The hole is 28 mm deep below its chamfer; the peg stands on the table at its bottom.
    assert ok.success and ok.metrics["insertion_depth_mm"] == pytest.approx(28.0, abs=1.0), ok
    # Failure: the same peg pressed down with 40 N (more than the grip could pass on).
    peg = model.body("peg/").id
    data.xfrc_applied[peg, 2] = -40.0
    for _ in range(100):
        mujoco.mj_step(model, data)
        monitor.step(data)
    pressed = monitor.result(data)
    assert pressed.metrics["max_contact_force_n"] > FORCE_BOUND and not pressed.success, pressed
    # Failure: the peg standing on the table beside the block: no depth.
    _, model, data = _world("insert")
    _set_pose(model, data, "peg", (block.pos[0] + 0.07, block.pos[1], half[2]))
    _settle(model, data)
    beside = get_task("insert").monitor(layout, model).result(data)
    assert not beside.success and beside.metrics["insertion_depth_mm"] == 0.0, beside


def _largest_turn_after_grasp(program) -> float:
    """Largest angle [deg] between the tool's orientation at the CLOSE and any later pose."""
    q, q_grasp, largest = None, None, 0.0
    for c in program.commands:
        if isinstance(c, (Move, MoveS, Curve)):
            q = rpy_to_quaternion(c.pose.roll, c.pose.pitch, c.pose.yaw)
        elif isinstance(c, Rotate):
            q = rpy_to_quaternion(c.roll, c.pitch, c.yaw)
        elif isinstance(c, Close) and q_grasp is None:
            q_grasp = q
        if q_grasp is not None:
            largest = max(largest, float(np.degrees(rotation_angle(q_grasp, q))))
    return largest


@pytest.mark.parametrize("task", ["pour", "insert"])
def test_learned_program_does_the_task_on_the_arm(demos, task, tmp_path):
    learn_to_folder(demos[task][0].parent, tmp_path / "learn", tracks="truth")
    program = load_program(tmp_path / "learn" / "program.prvd")
    report = execute_program(program, "ur5e", task)
    assert report.success, report.task_metrics
    assert report.collision_steps == 0, report
    turn = _largest_turn_after_grasp(program)
    if task == "pour":
        # The tilt survives into the program, and the arm turns the cup past 90° with it.
        assert turn >= 90.0, program
        assert report.task_metrics["cup_max_tilt_deg"] >= 90.0, report.task_metrics
        assert any(isinstance(c, Rotate | MoveS | Curve) for c in program.commands)
    else:
        # The 45° turn onto the hole's yaw, within the few degrees the demonstrations vary by.
        assert 35.0 <= turn <= 55.0, program
        assert report.task_metrics["max_contact_force_n"] <= FORCE_BOUND
