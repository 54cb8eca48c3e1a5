"""Executing programs on the simulated arms: end to end from vision, a hand-written program
on both arms, bad input."""

import json

import pytest

from prvd.cli import main
from prvd.errors import UnknownNameError
from prvd.program import parse_program
from prvd.robot import UnreachablePose
from prvd.robot.execute import execute_program


def test_vision_learned_program_moves_the_block_to_its_place(demo_set, tmp_path):
    """3 demos, tracked with vision, learned, executed on the UR5e-like arm."""
    learn = tmp_path / "learn"
    assert main(["learn", str(demo_set[0].parent), "--tracks", "vision", "--out", str(learn), "-q"]) == 0
    report_path = tmp_path / "report.json"
    assert main(["execute", str(learn / "program.prvd"), "--robot", "ur5e", "--path",
                 str(learn / "path.npz"), "--out", str(report_path), "-q"]) == 0
    report = json.loads(report_path.read_text())
    assert report["success"] and report["object_error_mm"] <= 15.0, report
    assert report["tcp_rms_error_mm"] <= 2.0, report
    assert report["object_lifted_m"] > 0.03  # carried, not pushed
    assert report["min_singular_value"] > 0 and report["joint_limit_margin_deg"] > 0


# Tool pointing down (program x = approach = -z), fingers closing along world x.
DOWN = "0 90 90"
HAND_WRITTEN = f"""
PROGRAM by_hand
MOVE -0.12 -0.03 0.15 {DOWN}
OPEN 0.06
SPEED 0.1
MOVES -0.12 -0.03 0.024 {DOWN}
CLOSE 0.03
MOVES -0.12 -0.03 0.12 {DOWN}
CURVE -0.05 0.0 0.16 0.06 0.06 0.16 0.13 0.07 0.12 {DOWN}
MOVES 0.13 0.07 0.026 {DOWN}
OPEN 0.06
MOVES 0.13 0.07 0.12 {DOWN}
"""


@pytest.mark.parametrize("robot", ["ur5e", "puma560"])
def test_hand_written_program_runs_on_both_arms(robot):
    report = execute_program(parse_program(HAND_WRITTEN), robot, "pick_place")
    assert report.tcp_rms_error_mm <= 2.0, report
    assert report.success, report
    assert report.object_error_mm <= 15.0
    # A clean grasp: the pads on the block are the grasp, not collisions; nothing else is touched.
    assert report.collision_steps == 0 and report.table_contact_steps == 0, report


def test_table_contacts_are_reported_with_their_depth():
    """The fingers pushed down beside the block: the table contact shows, with its depth."""
    # The pads reach 17.5 mm below the TCP (robots/ur5e/ur5e.xml): a TCP 5 mm above the table
    # commands the fingertips 12.5 mm into it; contact stops them well short of that.
    program = parse_program(f"""
MOVE 0.0 -0.1 0.1 {DOWN}
OPEN 0.06
SPEED 0.05
MOVES 0.0 -0.1 0.005 {DOWN}
MOVES 0.0 -0.1 0.1 {DOWN}
""")
    report = execute_program(program, "ur5e", "pick_place")
    assert report.table_contact_steps > 0, report
    assert report.collision_steps >= report.table_contact_steps
    assert 0.0 < report.table_max_depth_mm < 12.5, report


def test_bad_input_gives_an_error_and_no_report(tmp_path, capsys):
    program = tmp_path / "p.prvd"
    program.write_text(HAND_WRITTEN)
    with pytest.raises(UnknownNameError, match="puma560, ur5e|ur5e, puma560"):
        execute_program(parse_program(HAND_WRITTEN), "kuka", "pick_place")
    far = tmp_path / "far.prvd"
    far.write_text(f"MOVE 2.5 0 0.3 {DOWN}\n")
    with pytest.raises(UnreachablePose, match="out of reach"):
        execute_program(parse_program(far.read_text(), str(far)), "ur5e", "pick_place", where=str(far))
    assert main(["execute", str(far), "--out", str(tmp_path / "r.json"), "-q"]) == 2
    assert "out of reach" in capsys.readouterr().err and not (tmp_path / "r.json").exists()
    bad = tmp_path / "bad.prvd"
    bad.write_text("MOVE 0 0\n")
    assert main(["execute", str(bad), "--out", str(tmp_path / "r.json"), "-q"]) == 2
    assert "bad.prvd:1" in capsys.readouterr().err and not (tmp_path / "r.json").exists()
    assert main(["execute", str(program), "--robot", "kuka", "--out", str(tmp_path / "r.json"), "-q"]) == 2
    assert "ur5e" in capsys.readouterr().err and not (tmp_path / "r.json").exists()


def test_execution_video(tmp_path):
    import cv2

    video = tmp_path / "run.mp4"
    report = execute_program(parse_program(HAND_WRITTEN), "ur5e", "pick_place", video=video)
    capture = cv2.VideoCapture(str(video))
    frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    fps = capture.get(cv2.CAP_PROP_FPS)
    ok, frame = capture.read()
    capture.release()
    assert ok and frame.shape == (480, 640, 3) and frame.std() > 10
    assert abs(fps - 30.0) < 1.0
    assert abs(frames - fps * report.duration_s) <= 2  # plays in real time
