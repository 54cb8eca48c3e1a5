"""From demonstrations to a program: segmentation against the scripted phases, gripper
events, program positions against the demonstrated grasp and release, outputs."""

import json

import numpy as np
import pytest

from prvd.cli import main
from prvd.demo import DemoReader
from prvd.learn import LearnedPath, learn
from prvd.pipeline import load_effectors
from prvd.program import Close, Curve, Move, MoveS, Open, load_program, parse_program, write_program
from prvd.program.from_path import program_from_path
from prvd.sim import StereoRigSpec, generate_demos


@pytest.fixture(scope="module")
def truth_set(tmp_path_factory):
    """Four pick_place demos at 30 Hz; tiny images, since learning from truth needs none."""
    out = tmp_path_factory.mktemp("learn") / "set"
    return generate_demos("pick_place", demos=4, seed=3, out=out, rig=StereoRigSpec(width=64, height=48),
                          progress=False)


@pytest.fixture(scope="module")
def learned(truth_set):
    return learn(*load_effectors(truth_set, "truth"))


def test_break_points_at_the_scripted_phase_boundaries(truth_set, learned):
    truth = DemoReader(truth_set[learned.alignment.reference]).truth()
    breaks = learned.segmentation.break_points
    for boundary, name in zip(truth["phase_boundaries"], truth["phase_names"][1:]):
        assert np.min(np.abs(breaks - boundary)) <= 0.1, (name, boundary, breaks)
    labels = [s.label for s in learned.segmentation.segments]
    assert labels.index("grasp") < labels.index("transport") < labels.index("place") < labels.index("release")


def test_gripper_events_in_order(learned):
    kinds = [e.kind for e in learned.segmentation.events]
    assert kinds[:3] == ["open", "close", "open"], kinds  # preshape, grasp, release
    close = learned.segmentation.events[1]
    assert close.aperture_after < close.aperture_before - 0.01


def _positions_at_gripper_commands(program):
    """Where the tool is when each OPEN/CLOSE runs: the end of the motion before it."""
    out, here = [], None
    for c in program.commands:
        if isinstance(c, (Move, MoveS, Curve)):
            here = np.array([c.pose.x, c.pose.y, c.pose.z])
        elif isinstance(c, (Open, Close)):
            out.append((type(c).__name__, here))
    return out


def _demonstrated(truth_set, phase):
    points = []
    for p in truth_set:
        t = DemoReader(p).truth()
        names = list(t["marker_names"])
        tcp = 0.5 * (t["markers"][:, names.index("thumb")] + t["markers"][:, names.index("index")])
        points.append(tcp[t["phase"] == list(t["phase_names"]).index(phase)].mean(axis=0))
    return np.mean(points, axis=0)


def test_close_and_open_at_the_demonstrated_grasp_and_release(truth_set, learned):
    program, report = program_from_path(learned.path, learned.segmentation, name="pick_place")
    at = _positions_at_gripper_commands(program)
    close = next(p for kind, p in at if kind == "Close")
    release = [p for kind, p in at if kind == "Open"][2]  # after the initial OPEN and the preshape
    assert np.linalg.norm(close - _demonstrated(truth_set, "grasp")) < 0.005
    assert np.linalg.norm(release - _demonstrated(truth_set, "release")) < 0.005
    assert report.rms_deviation <= report.tolerance


def test_program_round_trip_and_tolerance_trade_off(learned):
    sizes = []
    for tol in (0.001, 0.003, 0.01):
        program, report = program_from_path(learned.path, learned.segmentation, tolerance=tol)
        text = write_program(program)
        assert write_program(parse_program(text)) == text
        # Within the tolerance, but where a motion leaves a held position: the path there has
        # crept with the fingertips while the gripper acted.
        assert report.max_deviation <= max(tol, report.hold_deviation) + 1e-6, (tol, report)
        assert report.rms_deviation <= tol
        sizes.append(report.commands)
    assert sizes[0] >= sizes[1] >= sizes[2] and sizes[0] > sizes[2]


def test_bundle_figure_names_its_views_and_axes(learned, tmp_path):
    from prvd.learn.plots import plot_bundles

    fig = plot_bundles(learned, tmp_path / "bundle.png")
    assert (tmp_path / "bundle.png").stat().st_size > 0
    axes = np.array(fig.axes).reshape(-1, 2)
    assert len(axes) == 1 + len(learned.features)  # the TCP, then each feature
    for top, side in axes:
        assert top.get_title().endswith("x–y top view") and side.get_title().endswith("x–z side view")
        assert (top.get_xlabel(), top.get_ylabel()) == ("x [mm]", "y [mm]")
        assert (side.get_xlabel(), side.get_ylabel()) == ("x [mm]", "z [mm]")


def test_learn_command_writes_every_output(truth_set, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["learn", str(truth_set[0].parent), "--out", str(out), "-q"]) == 0
    for name in ("program.prvd", "path.npz", "bundle.npz", "segments.json", "learn.json", "bundle.png",
                 "speed.png"):
        assert (out / name).is_file(), name
    path = LearnedPath.load(out / "path.npz")
    assert path.position.shape == (len(path.time), 3) and path.quat.shape == (len(path.time), 4)
    np.testing.assert_allclose(np.linalg.norm(path.quat, axis=1), 1.0, atol=1e-9)
    assert load_program(out / "program.prvd").name == "pick_place"
    segments = json.loads((out / "segments.json").read_text())
    assert len(segments["break_points_s"]) >= 9
    # The bundle holds the path it was learned from.
    from prvd.learn import TrajectoryBundle

    bundle = TrajectoryBundle.load(out / "bundle.npz")
    assert (bundle.distance_to_boundary(path.position) > -0.002).mean() > 0.95
    assert main(["learn", str(truth_set[0].parent), "--out", str(out), "-q"]) == 2  # not empty
    assert "--overwrite" in capsys.readouterr().err
    assert main(["check", str(out / "program.prvd")]) == 0
    assert main(["export", str(out / "program.prvd"), "--to", "rapid"]) == 0
    assert "MoveL" in capsys.readouterr().out


def test_learn_from_vision_tracks(demo_set, tmp_path):
    out = tmp_path / "vision"
    assert main(["learn", str(demo_set[0].parent), "--tracks", "vision", "--out", str(out), "-q"]) == 0
    program = load_program(out / "program.prvd")
    at = _positions_at_gripper_commands(program)
    close = next(p for kind, p in at if kind == "Close")
    assert np.linalg.norm(close - _demonstrated(demo_set, "grasp")) < 0.01
    assert len(list((out / "tracks").glob("*.npz"))) == len(demo_set)


def test_unknown_tracks_source_and_missing_markers(truth_set):
    from prvd.errors import PrvdError, UnknownNameError

    with pytest.raises(UnknownNameError, match="truth, vision"):
        load_effectors(truth_set, "magic")
    from prvd.learn.effector import effector_from_markers

    with pytest.raises(PrvdError, match="missing wrist"):
        effector_from_markers(np.arange(3.0), np.zeros((3, 2, 3)), ["thumb", "index"])
