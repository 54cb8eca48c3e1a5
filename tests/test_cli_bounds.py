"""Every numeric option of every command is bounded, and bad input ends in exit 2 with
``prvd CMD: error: ...`` naming the option (or the file:line) and what is valid, with no output
left behind; and the silent wrong results (mixed tasks, a NaN tolerance) are refused."""

import argparse
import shutil

import numpy as np
import pytest

from prvd.cli import build_parser, main
from prvd.command import Bounded
from prvd.errors import PrvdError
from prvd.learn import LearnedPath
from prvd.program import ProgramValueError, parse_program
from prvd.robot.execute import MAX_EXECUTION_TIME
from prvd.sim import StereoRigSpec, generate_demos
from prvd.vision.compare import compare_clustering

PROGRAM = "PROGRAM t\nMOVE 0.4 0 0.3 180 0 90\nSPEED 0.2\nMOVES 0.4 0 0.25 180 0 90\n"
# What each command needs besides the option under test; argparse refuses the option before
# any of these is read.
REQUIRED = {
    "generate": ["--out", "{tmp}/out"],
    "track": ["{tmp}/demo"],
    "compare-clustering": ["{tmp}/demo", "--out", "{tmp}/out"],
    "learn": ["{tmp}/demos", "--out", "{tmp}/out"],
    "execute": ["{tmp}/p.prvd"],
    "run": ["--out", "{tmp}/out"],
    "check": ["{tmp}/p.prvd"],
    "export": ["{tmp}/p.prvd", "--to", "rapid", "--out", "{tmp}/out.mod"],
}


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _numeric_options():
    """(command, option, Bounded, nargs) of every option whose type is a number."""
    for name, parser in _subparsers().items():
        for action in parser._actions:
            if isinstance(action.type, Bounded):
                yield name, action.option_strings[-1], action.type, action.nargs


NUMERIC = list(_numeric_options())


def _bad_values(bounds: Bounded) -> list[str]:
    values = ["nan", "inf", "-inf", "x"]
    if bounds.low > -np.inf:
        values.append(repr(bounds.low - 1))
    if bounds.high < np.inf:
        values.append(repr(bounds.high * 10 + 1))
    if bounds.kind is int:
        values.append("1.5")
    return values


def test_every_numeric_option_of_every_command_is_bounded():
    """No option takes a bare int or float: a new one must say its range."""
    for name, parser in _subparsers().items():
        for action in parser._actions:
            assert action.type not in (int, float), f"prvd {name} {action.option_strings}: unbounded number"
            if isinstance(action.default, (int, float)) and not isinstance(action.default, bool):
                assert isinstance(action.type, Bounded), f"prvd {name} {action.option_strings}"
                assert action.type(str(action.default)) == action.default  # the default is valid
    assert {c for c, *_ in NUMERIC} >= {"generate", "track", "compare-clustering", "learn", "execute", "run",
                                         "export"}


@pytest.mark.parametrize("command, option, bounds, nargs", NUMERIC, ids=[f"{c}{o}" for c, o, *_ in NUMERIC])
def test_out_of_bounds_option_exits_2_naming_the_option_and_range(tmp_path, capsys, command, option, bounds,
                                                                  nargs):
    required = [a.format(tmp=tmp_path) for a in REQUIRED[command]]
    for value in _bad_values(bounds):
        if isinstance(nargs, int):
            if value.startswith("-") and not value[1:2].isdigit():
                continue  # "-inf" among several values would read as an option
            given = [option, value, *["0"] * (nargs - 1)]
        else:
            given = [f"{option}={value}"]
        assert main([command, *required, *given]) == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert err.startswith(f"prvd {command}: error: argument {option}: {value}"), err
        assert f"valid: {bounds.range}" in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("command, option, bounds, nargs", NUMERIC, ids=[f"{c}{o}" for c, o, *_ in NUMERIC])
def test_help_states_each_range(command, option, bounds, nargs):
    text = " ".join(_subparsers()[command].format_help().split())
    if bounds.high < np.inf:  # --base's own ranges are per component, in its help text
        assert bounds.range in text


# The cases of issue 11, each with the message it must give.
CASES = [
    (["generate", "--fps", "nan"], "argument --fps: nan is not a finite number; valid: a number in [1, 240]"),
    (["generate", "--fps", "inf"], "argument --fps: inf is not a finite number"),
    (["generate", "--fps", "1e6"], "argument --fps: 1e6 is above 240 Hz"),
    (["generate", "--width", "100000"], "argument --width: 100000 is above 4096 px; valid: an integer in "
                                        "[16, 4096] px"),
    (["track", "DEMO", "--order", "100"], "argument --order: 100 is above 8; valid: an integer in [3, 8]"),
    (["compare-clustering", "DEMO", "--frames", "0"], "argument --frames: 0 is below 1"),
    (["compare-clustering", "DEMO", "--frames", "-3"], "argument --frames: -3 is below 1"),
    (["learn", "DEMO", "--tolerance", "0"], "argument --tolerance: 0 is below 1e-05 m"),
    (["learn", "DEMO", "--tolerance", "-1"], "argument --tolerance: -1 is below 1e-05 m"),
    (["learn", "DEMO", "--tolerance", "nan"], "argument --tolerance: nan is not a finite number"),
    (["export", "P", "--to", "rapid", "--chord-tolerance", "0"], "argument --chord-tolerance: 0 is below"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_issue_cases_exit_2_before_any_work(tmp_path, capsys, argv, message):
    argv = [str(tmp_path / a) if a in ("DEMO", "P") else a for a in argv]
    if argv[0] != "export" and "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    assert main(argv) == 2
    assert f"prvd {argv[0]}: error: {message}" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- programs


def _program(tmp_path, text, name="p.prvd"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, line, message", [
    ("MOVE 0.4 0 0.3 180 0 90\nSPEED 1e-300\nMOVES 0.4 0 0.2 180 0 90\n", 2, "SPEED 1e-300 m/s is below"),
    ("MOVE 0.4 0 0.3 180 0 90\nDELAY 1e300\n", 2, "DELAY 1e+300 s is above 600 s"),
    ("MOVE 0.4 0 0.3 180 0 90\n\u017fpeed 0.2\n", 2,
     "unknown command '\u017fpeed': '\u017f' (U+017F) is not an ASCII letter"),
])
@pytest.mark.parametrize("command", ["check", "export", "execute"])
def test_bad_program_exits_2_with_file_line(tmp_path, capsys, text, line, message, command):
    path = _program(tmp_path, text)
    extra = {"export": ["--to", "urscript", "--out", str(tmp_path / "o.script")], "check": [],
             "execute": ["--out", str(tmp_path / "r.json")]}[command]
    assert main([command, str(path), *extra]) == 2
    assert capsys.readouterr().err.startswith(f"prvd {command}: error: {path}:{line}: {message}")
    assert [p.name for p in tmp_path.iterdir()] == ["p.prvd"]


def test_export_base_far_away_exits_2_and_writes_no_inf(tmp_path, capsys):
    path = _program(tmp_path, PROGRAM)
    out = tmp_path / "o.mod"
    assert main(["export", str(path), "--to", "rapid", "--out", str(out), "--base", "1e308", *"00000"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("prvd export: error: --base X = 1e+308 m is outside [-10, 10] m")
    assert main(["export", str(path), "--to", "rapid", "--out", str(out), "--base", *"0000", "400", "0"]) == 2
    assert "--base PITCH = 400 deg is outside [-360, 360] deg" in capsys.readouterr().err
    assert not out.exists()
    # At the edge of the bounds every number is still finite.
    assert main(["export", str(path), "--to", "rapid", "--out", str(out), "--base", "-10", "10", "-10",
                 "360", "-360", "360"]) == 0
    assert "inf" not in out.read_text().lower() and "nan" not in out.read_text().lower()


def test_execute_reports_an_unreachable_pose_as_the_program_writes_it(tmp_path, capsys):
    path = _program(tmp_path, PROGRAM + "# far away\nMOVE 3 0 0.3 180 0 90\n")
    assert main(["execute", str(path), "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    # The program's own line, pose (x y z, roll pitch yaw as written) and arm.
    assert err.startswith(f"prvd execute: error: {path}:6: pose (3.00, 0.00, 0.30 m; 180.0, 0.0, 90.0 deg) "
                          "is out of reach of ur5e: IK stopped"), err
    assert [p.name for p in tmp_path.iterdir()] == ["p.prvd"]


def test_execute_names_the_line_and_arm_of_a_planning_failure(tmp_path, capsys, monkeypatch):
    """A failure of mink's QP (no pose to show) is told at the program's line, on the arm."""
    from prvd.robot import RobotError, planner

    def failing_ik(self, q, p, R, command):
        raise RobotError(f"{self.where} command {command + 1}: IK of ur5e_ik: NoSolutionFound at q = [0]")

    monkeypatch.setattr(planner.Planner, "ik", failing_ik)
    path = _program(tmp_path, PROGRAM)
    assert main(["execute", str(path), "--out", str(tmp_path / "r.json")]) == 2
    assert capsys.readouterr().err == (f"prvd execute: error: {path}:2: MOVE: IK of ur5e: NoSolutionFound at "
                                       "q = [0]\n")
    assert [p.name for p in tmp_path.iterdir()] == ["p.prvd"]


def test_execute_refuses_a_program_longer_than_it_simulates(tmp_path, capsys):
    # 0.2 m at 0.1 mm/s: 2000 s, beyond what an execution simulates.
    path = _program(tmp_path, "MOVE 0.4 0 0.3 180 0 90\nSPEED 0.0001\nMOVES 0.4 0 0.1 180 0 90\n")
    assert 0.2 / 0.0001 > MAX_EXECUTION_TIME
    assert main(["execute", str(path), "--out", str(tmp_path / "r.json")]) == 2
    assert capsys.readouterr().err.startswith(
        f"prvd execute: error: {path}:3: the program runs at least 2000 s up to this MOVES")
    assert [p.name for p in tmp_path.iterdir()] == ["p.prvd"]


def test_execute_path_missing_or_a_tracks_file(tmp_path, capsys):
    path = _program(tmp_path, PROGRAM)
    np.savez(tmp_path / "tracks.npz", time=np.zeros(3), status=np.zeros((3, 4), np.uint8),
             position=np.zeros((3, 4, 3)), marker_names=np.array(list("abcd")))
    out = tmp_path / "r.json"
    assert main(["execute", str(path), "--path", str(tmp_path / "nope.npz"), "--out", str(out)]) == 2
    assert f"prvd execute: error: {tmp_path / 'nope.npz'}: no such learned path" in capsys.readouterr().err
    assert main(["execute", str(path), "--path", str(tmp_path / "tracks.npz"), "--out", str(out)]) == 2
    assert "tracks.npz: a tracks file (marker tracks), not a learned path" in capsys.readouterr().err
    np.savez(tmp_path / "bad.npz", time=np.arange(3.0), position=np.zeros((3, 2)), quat=np.zeros((3, 4)),
             aperture=np.zeros(3))
    with pytest.raises(PrvdError, match=r"position: has shape \(3, 2\), expected \(S, 3\)"):
        LearnedPath.load(tmp_path / "bad.npz")
    assert not out.exists()


# ---------------------------------------------------------------- demos: learn, compare-clustering


@pytest.fixture(scope="module")
def two_tasks(tmp_path_factory):
    """One pick_place and one stack demo at 160x120 and 10 Hz, in one set."""
    root = tmp_path_factory.mktemp("two_tasks")
    rig = StereoRigSpec(width=160, height=120)
    for k, task in enumerate(("pick_place", "stack")):
        (path,) = generate_demos(task, demos=1, seed=k, out=root / task, rig=rig, fps=10.0, progress=False)
        shutil.copytree(path, root / "set" / f"demo_{k:03d}")
    return root / "set"


def test_learn_refuses_mixed_tasks_naming_them(two_tasks, tmp_path, capsys):
    out = tmp_path / "learned"
    assert main(["learn", str(two_tasks), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("prvd learn: error: the demos show 2 tasks (pick_place: demo_000; stack: demo_001)")
    assert "--mixed-tasks" in err and not out.exists()
    assert main(["learn", str(two_tasks), "--out", str(out), "-q", "--mixed-tasks"]) == 0
    assert (out / "program.prvd").is_file()


@pytest.mark.parametrize("tolerance", [0.0, -1.0, float("nan"), float("inf"), 0.5])
def test_learn_api_refuses_a_bad_tolerance_before_work(two_tasks, tmp_path, tolerance):
    from prvd.pipeline import learn_to_folder

    with pytest.raises(ProgramValueError, match=r"tolerance .* m is outside \[1e-05, 0.1\] m"):
        learn_to_folder(two_tasks / "demo_000", tmp_path / "out", tolerance=tolerance)
    assert list(tmp_path.iterdir()) == []


def test_compare_clustering_refuses_short_or_empty_views(two_tasks, tmp_path, capsys):
    short = tmp_path / "short"
    shutil.copytree(two_tasks / "demo_000", short)
    frames = sorted((short / "right").glob("*.png"))
    frames[-1].unlink()
    empty = tmp_path / "empty"
    shutil.copytree(two_tasks / "demo_000", empty)
    for f in (empty / "left").glob("*.png"):
        f.unlink()
    for demo in (short, empty):
        out = tmp_path / f"out_{demo.name}"
        assert main(["compare-clustering", str(demo), "--frames", "2", "--methods", "euclidean",
                     "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "prvd compare-clustering: error: " in err and str(demo) in err and "frames" in err
        assert not out.exists() or list(out.iterdir()) == []
    for bad in (0, -1, 2.5, True):
        with pytest.raises(PrvdError, match="frames_per_demo must be an integer >= 1"):
            compare_clustering([two_tasks / "demo_000"], methods=["euclidean"], frames_per_demo=bad)


def test_a_bounded_program_parses_at_its_bounds():
    """The bounds are inclusive: the extremes the messages name are valid."""
    p = parse_program("MOVE 10 -10 10 360 -360 360\nSPEED 0.0001\nSPEED 10\nDELAY 600\nDELAY 0\nOPEN 1\n")
    assert [c.args() for c in p.commands[1:5]] == [(0.0001,), (10.0,), (600.0,), (0.0,)]
