"""prvd.program: poses, the *.prvd grammar (parse, write, round trip, errors), programs from
learned paths, exporters, CLI."""

import json
import math
import random
import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from prvd import geometry as rot
from prvd.cli import build_parser, main
from prvd.command import Console, check_outputs
from prvd.errors import PrvdError, UnknownNameError
from prvd.geometry import bezier_points
from prvd.program import (
    EXPORTERS,
    Close,
    Curve,
    Delay,
    ExportError,
    Gripper,
    Move,
    MoveS,
    Open,
    Pose,
    Program,
    ProgramFileError,
    ProgramSyntaxError,
    ProgramValueError,
    Rotate,
    Speed,
    export_program,
    export_rapid,
    export_urscript,
    grammar,
    load_program,
    parse_program,
    program_to_json,
    resolve_motions,
    sample_bezier,
    save_program,
    segments_for_tolerance,
    write_program,
)
from prvd.program.commands import MAX_DELAY
from prvd.program.from_path import program_from_path, task_end
from prvd.program.numbers import RESOLUTION
from prvd.program.writer import HEADER

# ---------------------------------------------------------------- orientation and Pose


def _random_rpy(rng, n):
    return np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi / 2, np.pi / 2, n),
                            rng.uniform(-np.pi, np.pi, n)])


def test_rpy_is_extrinsic_xyz_as_scipy_computes_it():
    rng = np.random.default_rng(0)
    for r, p, y in _random_rpy(rng, 50):
        ref = Rotation.from_euler("xyz", [r, p, y])  # lower case: extrinsic
        np.testing.assert_allclose(rot.rpy_to_matrix(r, p, y), ref.as_matrix(), atol=1e-12)
        x, yy, z, w = ref.as_quat()
        q = rot.rpy_to_quaternion(r, p, y)
        assert q[0] >= 0
        np.testing.assert_allclose(q, np.sign(w) * np.array([w, x, yy, z]), atol=1e-12)
        np.testing.assert_allclose(rot.quaternion_to_rotation_vector(q), ref.as_rotvec(), atol=1e-9)
        np.testing.assert_allclose(rot.matrix_to_quaternion(ref.as_matrix()), q, atol=1e-12)
        np.testing.assert_allclose(rot.quaternion_to_matrix(q), ref.as_matrix(), atol=1e-12)
        np.testing.assert_allclose(rot.matrix_to_rpy(ref.as_matrix()), [r, p, y], atol=1e-9)


def test_rotation_by_hand():
    # yaw 90 deg: a quarter turn about z, rotation vector (0, 0, pi/2)
    pose = Pose.from_degrees(0.4, 0, 0.3, 0, 0, 90)
    np.testing.assert_allclose(pose.to_rotation_vector(), [0, 0, math.pi / 2], atol=1e-15)
    np.testing.assert_allclose(pose.to_quaternion(), [math.sqrt(0.5), 0, 0, math.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(pose.to_matrix() @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # tool pointing down (roll 180) then yaw 90: q = q_z(90) q_x(180) = (0, √½, √½, 0), a half
    # turn about (1, 1, 0)/√2, rotation vector pi/√2 (1, 1, 0)
    down = Pose.from_degrees(0, 0, 0, 180, 0, 90)
    np.testing.assert_allclose(down.to_quaternion(), [0, math.sqrt(0.5), math.sqrt(0.5), 0], atol=1e-15)
    np.testing.assert_allclose(down.to_rotation_vector(), [math.pi / math.sqrt(2)] * 2 + [0], atol=1e-12)
    np.testing.assert_allclose(down.to_matrix() @ [0, 0, 1], [0, 0, -1], atol=1e-15)


def test_pose_round_trips_and_gimbal_lock():
    rng = np.random.default_rng(1)
    for r, p, y in _random_rpy(rng, 20):
        pose = Pose(0.1, -0.2, 0.3, r, p, y)
        for back in (Pose.from_matrix(pose.position, pose.to_matrix()),
                     Pose.from_quaternion(pose.position, -2.0 * pose.to_quaternion()),  # any scale, sign
                     Pose.from_transform(pose.to_transform())):
            np.testing.assert_allclose(back.rpy, pose.rpy, atol=1e-9)
            np.testing.assert_allclose(back.position, pose.position, atol=0)
    locked = Pose(0, 0, 0, 0.3, math.pi / 2, 0.5)  # only roll - yaw is defined
    back = Pose.from_matrix(locked.position, locked.to_matrix())
    assert back.roll == 0.0
    np.testing.assert_allclose(back.to_matrix(), locked.to_matrix(), atol=1e-12)


def test_expressed_in_inverts_the_base_transform():
    rng = np.random.default_rng(2)
    base = Pose(1.0, -0.5, 0.2, *_random_rpy(rng, 1)[0])
    tool = Pose(0.3, 0.4, 0.5, *_random_rpy(rng, 1)[0])
    seen = tool.expressed_in(base)
    np.testing.assert_allclose(base.to_transform() @ seen.to_transform(), tool.to_transform(), atol=1e-12)
    by_hand = Pose.from_degrees(1, 0.5, 0.3, 0, 0, 90).expressed_in(Pose.from_degrees(1, 0, 0, 0, 0, 90))
    np.testing.assert_allclose([*by_hand.position, *by_hand.rpy], [0.5, 0, 0.3, 0, 0, 0], atol=1e-15)


def test_slerp_halves_the_angle():
    q0 = Pose.from_degrees(0, 0, 0, 0, 0, 0).to_quaternion()
    q1 = Pose.from_degrees(0, 0, 0, 0, 0, 90).to_quaternion()
    np.testing.assert_allclose(rot.slerp(q0, q1, 0.5), Pose.from_degrees(0, 0, 0, 0, 0, 45).to_quaternion(),
                               atol=1e-15)
    np.testing.assert_allclose(rot.slerp(q0, -q1, 1.0), q1, atol=1e-15)  # -q1 is the same rotation


@pytest.mark.parametrize("bad", [np.eye(3) * 2, np.diag([1.0, 1.0, -1.0]), np.ones((2, 2))])
def test_non_rotation_matrices_are_refused(bad):
    with pytest.raises(ProgramValueError, match="rotation matrix"):
        Pose.from_matrix([0, 0, 0], bad)


def test_pose_values_are_checked():
    with pytest.raises(ProgramValueError, match="pose z must be finite"):
        Pose(0, 0, float("nan"))
    with pytest.raises(ProgramValueError, match="norm 0"):
        Pose.from_quaternion([0, 0, 0], [0, 0, 0, 0])
    assert type(Pose(np.float64(1), 0, 0).x) is float


# ---------------------------------------------------------------- Bézier sampling


def test_bezier_flattening_stays_within_the_tolerance():
    rng = np.random.default_rng(3)
    for tol in (1e-3, 1e-2):
        for _ in range(10):
            P = rng.uniform(-0.5, 0.5, (4, 3))
            s, points = sample_bezier(P, tol)
            assert len(s) == segments_for_tolerance(P, tol) and s[-1] == 1.0
            np.testing.assert_array_equal(points[-1], P[3])
            knots = np.vstack([P[0], points])
            fine = np.linspace(0, 1, 4001)
            n = len(s)
            j = np.minimum((fine * n).astype(int), n - 1)  # chord of each parameter
            frac = fine * n - j
            chords = knots[j] + frac[:, None] * (knots[j + 1] - knots[j])
            deviation = np.linalg.norm(bezier_points(P, fine) - chords, axis=1).max()
            assert deviation <= tol


def test_bezier_by_hand():
    P = np.array([[0.4, 0, 0.2], [0.4, 0, 0.3], [0.4, 0.2, 0.3], [0.4, 0.2, 0.2]])
    np.testing.assert_allclose(bezier_points(P, 0.5), [0.4, 0.1, 0.275], atol=1e-15)  # (P0+3P1+3P2+P3)/8
    # M = |P0 - 2P1 + P2| = √0.05; n = ceil(sqrt(0.75 M / tol))
    assert segments_for_tolerance(P, 0.05) == 2  # sqrt(3.354) = 1.83
    assert segments_for_tolerance(P, 0.001) == 13  # sqrt(167.7) = 12.95
    line = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]) / 10  # evenly spaced: a line
    assert segments_for_tolerance(line, 1e-6) == 1
    with pytest.raises(ProgramValueError, match="chord tolerance"):
        segments_for_tolerance(P, 0.0)


# ---------------------------------------------------------------- parsing

EXAMPLE = """\
# a demonstration     \r
  program Demo_1   # names are case-sensitive, keywords not

speed 0.1
Open 8e-2
MOVE 0.4 0 0.3 0 0 90
\tMOVES +0.4 -0 .2 0 0 90.0   # tabs, signs, bare fractions
CLOSE 0.02
DELAY 0.5
ROTATE 0 0 0
CURVE 0.4 0 0.3 0.4 0.2 0.3 0.4 0.2 0.2 0 0 90
"""


def test_parse_reads_every_command_in_si_units():
    program = parse_program(EXAMPLE)
    assert program.name == "Demo_1"
    assert program.source is None
    yaw = math.radians(90)
    assert program.commands == (
        Speed(0.1), Open(0.08), Move(Pose(0.4, 0, 0.3, 0, 0, yaw)), MoveS(Pose(0.4, 0, 0.2, 0, 0, yaw)),
        Close(0.02), Delay(0.5), Rotate(0, 0, 0),
        Curve((0.4, 0, 0.3), (0.4, 0.2, 0.3), Pose(0.4, 0.2, 0.2, 0, 0, yaw)),
    )
    assert Open(0.08) != Close(0.08)
    # The comment on a command's line stays with it; those alone or after PROGRAM do not.
    assert program.comments == (None, None, None, "tabs, signs, bare fractions") + (None,) * 4


def test_writer_is_canonical():
    text = write_program(parse_program(EXAMPLE))
    assert text == HEADER + "\n" + """\
PROGRAM Demo_1
SPEED 0.1
OPEN 0.08
MOVE 0.4 0 0.3 0 0 90
MOVES 0.4 0 0.2 0 0 90  # tabs, signs, bare fractions
CLOSE 0.02
DELAY 0.5
ROTATE 0 0 0
CURVE 0.4 0 0.3 0.4 0.2 0.3 0.4 0.2 0.2 0 0 90
"""
    assert parse_program(EXAMPLE).to_text() == text
    assert write_program(Program()) == HEADER + "\n"
    assert parse_program("") == Program() == parse_program("# nothing\n\n   \n")


def test_the_grammar_docstring_example_parses():
    example = grammar.__doc__.split("Example::\n")[1].split("\nGrammar")[0]
    program = parse_program("\n".join(line[4:] for line in example.splitlines()))
    assert program.name == "pick_place"
    assert [c.keyword for c in program.commands] == [
        "SPEED", "OPEN", "MOVE", "MOVES", "CLOSE", "DELAY", "MOVES", "CURVE", "ROTATE", "OPEN"]


def test_numbers_are_written_to_the_resolution_of_their_unit():
    pose = Pose.from_degrees(0.0138391942825, -0.1616747786, 10.0, -159.6673340812, 61.8333823775, 1e-9)
    program = Program("p", [Move(pose), Speed(0.07712345), Open(0.0295012), Delay(0.50049),
                            Speed(0.000149), Close(4e-6)])
    assert write_program(program).splitlines()[3:] == [
        "MOVE 0.01384 -0.16167 10 -159.667 61.833 0",
        "SPEED 0.0771", "OPEN 0.0295", "DELAY 0.5", "SPEED 0.0001", "CLOSE 0"]
    assert "0.01 mm" in HEADER and "0.001 deg" in HEADER and "0.1 mm/s" in HEADER and "1 ms" in HEADER
    # No "-0": a negative number that rounds to zero is written 0.
    tiny = Program(None, [Move(Pose(-4e-6, -1e-12, 0, math.radians(-4e-4), 0, -1e-15))])
    assert write_program(tiny).splitlines()[-1] == "MOVE 0 0 0 0 0 0"
    assert program_to_json(program)[2] == {"command": "SPEED", "v": 0.0771}  # after PROGRAM, MOVE


def test_comments_round_trip_and_stay_beside_the_commands():
    text = HEADER + "\n" + """\
MOVE 0.4 0 0.3 180 0 90  # reach
OPEN 0.08
MOVES 0.4 0 0.2 180 0 90  # a # inside, and trailing spaces
"""
    program = parse_program(text.replace("spaces\n", "spaces \t \r\n").replace("  # reach", "\t#reach"))
    assert program.comments == ("reach", None, "a # inside, and trailing spaces")
    assert write_program(program) == text
    assert program.commands == parse_program(text.replace("# reach", "")).commands  # commands ignore them
    assert program != parse_program(text.replace("# reach", ""))  # the program does not
    assert list(program.annotated())[0] == (program.commands[0], "reach")
    assert program_to_json(program)[0]["comment"] == "reach" and "comment" not in program_to_json(program)[1]
    assert Program(None, [Open(0.1)], comments=["  "]).comments == (None,)
    assert Program(None, [Open(0.1)]).comments == (None,)
    with pytest.raises(ProgramValueError, match="2 comments for 1 commands"):
        Program(None, [Open(0.1)], comments=["a", "b"])
    with pytest.raises(ProgramValueError, match="comment 0 has a line break"):
        Program(None, [Open(0.1)], comments=["a\nMOVE 0 0 0 0 0 0"])
    with pytest.raises(ProgramValueError, match="comment 0 must be a string or None"):
        Program(None, [Open(0.1)], comments=[3])
    # Exporters read the commands alone: a comment changes nothing in their output.
    assert export_urscript(program) == export_urscript(Program(None, program.commands))


def _random_program(rng: random.Random) -> Program:
    def pos():
        return rng.choice([rng.uniform(-10, 10), rng.uniform(-1, 1), 10.0, -10.0, 0.0, 1e-7])

    def ang():
        return rng.choice([rng.uniform(-2 * math.pi, 2 * math.pi), math.radians(rng.choice([-360, 360, 90])),
                           1e-9])

    def pose():
        return Pose(pos(), pos(), pos(), ang(), ang(), ang())

    commands = [Move(pose())]
    for _ in range(30):
        kind = rng.randrange(7)
        if kind == 0:
            commands.append(Speed(rng.choice([rng.uniform(1e-4, 10), 10.0, 1e-4, 0.000149, 0.25])))
        elif kind == 1:
            commands.append(rng.choice([Open, Close])(rng.choice([rng.uniform(0, 1), 0.0, 1.0])))
        elif kind == 2:
            commands.append(rng.choice([Move, MoveS])(pose()))
        elif kind == 3:
            commands.append(Curve((pos(), pos(), pos()), (pos(), pos(), pos()), pose()))
        elif kind == 4:
            commands.append(Rotate(ang(), ang(), ang()))
        else:
            commands.append(Delay(rng.choice([rng.uniform(0, 100), 0.0, MAX_DELAY, 0.0005])))
    comments = [rng.choice([None, "grasp", " # two  words ", "", "naïve ünïcode"]) for _ in commands]
    return Program(rng.choice([None, "p", "_x9"]), commands, comments=comments)


def _within_resolution(a: Program, b: Program) -> bool:
    """Whether ``a`` is ``b`` with every number within half a step of the text's resolution."""
    if a.name != b.name or a.comments != b.comments or len(a.commands) != len(b.commands):
        return False
    for ca, cb in zip(a.commands, b.commands):
        if type(ca) is not type(cb):
            return False
        for x, y, unit in zip(ca.args(), cb.args(), ca.arg_units):
            if abs(x - y) > 0.5 * RESOLUTION[unit] * (1 + 1e-9) + 1e-12:
                return False
    return True


def test_round_trip_is_exact_after_one_write():
    rng = random.Random(4)
    for _ in range(40):
        program = _random_program(rng)
        text = write_program(program)
        parsed = parse_program(text)
        assert write_program(parsed) == text
        assert parsed == program.rounded()  # what is written comes back exactly
        assert _within_resolution(parsed, program)
        assert parsed.rounded() == parsed and parse_program(write_program(parsed)) == parsed


def test_load_and_save(tmp_path):
    program = parse_program(EXAMPLE)
    path = save_program(program, tmp_path / "demo.prvd")
    loaded = load_program(path)
    assert loaded == program and loaded.source == path
    (tmp_path / "bom.prvd").write_bytes(b"\xef\xbb\xbfMOVE 0 0 0 0 0 0\r\n")
    assert load_program(tmp_path / "bom.prvd").commands == (Move(Pose(0, 0, 0)),)


# ---------------------------------------------------------------- programs from learned paths


@pytest.fixture(scope="module")
def learned_run(tmp_path_factory):
    """``prvd learn`` on four pick_place demos from truth (tiny images: truth needs none)."""
    from prvd.pipeline import learn_to_folder
    from prvd.sim import StereoRigSpec, generate_demos

    root = tmp_path_factory.mktemp("learned")
    dirs = generate_demos("pick_place", demos=4, seed=3, out=root / "set",
                          rig=StereoRigSpec(width=64, height=48), progress=False)
    _, learned = learn_to_folder(dirs[0].parent, root / "run")
    return root / "run", learned


def _runs(labels):
    """``labels`` with consecutive repeats merged: reach, reach, approach -> reach, approach."""
    return [lab for k, lab in enumerate(labels) if k == 0 or labels[k - 1] != lab]


def test_learned_program_is_commented_with_its_sub_tasks(learned_run):
    out, learned = learned_run
    segments = learned.segmentation.segments
    written = load_program(out / "program.prvd")
    program, report = program_from_path(learned.path, learned.segmentation, name=written.name)
    assert written == program  # the file holds the program, comments and all
    assert program.rounded() == program  # so the report measured the program as written
    assert report.rms_deviation <= report.tolerance
    # Every command carries its sub-task, in the order of the segments (speed.png).
    assert None not in program.comments
    runs = iter(_runs([s.label for s in segments]))
    assert all(label in runs for label in _runs(list(program.comments)))  # a subsequence
    annotated = [(c.keyword, label) for c, label in program.annotated()]
    assert ("CLOSE", "grasp") in annotated and ("OPEN", "release") in annotated
    assert [c.keyword for c, label in program.annotated() if label in ("grasp", "release")
            and isinstance(c, Gripper)] == ["CLOSE", "OPEN"]


def test_learned_program_ends_without_the_hand_relaxing(learned_run):
    _, learned = learned_run
    seg = learned.segmentation
    # The glove's fingers relax during the retreat, after the release: the segmentation sees
    # a gripper event there, which is no step of the task.
    relaxing = [e for e in seg.events if 0.5 * (e.t_start + e.t_end) > task_end(seg)]
    assert relaxing and seg.segments[-1].label in ("retreat", "rest")
    program, report = program_from_path(learned.path, seg)
    assert report.relaxing_events == len(relaxing)
    commands = program.commands
    last_motion = max(k for k, c in enumerate(commands) if isinstance(c, (Move, MoveS, Curve, Rotate)))
    assert not any(isinstance(c, Gripper) for c in commands[last_motion + 1:]), program.to_text()
    # The task's gripper steps stay: the first OPEN, one per event up to the release.
    assert sum(isinstance(c, Gripper) for c in commands) == 1 + len(seg.events) - len(relaxing)
    assert isinstance(commands[-1], Move) and program.comments[-1] == "retreat"


def test_task_end_is_the_release_else_the_last_segment_not_at_rest(learned_run):
    _, learned = learned_run
    seg = learned.segmentation
    dt = float(np.median(np.diff(seg.time)))
    release = next(s for s in seg.segments if s.label == "release")
    assert task_end(seg) == pytest.approx(release.t1 + dt)
    no_release = replace(seg, segments=tuple(s for s in seg.segments if s.label not in ("release", "retreat"))
                         + (replace(seg.segments[-1], label="rest", moving=False),))
    place = next(s for s in reversed(no_release.segments) if s.label == "place")
    assert task_end(no_release) == pytest.approx(place.t1 + dt)
    all_rest = replace(seg, segments=tuple(replace(s, label="rest") for s in seg.segments))
    assert task_end(all_rest) == seg.time[-1]


# ---------------------------------------------------------------- malformed programs

M = "MOVE 0.4 0 0.3 180 0 90\n"  # a valid first motion


def bad(id, text, line, pattern):
    return pytest.param(text, line, pattern, id=id)


BAD_PROGRAMS = [  # text, line of the error, pattern of its message
    bad("unknown-command", M + "JUMP 1 2\n", 2,
        r"unknown command 'JUMP'; valid: CLOSE, CURVE, DELAY, MOVE, MOVES, OPEN, PROGRAM, ROTATE, SPEED$"),
    bad("other-language", M + "movel 0.4 0 0.3 180 0 90\n", 2,
        r"unknown command 'movel' \(did you mean MOVES\?\); valid: CLOSE,"),
    bad("too-few-numbers", "# c\n\n" + M + "MOVES 0.4 0 0.3 180\n", 4,
        r"^MOVES needs 6 numbers \(x y z roll pitch yaw\), got 4$"),
    bad("too-many-numbers", "SPEED 0.1 0.2\n", 1, r"^SPEED needs 1 number \(v\), got 2$"),
    bad("curve-count", M + "CURVE 1 2 3 4 5 6 7 8 9 10 11\n", 2,
        r"CURVE needs 12 numbers \(x1 y1 z1 x2 y2 z2 x y z roll pitch yaw\), got 11"),
    bad("not-a-number", "SPEED fast\n", 1, r"SPEED v must be a number in m/s, got 'fast'"),
    bad("commas", "MOVE 0.4,0,0.3 0 0 0\n", 1,
        r"MOVE x must be a number in m, got '0.4,0,0.3': separate numbers with spaces"),
    bad("unit-suffix", "DELAY 2s\n", 1, r"DELAY t must be a number in s, got '2s': write the bare number"),
    bad("degree-sign", M + "ROTATE 90° 0 0\n", 2,
        r"ROTATE roll must be a number in deg, got '90°': write the bare number"),
    bad("underscore", "OPEN 1_000\n", 1, r"got '1_000': numbers are plain decimals .* without _"),
    bad("nan", "MOVE nan 0 0.3 0 0 0\n", 1,
        r"MOVE x must be a number in m, got 'nan': NaN and infinity are not allowed"),
    bad("inf", "SPEED -inf\n", 1, r"NaN and infinity are not allowed"),
    bad("overflow", "DELAY 1e999\n", 1, r"DELAY t = 1e999 overflows to infinity"),
    bad("negative-speed", "SPEED -0.1\n", 1, r"SPEED must be > 0 m/s, got -0.1"),
    bad("zero-speed", "SPEED 0\n", 1,
        r"SPEED must be > 0 m/s, got 0: at speed 0 a motion never ends; use DELAY"),
    bad("speed-below-resolution", "SPEED 0.00004\n", 1,
        r"SPEED 4e-05 m/s is below 0.0001 m/s \(0.1 mm/s\), the slowest speed a program holds"),
    bad("speed-in-mm", "SPEED 250\n", 1, r"SPEED 250 m/s is above 10 m/s.*\(250 mm/s is 0.25\)"),
    bad("negative-aperture", "OPEN -0.01\n", 1, r"OPEN aperture must be >= 0 m, got -0.01"),
    bad("aperture-in-mm", "CLOSE 80\n", 1,
        r"CLOSE aperture 80 m is above 1 m; apertures are in metres \(80 mm is 0.08\)"),
    bad("negative-delay", "DELAY -1\n", 1, r"DELAY must be >= 0 s, got -1"),
    bad("delay-in-ms", "DELAY 1500\n", 1,
        r"DELAY 1500 s is above 600 s, the longest wait a program holds; .*\(1500 ms is 1.5 s\)"),
    bad("endless-delay", "DELAY 1e300\n", 1, r"DELAY 1e\+300 s is above 600 s, .* in seconds$"),
    bad("tiny-speed", "SPEED 1e-300\n", 1, r"SPEED 1e-300 m/s is below 0.0001 m/s"),
    bad("long-s", "\u017fpeed 0.2\n", 1,
        r"unknown command '\u017fpeed': '\u017f' \(U\+017F\) is not an ASCII letter; keywords are ASCII"),
    bad("dotless-i", "MOVE 0.4 0 0.3 0 0 0\nROTATE 0 0 0\n\u0131nvalid\n", 3, r"U\+0131\) is not an ASCII"),
    bad("kelvin-k", "PROGRAM a\nMOVE 0.4 0 0.3 0 0 0\nC\u212aOSE 0\n", 3, r"'\u212a' \(U\+212A\)"),
    bad("program-not-first", "SPEED 0.1\nPROGRAM late\n", 2,
        r"PROGRAM must come before every other command; SPEED comes first"),
    bad("program-twice", "PROGRAM a\n# b\nPROGRAM b\n", 3,
        r"PROGRAM given twice; the program is already named 'a' on line 1"),
    bad("bad-name", "PROGRAM 3pick\n", 1, r"bad program name '3pick'; a name starts with a letter or _"),
    bad("no-name", "PROGRAM\n", 1, r"PROGRAM needs a name"),
    bad("name-with-space", "PROGRAM pick place\n", 1,
        r"unexpected 'place' after the program name.*'pick_place'"),
    bad("angle-range", "MOVE 0.4 0 0.3 0 0 400\n", 1,
        r"MOVE yaw = 400 deg is outside \[-360, 360\] deg; angles are in degrees"),
    bad("rotate-range", M + "ROTATE -361 0 0\n", 2, r"ROTATE roll = -361 deg is outside \[-360, 360\]"),
    bad("position-in-mm", "MOVE 400 0 300 0 0 0\n", 1,
        r"MOVE x = 400 m is outside \[-10, 10\] m.*\(400 mm is 0.4 m\)"),
    bad("control-point-range", M + "CURVE 0.4 0 0.4 0.4 20 0.4 0.4 0.2 0.3 0 0 0\n", 2,
        r"CURVE y2 = 20 m is outside"),
    bad("moves-before-move", "OPEN 0.08\nMOVES 0.4 0 0.3 0 0 0\n", 2,
        r"MOVES starts from the current pose.*first motion must be a MOVE"),
    bad("rotate-before-move", "ROTATE 0 0 90\n", 1, r"ROTATE starts from the current pose"),
    bad("curve-before-move", "CURVE\n", 1,
        r"CURVE starts from the current pose, but no MOVE comes before it"),
    bad("trailing-word", M + "MOVE 0.4 0 0.3 180 0 90 fast\n", 2,
        r"unexpected 'fast' after the 6 numbers of MOVE; comments start with #"),
    bad("trailing-mark", "DELAY 1 ;\n", 1, r"unexpected ';' after the 1 number of DELAY"),
]


@pytest.mark.parametrize("text, line, pattern", BAD_PROGRAMS)
def test_malformed_programs_name_the_line_and_what_is_valid(text, line, pattern):
    with pytest.raises(ProgramSyntaxError) as info:
        parse_program(text, "program.prvd")
    error = info.value
    assert error.line == line and error.path == "program.prvd"
    assert str(error) == f"program.prvd:{line}: {error.message}"
    assert re.search(pattern, error.message), error.message


def test_error_reads_like_a_compiler_message():
    text = "PROGRAM p\n" + M + "\n" * 9 + "MOVES 0.4 0 0.3 180\n"
    with pytest.raises(ProgramSyntaxError) as info:
        parse_program(text, "program.prvd")
    assert str(info.value) == "program.prvd:12: MOVES needs 6 numbers (x y z roll pitch yaw), got 4"
    assert isinstance(info.value, PrvdError)


def test_unreadable_files(tmp_path):
    with pytest.raises(ProgramFileError, match="cannot read program .*missing.prvd"):
        load_program(tmp_path / "missing.prvd")
    with pytest.raises(ProgramFileError, match="cannot read program"):
        load_program(tmp_path)
    (tmp_path / "latin1.prvd").write_bytes(b"MOVE 0 0 0 0 0 0\n# caf\xe9\n")
    with pytest.raises(ProgramSyntaxError, match=r"latin1.prvd:2: not UTF-8 text \(byte 0xe9\)"):
        load_program(tmp_path / "latin1.prvd")


def test_save_into_a_missing_folder_leaves_nothing(tmp_path):
    with pytest.raises(ProgramFileError, match="cannot write"):
        save_program(Program(), tmp_path / "no" / "such.prvd")
    assert list(tmp_path.iterdir()) == []


def test_programs_built_in_code_obey_the_same_rules():
    with pytest.raises(ProgramValueError, match="SPEED must be > 0"):
        Speed(-1)
    with pytest.raises(ProgramValueError, match="OPEN aperture must be >= 0"):
        Open(-0.1)
    with pytest.raises(ProgramValueError, match="roll = 401 deg is outside"):
        Rotate(math.radians(401), 0, 0)
    with pytest.raises(ProgramValueError, match="MOVE z = 12 m is outside"):
        Move(Pose(0, 0, 12))
    with pytest.raises(ProgramValueError, match="control point c1 is 3 numbers"):
        Curve((0, 0), (0, 0, 0), Pose(0, 0, 0))
    with pytest.raises(ProgramValueError, match="command 1: ROTATE starts from the current pose"):
        Program("p", [Open(0.05), Rotate(0, 0, 0)])
    with pytest.raises(ProgramValueError, match="bad program name"):
        Program("has space")
    with pytest.raises(ProgramValueError, match="not a prvd command"):
        Program(None, ["MOVE 0 0 0 0 0 0"])
    assert Program("p", [Move(Pose(0, 0, 0)), Rotate(0, 0, 1)]).commands[1] == Rotate(0, 0, 1)


def test_json_is_the_text_in_its_units():
    data = program_to_json(parse_program(EXAMPLE))
    assert data[0] == {"command": "PROGRAM", "name": "Demo_1"}
    assert data[1] == {"command": "SPEED", "v": 0.1}
    assert data[3] == {"command": "MOVE", "x": 0.4, "y": 0.0, "z": 0.3,
                       "roll": 0.0, "pitch": 0.0, "yaw": 90.0}
    assert data[-1]["command"] == "CURVE" and data[-1]["y2"] == 0.2 and data[-1]["yaw"] == 90.0
    assert json.loads(json.dumps(data)) == data


# ---------------------------------------------------------------- motions and exporters

SMALL = """\
PROGRAM demo
MOVE 0.4 0 0.3 0 0 90
SPEED 0.1
OPEN 0.08
MOVES 0.4 0 0.2 0 0 90
CLOSE 0.02
DELAY 0.5
ROTATE 0 0 0
CURVE 0.4 0 0.3 0.4 0.2 0.3 0.4 0.2 0.2 0 0 90
"""
# By hand, for a chord tolerance of 50 mm: the curve from P0 = (0.4, 0, 0.2) through
# P1 = (0.4, 0, 0.3), P2 = (0.4, 0.2, 0.3) to P3 = (0.4, 0.2, 0.2) has M = |P0 - 2P1 + P2| = √0.05,
# so n = ceil(sqrt(0.75 √0.05 / 0.05)) = ceil(1.83) = 2 chords, meeting at B(1/2) =
# (P0 + 3P1 + 3P2 + P3)/8 = (0.4, 0.1, 0.275); each chord is √(0.1² + 0.075²) = 0.125 m long,
# so the blend is min(5 mm, 0.4 · 125 mm) = 5 mm. Halfway the yaw is slerped from 0 to 45°:
# rotation vector (0, 0, π/4 = 0.785398), quaternion (cos 22.5°, 0, 0, sin 22.5°) =
# (0.923879533, 0, 0, 0.382683432); yaw 90°: (0, 0, 1.570796) and (0.707106781, 0, 0, 0.707106781).
URSCRIPT = """\
def prvd_demo():
  # Exported by prvd from program demo.
  # Poses p[x, y, z, rx, ry, rz]: TCP position [m] and rotation vector [rad] in the robot
  # base frame; here the world frame.
  # Set the robot's TCP to the gripper's centre between the fingers.

  # Gripper to an opening of aperture_m [m]. Placeholder: standard analog output 0 at
  # aperture_m / 0.1 of its range (0.1 m = full scale), then 0.5 s for the fingers.
  # Replace the body with your gripper's own function (its URCap's, say).
  def prvd_gripper(aperture_m):
    set_standard_analog_out(0, aperture_m / 0.1)
    sleep(0.5)
  end

  movej(p[0.4, 0, 0.3, 0, 0, 1.570796], a=1.4, v=1.05)
  prvd_gripper(0.08)
  movel(p[0.4, 0, 0.2, 0, 0, 1.570796], a=1.2, v=0.1)
  prvd_gripper(0.02)
  sleep(0.5)
  movel(p[0.4, 0, 0.2, 0, 0, 0], a=1.2, v=0.1)
  # CURVE: cubic Bezier as 2 chords within 50 mm
  movep(p[0.4, 0.1, 0.275, 0, 0, 0.785398], a=1.2, v=0.1, r=0.005)
  movep(p[0.4, 0.2, 0.2, 0, 0, 1.570796], a=1.2, v=0.1, r=0)
end
"""
NO_EXTAX = "[0, 0, 0, 0], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]]"
RAPID = f"""\
MODULE prvd_demo
  ! Exported by prvd from program demo.
  ! Targets: trans [x, y, z] in mm and rot [q1, q2, q3, q4] = quaternion (w, x, y, z) of
  ! tool0 in wobj0, the robot base frame; here the world frame.
  ! tool0 is the flange: put your gripper's tooldata in its place so that the targets are
  ! the gripper's TCP.

  LOCAL CONST speeddata prvd_v250 := [250, 500, 5000, 1000];
  LOCAL CONST speeddata prvd_v100 := [100, 500, 5000, 1000];
  LOCAL CONST robtarget p1 := [[400, 0, 300], [0.707106781, 0, 0, 0.707106781], {NO_EXTAX};
  LOCAL CONST robtarget p2 := [[400, 0, 200], [0.707106781, 0, 0, 0.707106781], {NO_EXTAX};
  LOCAL CONST robtarget p3 := [[400, 0, 200], [1, 0, 0, 0], {NO_EXTAX};
  LOCAL CONST robtarget p4 := [[400, 100, 275], [0.923879533, 0, 0, 0.382683432], {NO_EXTAX};
  LOCAL CONST robtarget p5 := [[400, 200, 200], [0.707106781, 0, 0, 0.707106781], {NO_EXTAX};

  ! Gripper to an opening of aperture_mm [mm]. Placeholder: sets the analog output
  ! ao_prvd_gripper (define it in the I/O configuration, scaled in mm), then waits 0.5 s
  ! for the fingers. Replace the body with your gripper's own instructions.
  LOCAL PROC prvd_gripper(num aperture_mm)
    SetAO ao_prvd_gripper, aperture_mm;
    WaitTime 0.5;
  ENDPROC

  PROC main()
    ConfJ \\Off;
    ConfL \\Off;
    MoveJ p1, prvd_v250, fine, tool0\\WObj:=wobj0;
    prvd_gripper 80;
    MoveL p2, prvd_v100, fine, tool0\\WObj:=wobj0;
    prvd_gripper 20;
    WaitTime 0.5;
    MoveL p3, prvd_v100, fine, tool0\\WObj:=wobj0;
    ! CURVE: cubic Bezier as 2 chords within 50 mm
    MoveL p4, prvd_v100, z1, tool0\\WObj:=wobj0;
    MoveL p5, prvd_v100, fine, tool0\\WObj:=wobj0;
  ENDPROC
ENDMODULE
"""


def test_urscript_by_hand():
    assert export_urscript(parse_program(SMALL), chord_tolerance=0.05) == URSCRIPT


def test_rapid_by_hand():
    assert export_rapid(parse_program(SMALL), chord_tolerance=0.05) == RAPID


def test_registry_and_unknown_exporter():
    program = parse_program(SMALL)
    assert set(EXPORTERS) == {"urscript", "rapid"}
    assert export_program(program, "rapid", chord_tolerance=0.05) == RAPID
    with pytest.raises(UnknownNameError, match="unknown exporter 'kuka'; valid: rapid, urscript"):
        export_program(program, "kuka")


def test_base_frame_moves_the_targets():
    program = Program("b", [Move(Pose.from_degrees(1, 0.5, 0.3, 0, 0, 90))])
    base = Pose.from_degrees(1, 0, 0, 0, 0, 90)
    ur = export_urscript(program, base_in_world=base)
    assert "  movej(p[0.5, 0, 0.3, 0, 0, 0], a=1.4, v=1.05)\n" in ur
    assert "at 1 0 0 0 0 90 (m, deg) in the world" in ur
    assert "p1 := [[500, 0, 300], [1, 0, 0, 0]," in export_rapid(program, base_in_world=base)


def test_resolved_curve_follows_the_bezier_and_slerps():
    program = parse_program(SMALL)
    motions = resolve_motions(program)  # 1 mm: 13 chords
    curve = [m for m in motions if getattr(m, "keyword", None) == "CURVE"]
    assert len(curve) == 13 and [m.via for m in curve] == [True] * 12 + [False]
    P = np.array([[0.4, 0, 0.2], [0.4, 0, 0.3], [0.4, 0.2, 0.3], [0.4, 0.2, 0.2]])
    for k, m in enumerate(curve, start=1):
        np.testing.assert_allclose(m.target.position, bezier_points(P, k / 13), atol=1e-15)
        assert m.target.yaw == pytest.approx(math.radians(90) * k / 13, abs=1e-12)
        assert m.speed == 0.1
    assert motions[0].speed == 0.25  # before any SPEED


def test_rapid_refuses_names_it_cannot_hold():
    with pytest.raises(ExportError, match="at most 32 characters.*at most 27"):
        export_rapid(Program("n" * 28))


# ---------------------------------------------------------------- command line


def _run(argv):
    """A subcommand in the one shape of prvd.command, with its errors raised, not mapped."""
    args = build_parser().parse_args(argv)
    command = args._command
    check_outputs(command.name, command.inputs(args), command.outputs(args))
    return command.run(args, Console())


def test_check_ok_and_json(tmp_path, capsys):
    path = tmp_path / "demo.prvd"
    path.write_text(SMALL)
    assert _run(["check", str(path)]) == 0
    assert capsys.readouterr().out == f"{path}: 8 commands, ok\n"
    assert _run(["check", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == program_to_json(parse_program(SMALL))


def test_check_reports_the_error_with_exit_code_2(tmp_path, capsys):
    path = tmp_path / "bad.prvd"
    path.write_text("MOVE 0.4 0 0.3 0 0 0\nSPEED 0\n")
    assert main(["check", str(path)]) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err.startswith(f"prvd check: error: {path}:2: SPEED must be > 0 m/s, got 0")
    with pytest.raises(ProgramFileError):
        _run(["check", str(tmp_path / "missing.prvd")])
    assert main(["check", str(tmp_path / "missing.prvd")]) == 2
    missing = tmp_path / "missing.prvd"
    assert capsys.readouterr().err.startswith(f"prvd check: error: cannot read program {missing}")


def test_export_prints_or_writes(tmp_path, capsys):
    path = tmp_path / "demo.prvd"
    path.write_text(SMALL)
    assert _run(["export", str(path), "--to", "urscript", "--chord-tolerance", "0.05"]) == 0
    assert capsys.readouterr().out == URSCRIPT
    out = tmp_path / "demo.mod"
    assert _run(["export", str(path), "--to", "rapid", "--out", str(out), "--chord-tolerance", "0.05"]) == 0
    assert out.read_text() == RAPID and capsys.readouterr().out == ""
    assert _run(["export", str(path), "--to", "urscript", "--base", "1", "0", "0", "0", "0", "90"]) == 0
    assert "here the frame of the base, at 1 0 0 0 0 90 (m, deg)" in capsys.readouterr().out


def test_export_bad_input_writes_nothing(tmp_path):
    bad = tmp_path / "bad.prvd"
    bad.write_text("ROTATE 0 0 90\n")
    out = tmp_path / "out.script"
    with pytest.raises(ProgramSyntaxError, match="bad.prvd:1: ROTATE starts from the current pose"):
        _run(["export", str(bad), "--to", "urscript", "--out", str(out)])
    with pytest.raises(UnknownNameError, match="valid: rapid, urscript"):
        _run(["export", str(bad), "--to", "kuka", "--out", str(out)])
    good = tmp_path / "good.prvd"
    good.write_text(SMALL)
    with pytest.raises(SystemExit, match="2"):
        _run(["export", str(good), "--to", "rapid", "--out", str(out), "--chord-tolerance", "0"])
    with pytest.raises(PrvdError, match=r"--base X = 1e\+308 m is outside \[-10, 10\] m"):
        _run(["export", str(good), "--to", "rapid", "--out", str(out), "--base", "1e308", *"00000"])
    with pytest.raises(PrvdError, match="would overwrite the input"):
        _run(["export", str(good), "--to", "rapid", "--out", str(good)])
    assert good.read_text() == SMALL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.prvd", "good.prvd"]
