"""No command loses a user's file or leaves half-written output (prvd.command's rule).

Each refusal exits 2 before any work, names the path it refused, and leaves every file
byte-identical with no temporary name and no new folder. Each interrupt (a KeyboardInterrupt
raised inside a stage, in process) exits 130 and keeps nothing half-written: no partial
file, no folder the command created and left empty, and the files that were there before
unchanged.
"""

import json
import os
import shutil
from pathlib import Path

import pytest

from prvd.cli import main
from prvd.command import MANIFEST, is_prvd_output, read_manifest, record_outputs
from prvd.sim import StereoRigSpec, generate_demos

# Learning from truth needs no image detail: 64x48 at 10 Hz keeps a demo to a few hundred
# small files, cheap to copy into every case.
TINY = ["--width", "64", "--height", "48"]
PROGRAM = "PROGRAM p\nMOVE 0.4 0 0.3 0 90 0\n"


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory) -> Path:
    """Two pick_place demos at 64x48 and 10 Hz, with their truth."""
    out = tmp_path_factory.mktemp("outputs") / "set"
    generate_demos("pick_place", demos=2, seed=3, out=out, rig=StereoRigSpec(width=64, height=48), fps=10.0,
                   progress=False)
    return out


@pytest.fixture(scope="module")
def learned(tiny_set, tmp_path_factory) -> Path:
    """``prvd learn`` of the tiny set from truth: a results folder prvd wrote, manifest and all."""
    out = tmp_path_factory.mktemp("learned") / "learn"
    assert main(["learn", str(tiny_set), "--out", str(out), "-q"]) == 0
    return out


def _tree(root: Path) -> dict[str, object]:
    """Every entry under ``root``: a file's bytes, a link's target, a folder as None."""
    tree: dict[str, object] = {}
    for dirpath, dirs, files in os.walk(root):
        for name in dirs + files:
            p = Path(dirpath) / name
            key = str(p.relative_to(root))
            tree[key] = (f"-> {os.readlink(p)}" if p.is_symlink() else None if p.is_dir() else p.read_bytes())
    return tree


def _partials(root: Path) -> list[str]:
    return [str(p) for p in root.rglob("*") if ".partial" in p.name]


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, symlinks=True)
    return dst


# Each case builds its files under tmp and returns (argv, a path the message must name).


def _generate(out, *extra):
    return ["generate", "--demos", "1", "--fps", "5", *TINY, "--out", str(out), "-q", *extra]


def _case_generate_foreign_meta(tmp, s, lr):
    (tmp / "set" / "experiment").mkdir(parents=True)
    (tmp / "set" / "experiment" / "meta.json").write_text('{"mine": true}')
    (tmp / "set" / "experiment" / "notes.txt").write_text("my notes")
    return _generate(tmp / "set", "--overwrite"), "experiment"


def _case_generate_demo_with_user_file(tmp, s, lr):
    demo = _copy(s / "demo_000", tmp / "set" / "demo_000")
    (demo / "notes.txt").write_text("my notes")
    return _generate(tmp / "set", "--overwrite"), "notes.txt"


def _case_generate_symlinked_demo(tmp, s, lr):
    target = _copy(s / "demo_000", tmp / "elsewhere" / "demo_000")
    (tmp / "set").mkdir()
    (tmp / "set" / "demo_000").symlink_to(target, target_is_directory=True)
    return _generate(tmp / "set", "--overwrite"), "symbolic link"


def _case_generate_user_file(tmp, s, lr):
    _copy(s / "demo_000", tmp / "set" / "demo_000")
    (tmp / "set" / "README.txt").write_text("my set")
    return _generate(tmp / "set", "--overwrite"), "README.txt"


def _case_generate_changed_demo(tmp, s, lr):
    demo = _copy(s / "demo_000", tmp / "set" / "demo_000")
    record_outputs("generate", [demo])
    rig = json.loads((demo / "rig.json").read_text())
    rig["cameras"][0]["t"][0] += 0.001  # the user's own calibration
    (demo / "rig.json").write_text(json.dumps(rig))
    return _generate(tmp / "set", "--overwrite"), "changed since"


def _case_generate_not_empty(tmp, s, lr):
    _copy(s / "demo_000", tmp / "set" / "demo_000")
    return _generate(tmp / "set"), "--overwrite"


def _case_generate_out_is_a_file(tmp, s, lr):
    (tmp / "set").write_text("a file")
    return _generate(tmp / "set"), str(tmp / "set")


def _case_generate_out_under_a_file(tmp, s, lr):
    (tmp / "notes").write_text("a file")
    return _generate(tmp / "notes" / "set"), str(tmp / "notes")


def _case_learn_into_its_demo_set(tmp, s, lr):
    demos = _copy(s, tmp / "set")
    (demos / "program.prvd").write_text(PROGRAM)
    (demos / "tracks").mkdir()
    (demos / "tracks" / "mine.npz").write_bytes(b"my tracks")
    return ["learn", str(demos), "--out", str(demos), "--overwrite", "-q"], str(demos)


def _case_learn_over_user_tracks(tmp, s, lr):
    out = _copy(lr, tmp / "learn")
    (out / "tracks").mkdir()
    (out / "tracks" / "demo_000.npz").write_bytes(b"my tracks")
    return ["learn", str(s), "--out", str(out), "--overwrite", "-q"], "tracks"


def _case_learn_over_edited_program(tmp, s, lr):
    out = _copy(lr, tmp / "learn")
    with open(out / "program.prvd", "a") as f:
        f.write("DELAY 1\n")  # the user's edit
    return ["learn", str(s), "--out", str(out), "--overwrite", "-q"], "program.prvd"


def _case_learn_without_overwrite(tmp, s, lr):
    out = _copy(lr, tmp / "learn")
    return ["learn", str(s), "--out", str(out), "-q"], "--overwrite"


def _case_learn_out_is_a_file(tmp, s, lr):
    (tmp / "learn").write_text("a file")
    return ["learn", str(s), "--out", str(tmp / "learn"), "-q"], str(tmp / "learn")


def _case_learn_out_holds_the_set(tmp, s, lr):
    demos = _copy(s, tmp / "work" / "set")
    return ["learn", str(demos), "--out", str(tmp / "work"), "--overwrite", "-q"], "input"


def _demo(tmp, s):
    return _copy(s / "demo_000", tmp / "demo")


def _case_track_over_rig(tmp, s, lr):
    d = _demo(tmp, s)
    return ["track", str(d), "--out", str(d / "rig.json"), "-q"], "rig.json"


def _case_track_csv_name(tmp, s, lr):
    d = _demo(tmp, s)
    return ["track", str(d), "--out", str(tmp / "t.csv"), "-q"], "t.csv"


def _case_track_out_is_a_folder(tmp, s, lr):
    d = _demo(tmp, s)
    (tmp / "t.npz").mkdir()
    return ["track", str(d), "--out", str(tmp / "t.npz"), "-q"], "t.npz"


def _case_track_over_user_npz(tmp, s, lr):
    d = _demo(tmp, s)
    (tmp / "t.npz").write_bytes(b"my own array")
    return ["track", str(d), "--out", str(tmp / "t.npz"), "-q"], "t.npz"


def _case_track_over_user_csv(tmp, s, lr):
    d = _demo(tmp, s)
    (d / "tracks.csv").write_text("my,own,table\n")
    return ["track", str(d), "-q"], "tracks.csv"


def _case_track_over_symlinked_tracks(tmp, s, lr):
    d = _demo(tmp, s)
    (tmp / "mine.npz").write_bytes(b"my own array")
    (d / "tracks.npz").symlink_to(tmp / "mine.npz")
    return ["track", str(d), "-q"], "symbolic link"


def _case_track_video_format(tmp, s, lr):
    d = _demo(tmp, s)
    return ["track", str(d), "--video", str(tmp / "overlay.avi"), "-q"], "overlay.avi"


def _case_track_video_over_rig(tmp, s, lr):
    d = _demo(tmp, s)
    return ["track", str(d), "--video", str(d / "rig.json"), "-q"], "rig.json"


def _program(tmp):
    (tmp / "p.prvd").write_text(PROGRAM)
    return tmp / "p.prvd"


def _case_execute_over_program(tmp, s, lr):
    p = _program(tmp)
    return ["execute", str(p), "--out", str(p), "-q"], "p.prvd"


def _case_execute_over_user_report(tmp, s, lr):
    p = _program(tmp)
    (tmp / "report.json").write_text('{"mine": true}')
    return ["execute", str(p), "-q"], "report.json"


def _case_execute_out_is_a_folder(tmp, s, lr):
    p = _program(tmp)
    (tmp / "results").mkdir()
    return ["execute", str(p), "--out", str(tmp / "results"), "-q"], "results"


def _case_execute_report_suffix(tmp, s, lr):
    p = _program(tmp)
    return ["execute", str(p), "--out", str(tmp / "report.txt"), "-q"], "report.txt"


def _case_execute_video_over_program(tmp, s, lr):
    p = _program(tmp)
    return ["execute", str(p), "--video", str(p), "-q"], "p.prvd"


def _case_execute_video_over_user_mp4(tmp, s, lr):
    p = _program(tmp)
    (tmp / "film.mp4").write_bytes(b"my film")
    return ["execute", str(p), "--video", str(tmp / "film.mp4"), "-q"], "film.mp4"


def _case_execute_over_symlinked_report(tmp, s, lr):
    p = _program(tmp)
    (tmp / "mine.json").write_text('{"mine": true}')
    (tmp / "report.json").symlink_to(tmp / "mine.json")
    return ["execute", str(p), "-q"], "symbolic link"


def _case_execute_over_learned_path(tmp, s, lr):
    out = _copy(lr, tmp / "learn")
    return ["execute", str(out / "program.prvd"), "--path", str(out / "path.npz"), "--out",
            str(out / "path.npz"), "-q"], "path.npz"


def _run(out, *extra):
    return ["run", "--demos", "2", *TINY, "--out", str(out), "-q", *extra]


def _case_run_over_user_report(tmp, s, lr):
    (tmp / "run").mkdir()
    (tmp / "run" / "report.json").write_text('{"mine": true}')
    return _run(tmp / "run"), "--overwrite"


def _case_run_overwrite_user_report(tmp, s, lr):
    (tmp / "run").mkdir()
    (tmp / "run" / "report.json").write_text('{"mine": true}')
    return _run(tmp / "run", "--overwrite"), "report.json"


def _case_run_out_is_a_file(tmp, s, lr):
    (tmp / "run").write_text("a file")
    return _run(tmp / "run"), str(tmp / "run")


def _case_run_learn_holds_user_file(tmp, s, lr):
    _copy(lr, tmp / "run" / "learn")
    record_outputs("run", [tmp / "run" / "learn"])
    (tmp / "run" / "learn" / "notes.txt").write_text("my notes")
    return _run(tmp / "run", "--overwrite"), "notes.txt"


def _case_compare_out_is_a_file(tmp, s, lr):
    (tmp / "scores").write_text("a file")
    return ["compare-clustering", str(s / "demo_000"), "--frames", "1", "--methods", "euclidean",
            "--out", str(tmp / "scores")], str(tmp / "scores")


def _case_compare_over_user_table(tmp, s, lr):
    (tmp / "scores").mkdir()
    (tmp / "scores" / "clustering_clean.csv").write_text("my,table\n")
    return ["compare-clustering", str(s / "demo_000"), "--frames", "1", "--methods", "euclidean",
            "--out", str(tmp / "scores")], "clustering_clean.csv"


def _case_export_over_user_file(tmp, s, lr):
    p = _program(tmp)
    (tmp / "robot.mod").write_text("MODULE mine\nENDMODULE\n")
    return ["export", str(p), "--to", "rapid", "--out", str(tmp / "robot.mod")], "robot.mod"


REFUSALS = {name[len("_case_"):]: fn for name, fn in sorted(globals().items()) if name.startswith("_case_")}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_refused_before_any_work_and_nothing_touched(case, tiny_set, learned, tmp_path, capsys):
    work = tmp_path / "work"
    work.mkdir()
    argv, named = REFUSALS[case](work, tiny_set, learned)
    before = _tree(work)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"prvd {argv[0]}: error:") and named in err, err
    assert _tree(work) == before  # byte-identical, and no manifest, temporary or folder added


def test_a_command_replaces_only_what_it_wrote(tmp_path, capsys):
    program = _program(tmp_path)
    (tmp_path / "notes.txt").write_text("my notes")
    assert main(["execute", str(program), "-q"]) == 0
    report = tmp_path / "report.json"
    assert is_prvd_output(report) and not is_prvd_output(program)
    first = report.read_bytes()
    assert main(["execute", str(program), "--seed", "1", "-q"]) == 0  # its own report: replaced
    assert report.read_bytes() != first and json.loads(report.read_text())["seed"] == 1
    assert (tmp_path / "notes.txt").read_text() == "my notes" and program.read_text() == PROGRAM
    report.write_text(report.read_text().replace('"seed": 1', '"seed": 7'))  # the user's edit
    edited = report.read_bytes()
    assert main(["execute", str(program), "-q"]) == 2
    assert "changed since prvd wrote it" in capsys.readouterr().err and report.read_bytes() == edited
    assert sorted(p.name for p in tmp_path.iterdir()) == [MANIFEST, "notes.txt", "p.prvd", "report.json"]


def test_learn_overwrite_keeps_other_prvd_outputs(tiny_set, learned, tmp_path):
    out = _copy(learned, tmp_path / "learn")
    (out / "report.json").write_text('{"success": true}\n')
    record_outputs("execute", [out / "report.json"])  # prvd's, but not learn's
    (out / "tracks").mkdir()
    (out / "tracks" / "demo_000.npz").write_bytes(b"tracks of an earlier vision run")
    record_outputs("learn", [out / "tracks"])
    report = (out / "report.json").read_bytes()
    old_program = (out / "program.prvd").stat().st_ino
    assert main(["learn", str(tiny_set), "--out", str(out), "--overwrite", "-q"]) == 0
    assert (out / "program.prvd").stat().st_ino != old_program  # replaced
    assert not (out / "tracks").exists() and "tracks" not in read_manifest(out)  # learn's, stale: gone
    assert (out / "report.json").read_bytes() == report  # left alone
    for name in ("program.prvd", "path.npz", "learn.json", "report.json"):
        assert is_prvd_output(out / name), name


def test_generate_overwrite_replaces_and_removes_only_its_demo_dirs(tmp_path):
    out = tmp_path / "set"
    assert main(_generate(out, "--demos", "2")) == 0
    assert [p.name for p in sorted(out.iterdir())] == [MANIFEST, "demo_000", "demo_001"]
    (out / "learned").mkdir()
    (out / "learned" / "program.prvd").write_text(PROGRAM)
    record_outputs("learn", [out / "learned"])  # prvd's, though not generate's: left alone
    assert main(_generate(out, "--overwrite", "--seed", "2")) == 0
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "demo_000", "learned"]
    assert json.loads((out / "demo_000" / "meta.json").read_text())["seed"] == 2000
    assert (out / "learned" / "program.prvd").read_text() == PROGRAM
    assert not _partials(tmp_path)


# Interrupts: Ctrl-C inside a stage, in process.


def _interrupt_generation(monkeypatch, at_frame: int = 2):
    """Ctrl-C at frame ``at_frame`` of the first demo written, with its partial folder on disk."""
    from prvd.sim import generate

    real = generate._write_demo
    seen = []

    def write(tmp, task, seed, rig, fps, video, on_frame, **kw):
        def frame(k, n):
            if k == at_frame:
                seen.append(tmp.is_dir() and any(tmp.iterdir()))
                raise KeyboardInterrupt
            if on_frame:
                on_frame(k, n)
        return real(tmp, task, seed, rig, fps, video, frame, **kw)

    monkeypatch.setattr(generate, "_write_demo", write)
    return seen


def test_interrupted_generate_leaves_no_folder_it_made(tmp_path, monkeypatch, capsys):
    seen = _interrupt_generation(monkeypatch)
    assert main(_generate(tmp_path / "runs" / "set")) == 130
    assert "interrupted" in capsys.readouterr().err
    assert seen == [True]  # the demo was half-written when Ctrl-C came
    assert list(tmp_path.iterdir()) == []  # runs/ and runs/set were made by the command: gone


def test_interrupted_run_in_generation_leaves_no_folder_it_made(tmp_path, monkeypatch):
    seen = _interrupt_generation(monkeypatch)
    assert main(_run(tmp_path / "runs" / "run")) == 130
    assert seen == [True] and list(tmp_path.iterdir()) == []


def _corrupt_truth(tmp, s):
    demo = _copy(s / "demo_000", tmp / "set" / "demo_000")
    (demo / "truth.npz").write_bytes(b"PK not an npz")
    return ["learn", str(tmp / "set"), "--out", str(tmp / "runs" / "learn"), "-q"]


def _unreachable_program(tmp, s):
    (tmp / "far.prvd").write_text("PROGRAM far\nMOVE 3 0 0.3 0 90 0\n")
    return ["execute", str(tmp / "far.prvd"), "--out", str(tmp / "runs" / "r.json"), "--video",
            str(tmp / "films" / "far.mp4"), "-q"]


def _corrupt_frame(tmp, s):
    demo = _copy(s / "demo_000", tmp / "demo")
    (demo / "left" / "000000.png").write_bytes(b"\x89PNG not an image")
    return ["track", str(demo), "--out", str(tmp / "runs" / "t.npz"), "--video", str(tmp / "films" / "o.mp4"),
            "-q"]


@pytest.mark.parametrize("make", [_corrupt_truth, _unreachable_program, _corrupt_frame],
                         ids=lambda f: f.__name__[1:])
def test_failures_during_the_work_leave_no_folder_they_made(make, tiny_set, tmp_path, capsys):
    argv = make(tmp_path, tiny_set)
    before = _tree(tmp_path)
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith(f"prvd {argv[0]}: error:")
    assert _tree(tmp_path) == before  # no runs/ or films/ left behind, nothing else touched


def test_interrupted_generate_overwrite_keeps_the_old_demo(tiny_set, tmp_path, monkeypatch):
    out = _copy(tiny_set, tmp_path / "set")
    before = _tree(out)
    seen = _interrupt_generation(monkeypatch)
    assert main(_generate(out, "--overwrite")) == 130
    assert seen == [True] and _tree(out) == before and not _partials(tmp_path)


def test_interrupted_learn_keeps_the_old_results(tiny_set, learned, tmp_path, monkeypatch):
    import prvd.pipeline

    out = _copy(learned, tmp_path / "learn")
    before = _tree(out)

    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(prvd.pipeline, "learn", stop)
    assert main(["learn", str(tiny_set), "--out", str(out), "--overwrite", "-q"]) == 130
    assert _tree(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["learn"]
    assert main(["learn", str(tiny_set), "--out", str(tmp_path / "new" / "learn"), "-q"]) == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["learn"]


def _interrupt_filming(monkeypatch, after: int = 3):
    """Ctrl-C after ``after`` frames of the execution video, with the partial mp4 on disk."""
    from prvd.robot import execute

    step, seen = execute._Recorder.step, []

    def film(self, data):
        step(self, data)
        if self.count // self.every >= after:
            seen.append(sorted(p.name for p in Path(self.path).parent.iterdir() if ".partial" in p.name))
            raise KeyboardInterrupt

    real_init = execute._Recorder.__init__

    def init(self, model, path, fps, dt):
        self.path = path
        real_init(self, model, path, fps, dt)

    monkeypatch.setattr(execute._Recorder, "__init__", init)
    monkeypatch.setattr(execute._Recorder, "step", film)
    return seen


def test_interrupted_execute_leaves_no_partial_video(tmp_path, monkeypatch, capsys):
    program = _program(tmp_path)
    seen = _interrupt_filming(monkeypatch)
    assert main(["execute", str(program), "--video", str(tmp_path / "film" / "run.mp4"), "-q"]) == 130
    assert seen == [[".run.mp4.partial.mp4"]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.prvd"]  # no report, no film/ folder


def test_interrupted_run_keeps_finished_stages_and_no_partial_video(tiny_set, tmp_path, monkeypatch):
    import prvd.pipeline
    from prvd.sim import generate

    learn_to_folder = prvd.pipeline.learn_to_folder

    def from_truth(demos, out, **kwargs):  # a tiny set tracks badly; learning is what matters here
        return learn_to_folder(demos, out, **dict(kwargs, tracks="truth"))

    def copy_of_the_set(task, demos, seed, out, **kwargs):  # the tiny set stands in for generation
        _copy(tiny_set, out)
        record_outputs("generate", [out / p.name for p in tiny_set.iterdir()])
        return sorted(p for p in out.iterdir() if p.name.startswith("demo_"))

    monkeypatch.setattr(prvd.pipeline, "learn_to_folder", from_truth)
    monkeypatch.setattr(generate, "generate_demos", copy_of_the_set)
    seen = _interrupt_filming(monkeypatch)
    out = tmp_path / "run"
    assert main(_run(out)) == 130
    assert seen == [[".execution.mp4.partial.mp4"]]
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "demos", "learn"]
    assert is_prvd_output(out / "demos") and is_prvd_output(out / "learn")  # a rerun may replace them
    assert not _partials(tmp_path)


@pytest.fixture(scope="module")
def trackable_demo(tmp_path_factory) -> Path:
    """One demo on the default 640x480 rig at 5 Hz: enough image for the tracker to start."""
    out = tmp_path_factory.mktemp("trackable") / "set"
    return generate_demos("pick_place", demos=1, seed=0, out=out, fps=5.0, progress=False)[0]


def test_interrupted_track_leaves_no_partial_overlay(trackable_demo, tmp_path, monkeypatch):
    import prvd.vision.tracker as tracker

    demo = _copy(trackable_demo, tmp_path / "demo")
    before = _tree(demo)
    real, seen = tracker.track_demo, []

    def track(demo_reader, config, on_frame=None, on_report=None):
        def frame(k, n):
            on_frame(k, n)
            if k == 3:
                seen.append(sorted(p.name for p in (tmp_path / "films").iterdir()))
                raise KeyboardInterrupt
        return real(demo_reader, config, on_frame=frame, on_report=on_report)

    monkeypatch.setattr(tracker, "track_demo", track)
    assert main(["track", str(demo), "--video", str(tmp_path / "films" / "overlay.mp4"), "-q"]) == 130
    assert seen == [[".overlay.mp4.partial.mp4"]]
    assert _tree(demo) == before and sorted(p.name for p in tmp_path.iterdir()) == ["demo"]


def test_interrupted_track_keeps_the_old_tracks_pair(tiny_set, tmp_path, monkeypatch):
    """Ctrl-C while the CSV is being written: the npz beside it is not replaced either."""
    import numpy as np

    import prvd.vision.tracker as tracker
    from prvd.demo import DemoReader
    from prvd.tracks import Tracks

    demo = _copy(tiny_set / "demo_000", tmp_path / "demo")
    (demo / "tracks.npz").write_bytes(b"an earlier run's tracks")
    (demo / "tracks.csv").write_text("frame,time,marker,x,y,z,status\n")
    record_outputs("track", [demo / "tracks.npz", demo / "tracks.csv"])
    before = _tree(demo)
    truth = DemoReader(demo).truth()
    F, M = truth["markers"].shape[:2]
    tracks = Tracks(time=truth["time"], marker_names=truth["marker_names"], position=truth["markers"],
                    status=np.zeros((F, M), np.uint8),
                    covariance=np.broadcast_to(1e-6 * np.eye(3), (F, M, 3, 3)))

    def to_csv(self):
        assert any(".tracks.npz.partial" in p.name for p in demo.iterdir())  # the new npz is complete
        raise KeyboardInterrupt

    monkeypatch.setattr(tracker, "track_demo", lambda *args, **kwargs: tracks)
    monkeypatch.setattr(Tracks, "to_csv", to_csv)
    assert main(["track", str(demo), "-q"]) == 130
    assert _tree(demo) == before
