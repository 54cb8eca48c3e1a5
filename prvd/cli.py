"""The ``prvd`` command: each subcommand is a :class:`prvd.command.Command`, run in one shape
(outputs checked before work, progress bars, atomic writes, ``PrvdError`` → exit 2)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .command import (
    BASELINE,
    DEMOS,
    FOVY,
    FPS,
    LAYOUT_SEED,
    PIXELS,
    SEED,
    VERGENCE,
    Bounded,
    Command,
    Console,
    OutputFile,
    OutputFolder,
    add_commands,
    run_command,
    write_atomic,
)
from .errors import PrvdError
from .program.from_path import MAX_TOLERANCE, MIN_TOLERANCE
from .schema import dumps

# The bounds of the numeric options (README, "Bounds of the options"); argparse refuses a
# value outside them, or NaN or infinity, with exit 2 before any work.
CLUSTERS = Bounded(int, 2, 64, reason="each pixel is scored against every cluster, 11 by default")
# The HOS expansion has (m+1)(m+2)(m+3)/6 Hermite terms: 35 at m = 4, 165 at m = 8; a
# cluster's few hundred pixels give no usable moments of higher order.
ORDER = Bounded(int, 3, 8, reason="eq. 2's expansion needs m >= 3; its terms grow as m^3")
FRAMES = Bounded(int, 1, 100, reason="frames per demo to score; each is segmented by every method")
TOLERANCE = Bounded(float, MIN_TOLERANCE, MAX_TOLERANCE, "m",
                    "no finer than the 0.01 mm programs are written to, no coarser than 0.1 m")
# Eq. 1's lambda weighs the squared curvature of a path over s in [0, 1] against the squared
# misfit in m^2; past 1e6 the fit is the least-squares line whatever the value.
LAM = Bounded(float, 1e-12, 1e6, reason="GCV's choice lies well inside; past 1e6 the fit is a straight line")

# prvd generate


def _generate_arguments(gen: argparse.ArgumentParser) -> None:
    gen.add_argument("--task", default="pick_place", help="task to demonstrate (default: pick_place)")
    gen.add_argument("--demos", type=DEMOS, default=5, help=DEMOS.help("number of demonstrations", 5))
    gen.add_argument("--seed", type=SEED, default=0,
                     help=SEED.help("seed of the set; demo i uses seed*1000+i", 0))
    gen.add_argument("--out", required=True, help="folder of the demo set to write")
    gen.add_argument("--overwrite", action="store_true", help="replace the demo dirs of a non-empty --out")
    gen.add_argument("--video", choices=("png", "mp4"), default="png",
                     help="views as PNG frames (lossless, default) or one mp4 per camera")
    from .sim.stereo import StereoRigSpec

    d = StereoRigSpec()
    gen.add_argument("--fps", type=FPS, default=30.0, help=FPS.help("frame rate", 30))
    gen.add_argument("--width", type=PIXELS, default=d.width, help=PIXELS.help("image width", d.width))
    gen.add_argument("--height", type=PIXELS, default=d.height, help=PIXELS.help("image height", d.height))
    gen.add_argument("--fovy", type=FOVY, default=d.fovy_deg,
                     help=FOVY.help("vertical field of view", f"{d.fovy_deg:g}"))
    gen.add_argument("--baseline", type=BASELINE, default=d.baseline,
                     help=BASELINE.help("distance between the cameras", f"{d.baseline:g}"))
    gen.add_argument("--vergence", type=VERGENCE, default=None,
                     help=VERGENCE.help("angle between the optical axes", "converge on the "
                                        "workspace centre; 0 for parallel cameras"))
    gen.add_argument("--layout-seed", type=LAYOUT_SEED, default=None, metavar="N",
                     help=LAYOUT_SEED.help("draw the task's layout (object and target positions, block size "
                                           "and colour) from seed N, shared by every demo of the set",
                                           "the nominal layout"))
    gen.add_argument("--conditions", default="clean", metavar="NAME|FILE.json",
                     help="imaging conditions: a preset (clean: flat evenly lit markers and an ideal camera, "
                     "the default; lab: a realistic well-lit lab; hard: everything turned up) or a "
                     "prvd-conditions/1 JSON file of lighting, markers, camera and scene knobs; ranges are "
                     "drawn per demo from its seed (README, \"Imaging conditions\")")


def _generate(args: argparse.Namespace, console: Console) -> int:
    from .sim.generate import generate_demos
    from .sim.stereo import StereoRigSpec

    rig = StereoRigSpec(width=args.width, height=args.height, fovy_deg=args.fovy, baseline=args.baseline,
                        vergence_deg=args.vergence)
    start = time.perf_counter()
    paths = generate_demos(args.task, demos=args.demos, seed=args.seed, out=args.out, rig=rig, fps=args.fps,
                           video=args.video, overwrite=args.overwrite, progress=not console.quiet,
                           layout_seed=args.layout_seed, conditions=args.conditions)
    wall = time.perf_counter() - start
    frames = 0
    for p in paths:
        meta = json.loads((p / "meta.json").read_text())
        frames += meta["frames"]
        console.say(f"{p}: {meta['frames']} frames, {meta['duration_s']:.2f} s, "
                    f"object {1e3 * meta['placement_error_m']:.1f} mm from its target")
    console.say(f"{len(paths)} demos, {frames} stereo frames in {wall:.1f} s "
                f"({frames / wall:.1f} stereo frames/s)")
    return 0


# prvd track


def _track_arguments(trk: argparse.ArgumentParser) -> None:
    trk.add_argument("demo", help="the demo dir")
    trk.add_argument("--method", choices=("hos", "mahalanobis", "euclidean"), default="hos",
                     help="colour clustering (default: hos, the paper's eq. 2)")
    trk.add_argument("--clusters", type=CLUSTERS, default=None,
                     help=CLUSTERS.help("colour clusters in all: one per marker plus background ones, "
                                        "more than the markers", "markers + 6"))
    trk.add_argument("--order", type=ORDER, default=4,
                     help=ORDER.help("order m of the HOS (Gram-Charlier) expansion", 4))
    trk.add_argument("--model", choices=("cv", "ca"), default="cv",
                     help="IEKF motion model: constant velocity or constant acceleration")
    trk.add_argument("--full-frame", action="store_true",
                     help="segment whole frames every frame instead of predicted windows")
    trk.add_argument("--out", help="tracks file to write, .npz, with its .csv beside it "
                     "(default: DEMO/tracks.npz)")
    trk.add_argument("--video", metavar="FILE.mp4",
                     help="also write an overlay video: both views side by side with each marker's "
                     "search window, measurement, IEKF prediction, status colour and reprojected "
                     "3-D estimate, and the frame number and time")
    trk.add_argument("--truth-report", action="store_true",
                     help="with truth.npz: per marker, the coverage (frames measured in both views "
                     "of those where both views show at least half the marker), false two-view "
                     "measurements, RMS and max error, against the oracle floor")


def _track_out(args: argparse.Namespace) -> Path:
    out = Path(args.out) if args.out else Path(args.demo) / "tracks.npz"
    if out.suffix != ".npz":
        raise PrvdError(f"--out {out}: a tracks file ends in .npz (its CSV is written beside it)")
    return out


def _track_video(args: argparse.Namespace) -> Path | None:
    if not args.video:
        return None
    video = Path(args.video)
    if video.suffix.lower() != ".mp4":
        raise PrvdError(f"--video {video}: the overlay is an mp4 video; give a name ending in .mp4")
    return video


def _track_outputs(args: argparse.Namespace) -> list[OutputFile | None]:
    """tracks.npz, the CSV beside it and the overlay video."""
    out, video = _track_out(args), _track_video(args)
    return [OutputFile(out, (".npz",), "--out", "tracks file"),
            OutputFile(out.with_suffix(".csv"), (".csv",), "--out", "tracks CSV"),
            OutputFile(video, (".mp4",), "--video", "video") if video is not None else None]


def _demo_files(demo: str) -> list[Path]:
    d = Path(demo)
    return [d / "meta.json", d / "rig.json", d / "markers.json", d / "truth.npz"]


def _track(args: argparse.Namespace, console: Console) -> int:
    import contextlib

    from .demo import DemoReader
    from .tracks import STATUS_NAMES
    from .vision.evaluate import oracle_floor, track_error, truth_report
    from .vision.overlay import OverlayWriter
    from .vision.tracker import TrackerConfig, track_demo

    demo = DemoReader(args.demo)
    out = _track_out(args)
    video = _track_video(args)
    if args.truth_report and not demo.has_truth:
        raise PrvdError(f"--truth-report: {demo.path} has no truth.npz (only synthetic demos have one)")
    if demo.has_truth:
        demo.truth()  # a corrupt or malformed truth.npz is refused here, before any work is written
    n_markers = len(demo.markers)
    if args.clusters is not None and args.clusters <= n_markers:
        raise PrvdError(f"--clusters must exceed the {n_markers} markers (one cluster each plus "
                        f"background), got {args.clusters}")
    background = args.clusters - n_markers if args.clusters is not None else TrackerConfig.n_background
    config = TrackerConfig(method=args.method, model=args.model, full_frame=args.full_frame,
                           n_background=background, order=args.order)
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        overlay = None
        if video is not None:
            overlay = stack.enter_context(OverlayWriter(stack.enter_context(write_atomic(video)),
                                                        demo.markers, demo.fps))
        advance = stack.enter_context(console.progress(demo.n_frames, "frame", f"track {demo.path.name}"))
        tracks = track_demo(demo, config, on_frame=lambda k, n: advance(1),
                            on_report=overlay.add if overlay is not None else None)
        wall = time.perf_counter() - start
        overlay_frames = overlay.frames if overlay is not None else 0
        if overlay is not None:
            overlay.close()  # before write_atomic moves the file into place
    # Both files are complete before either is renamed into place: never a new npz beside an old CSV.
    with write_atomic(out) as npz, write_atomic(out.with_suffix(".csv")) as csv:
        tracks.save(npz, csv=False)
        csv.write_text(tracks.to_csv())
    F = len(tracks.time)
    console.say(f"{out} (+ .csv): {F} frames, {F / wall:.1f} stereo frames/s, method {args.method}")
    if video is not None:
        console.say(f"{video}: overlay video, {overlay_frames} frames")
    for m, name in enumerate(tracks.marker_names):
        counts = np.bincount(tracks.status[:, m], minlength=4)
        console.say(f"  {name:8s} " + ", ".join(f"{STATUS_NAMES[s]} {counts[s]}" for s in range(4)))
    if demo.has_truth and not console.quiet:
        err = track_error(tracks, demo.truth())
        floor = oracle_floor(demo)
        ratio = err.rms_mm / floor.rms_mm if floor.rms_mm > 0 else float("nan")
        console.say(f"3-D error against truth (measured frames): RMS {err.rms_mm:.2f} mm, "
                    f"max {err.max_mm:.2f} mm over {err.n} samples")
        console.say(f"oracle floor (truth-mask centroids triangulated): RMS {floor.rms_mm:.2f} mm, "
                    f"max {floor.max_mm:.2f} mm; tracker / floor = {ratio:.2f}")
    if args.truth_report:
        print(truth_report(tracks, demo).format())
    return 0


# prvd compare-clustering


def _compare_arguments(cmp_: argparse.ArgumentParser) -> None:
    cmp_.add_argument("demos", nargs="+", help="demo dirs or demo sets (synthetic, with masks), of one "
                      "or several imaging conditions")
    cmp_.add_argument("--methods", default="hos,mahalanobis,euclidean,sklearn-gmm",
                      help="comma-separated methods (default: all three and sklearn-gmm)")
    cmp_.add_argument("--frames", type=FRAMES, default=6,
                      help=FRAMES.help("frames per demo, spread evenly (all of a shorter demo's)", 6))
    cmp_.add_argument("--out", default=".", help="folder for clustering_<condition>.csv and .png, one pair "
                      "per condition of the demos (their meta.json's conditions; clean when none)")


def _compare_groups(args: argparse.Namespace) -> dict:
    from .demo import demo_dirs
    from .vision.compare import group_by_condition

    seen: dict[Path, tuple[Path, str]] = {}
    for arg in args.demos:
        for d in demo_dirs(arg):
            key = d.resolve()
            if key in seen:  # scored twice, it would weigh twice in the table
                first, via = seen[key]
                raise PrvdError(f"the demo dir {d} (from {arg}) is also given as {first} (from {via}); "
                                "give each demo once")
            seen[key] = (d, arg)
    return group_by_condition([d for d, _ in seen.values()])


def _compare_outputs(args: argparse.Namespace) -> list[Path]:
    from .vision.compare import condition_files

    return [OutputFile(Path(args.out) / f, (Path(f).suffix,), "--out", f"{Path(f).suffix[1:]} file")
            for condition in _compare_groups(args) for f in condition_files(condition)]


def _compare(args: argparse.Namespace, console: Console) -> int:
    from .errors import UnknownNameError
    from .vision.compare import (
        BASELINE,
        CLUSTERING_METHODS,
        compare_clustering,
        condition_files,
        format_table,
        save_figure,
        write_scores_csv,
    )

    known = (*CLUSTERING_METHODS, BASELINE)
    methods = args.methods.split(",")
    for method in methods:
        if method not in known:
            raise UnknownNameError("clustering method", method, known)
    if args.frames < 1:
        raise PrvdError(f"--frames {args.frames}: need at least 1 frame per demo")
    groups = _compare_groups(args)
    out = Path(args.out)
    results = {}
    with console.progress(sum(len(d) for d in groups.values()), "demo", "compare-clustering") as advance:
        for condition, dirs in groups.items():
            results[condition] = compare_clustering(dirs, methods=methods, frames_per_demo=args.frames,
                                                    on_demo=advance)
    for condition, (scores, figure) in results.items():
        table, image = (out / f for f in condition_files(condition))
        with write_atomic(table) as csv, write_atomic(image) as png:  # a table beside its own figure
            write_scores_csv(scores, csv)
            save_figure(figure, methods, png)
        print(f"{condition}: {len(groups[condition])} demos, {args.frames} frames each, both views")
        print(format_table(scores))
        print(f"wrote {table} and {image}\n")
    return 0


# prvd learn


def _learn_arguments(lrn: argparse.ArgumentParser) -> None:
    lrn.add_argument("demos", help="a demo set (folder of demo dirs) or one demo dir")
    lrn.add_argument("--tracks", choices=("truth", "vision"), default="truth",
                     help="marker trajectories from truth.npz or from the vision tracker (a demo's "
                     "tracks.npz if it has one, else tracked now)")
    lrn.add_argument("--out", required=True, help="folder to write the results into")
    lrn.add_argument("--tolerance", type=TOLERANCE, default=0.003,
                     help=TOLERANCE.help("largest path deviation of a MOVES or CURVE", 0.003))
    lrn.add_argument("--lam", type=LAM, default=None,
                     help=LAM.help("smoothing parameter of eq. 1 for the position, in m^2", "by GCV"))
    lrn.add_argument("--overwrite", action="store_true", help="replace the results in a non-empty --out")
    lrn.add_argument("--mixed-tasks", action="store_true",
                     help="learn one path from demos of different tasks (their meta.json's task); "
                     "refused without this flag")


def _learn(args: argparse.Namespace, console: Console) -> int:
    from .pipeline import learn_to_folder

    summary, _ = learn_to_folder(args.demos, args.out, tracks=args.tracks, tolerance=args.tolerance,
                                 lam=args.lam, overwrite=args.overwrite, progress=not console.quiet,
                                 mixed_tasks=args.mixed_tasks)
    console.say(summary)
    return 0


# prvd execute


def _execute_arguments(exe: argparse.ArgumentParser) -> None:
    exe.add_argument("program", help="the .prvd program")
    exe.add_argument("--robot", default="ur5e", help="ur5e or puma560 (default: ur5e)")
    exe.add_argument("--task", default=None,
                     help="task whose workcell to run in (default: the --demo's task, else pick_place)")
    exe.add_argument("--demo", metavar="DEMO_DIR",
                     help="run in the layout this demo was recorded in (its meta.json's layout: object "
                     "and target positions, block size and colour; default: the task's nominal layout)")
    exe.add_argument("--path", help="a learned path.npz to score the execution against")
    exe.add_argument("--out", help="report file (default: report.json next to the program)")
    exe.add_argument("--seed", type=LAYOUT_SEED, default=0,
                     help=LAYOUT_SEED.help("seed of the servo noise", 0))
    exe.add_argument("--video", help="an mp4 file to film the execution into (the workcell's view camera, "
                     "640x480)")


def _execute_out(args: argparse.Namespace) -> Path:
    return Path(args.out) if args.out else Path(args.program).with_name("report.json")


def _execute(args: argparse.Namespace, console: Console) -> int:
    from .learn import LearnedPath
    from .program import load_program
    from .robot.execute import execute_program

    task, layout = args.task or "pick_place", None
    if args.demo:
        from .demo import DemoReader
        from .world.tasks import recorded_layout

        demo = DemoReader(args.demo)
        shown, layout = recorded_layout(demo.meta, str(demo.path / "meta.json"))
        if args.task and args.task != shown:
            raise PrvdError(f"--task {args.task}: the demo {demo.path} shows the task {shown}; give --task "
                            f"{shown} or leave --task out")
        task = shown
    program = load_program(args.program)
    if not any(c.keyword == "MOVE" for c in program.commands):
        raise PrvdError(f"{args.program}: holds no MOVE ({len(program.commands)} commands); a program "
                        "to execute moves the arm: add a MOVE to its first pose")
    path = LearnedPath.load(args.path) if args.path else None
    with write_atomic(args.video) if args.video else _nothing() as video:
        report = execute_program(program, args.robot, task, layout=layout, learned_path=path, seed=args.seed,
                                 where=str(args.program), video=video)
    out = _execute_out(args)
    with write_atomic(out) as tmp:
        report.save(tmp, where=out)
    console.say(_report_summary(report, out))
    return 0


class _nothing:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def _report_summary(report, out) -> str:
    path = (f"; from the learned path RMS {report.path_rms_error_mm:.2f} mm"
            if report.path_rms_error_mm is not None else "")
    return (f"{out}: {'success' if report.success else 'FAILED'} on {report.robot}: object "
            f"{report.object_error_mm:.1f} mm from its target, {report.duration_s:.1f} s\n"
            f"  TCP from the program's path: RMS {report.tcp_rms_error_mm:.2f} mm, max "
            f"{report.tcp_max_error_mm:.2f} mm{path}\n"
            f"  min manipulability {report.min_manipulability:.3f}, min singular value "
            f"{report.min_singular_value:.3f}, joint-limit margin {report.joint_limit_margin_deg:.0f} deg, "
            f"collisions in {report.collision_steps} steps ({report.table_contact_steps} with the table, "
            f"{report.table_max_depth_mm:.1f} mm deep), real-time factor {report.real_time_factor:.0f}")


# prvd run


def _run_arguments(run: argparse.ArgumentParser) -> None:
    run.add_argument("--task", default="pick_place", help="task (default: pick_place)")
    run.add_argument("--demos", type=DEMOS, default=5, help=DEMOS.help("number of demonstrations", 5))
    run.add_argument("--robot", default="ur5e", help="ur5e or puma560 (default: ur5e)")
    run.add_argument("--seed", type=SEED, default=0, help=SEED.help("seed", 0))
    run.add_argument("--out", default="runs/run", help="run folder (default: runs/run)")
    run.add_argument("--width", type=PIXELS, default=640, help=PIXELS.help("image width", 640))
    run.add_argument("--height", type=PIXELS, default=480, help=PIXELS.help("image height", 480))
    run.add_argument("--placement", choices=("default", "singular"), default="default",
                     help="arm base: the default one, or one that brings the path near a singularity")
    run.add_argument("--conditions", default="clean", metavar="NAME|FILE.json",
                     help="imaging conditions of the demonstrations: clean (default), lab, hard or a "
                     "prvd-conditions/1 JSON file (see prvd generate --help)")
    run.add_argument("--layout-seed", type=LAYOUT_SEED, default=None, metavar="N",
                     help=LAYOUT_SEED.help("draw the task's layout from seed N for the demonstrations and "
                                           "the robot", "the nominal layout"))
    run.add_argument("--overwrite", action="store_true", help="replace an existing run folder's results")


def _run(args: argparse.Namespace, console: Console) -> int:
    from .learn import LearnedPath
    from .pipeline import learn_to_folder
    from .program import load_program
    from .program.from_path import program_from_path
    from .program.writer import save_program
    from .robot.execute import execute_program
    from .robot.singular import avoid_singularities
    from .sim.generate import generate_demos
    from .sim.stereo import StereoRigSpec
    from .world import robot_base
    from .world.tasks import recorded_layout

    out = Path(args.out)
    base = robot_base(args.robot, args.placement)
    stages = {}
    t0 = time.perf_counter()
    paths = generate_demos(args.task, demos=args.demos, seed=args.seed, out=out / "demos",
                           overwrite=args.overwrite, rig=StereoRigSpec(width=args.width, height=args.height),
                           progress=not console.quiet, layout_seed=args.layout_seed,
                           conditions=args.conditions)
    stages["generate"] = time.perf_counter() - t0
    # The robot executes in the layout the demonstrations were shown in (they all share it).
    _, layout = recorded_layout(json.loads((paths[0] / "meta.json").read_text()), str(paths[0] / "meta.json"))
    t0 = time.perf_counter()
    summary, learned = learn_to_folder(out / "demos", out / "learn", tracks="vision",
                                       overwrite=args.overwrite, progress=not console.quiet)
    stages["track + learn"] = time.perf_counter() - t0
    program_path = out / "learn" / "program.prvd"
    t0 = time.perf_counter()
    program = load_program(program_path)
    with write_atomic(out / "execution.mp4") as video:
        report = execute_program(program, args.robot, args.task, base=base, layout=layout,
                                 learned_path=LearnedPath.load(out / "learn" / "path.npz"),
                                 seed=args.seed, where=str(program_path), video=video)
    stages["execute"] = time.perf_counter() - t0
    doc = report.to_json()
    # The paper's singularity-aware path: inside the bundle, away from the arm's singularities.
    t0 = time.perf_counter()
    aware_path, before, after = avoid_singularities(learned, args.robot, base)
    aware_program, _ = program_from_path(aware_path, learned.segmentation, name=program.name)
    aware_program_path = out / "learn" / "program_singularity_aware.prvd"
    save_program(aware_program, aware_program_path)
    with write_atomic(out / "learn" / "path_singularity_aware.npz") as tmp:
        aware_path.save(tmp)
    aware = execute_program(aware_program, args.robot, args.task, base=base, layout=layout,
                            learned_path=aware_path, seed=args.seed, where=str(aware_program_path))
    stages["singularity-aware path + execute"] = time.perf_counter() - t0
    doc["learned_path_min_singular_value"] = before.min_sigma
    doc["singularity_aware"] = dict(aware.to_json(), path_min_singular_value=after.min_sigma)
    with write_atomic(out / "report.json") as tmp:
        tmp.write_text(dumps(doc, str(out / "report.json"), "report"))
    console.say(summary)
    console.say(_report_summary(report, out / "report.json"))
    console.say(f"  singularity-aware path inside the bundle: min singular value along the path "
                f"{before.min_sigma:.3f} -> {after.min_sigma:.3f}; executed "
                f"{'success' if aware.success else 'FAILED'}, object {aware.object_error_mm:.1f} mm, "
                f"min singular value {aware.min_singular_value:.3f}")
    console.say("  stage wall times: " + ", ".join(f"{k} {v:.1f} s" for k, v in stages.items()))
    return 0 if report.success else 1


def _conditions_file(args: argparse.Namespace) -> list[str]:
    """The conditions file a command reads, if ``--conditions`` names one."""
    return [args.conditions] if args.conditions.lower().endswith(".json") else []


def _learn_inputs(args: argparse.Namespace) -> list[Path]:
    """The demo set and the files of its demo dirs, which ``prvd learn`` reads."""
    from .demo import demo_dirs

    return [Path(args.demos), *(f for d in demo_dirs(args.demos) for f in _demo_files(d))]


def _tasks_text() -> str:
    from .world import TASKS

    return ", ".join(f"{name} ({t.description})" for name, t in TASKS.items())


def commands() -> list[Command]:
    """Every ``prvd`` subcommand, in the order ``prvd --help`` lists them."""
    from .program.cli import program_commands

    return [
        Command(
            "generate", "simulate and render a set of demonstrations",
            "Simulate a person demonstrating a task several times with a marker glove before a stereo "
            "rig, and write a folder of prvd-demo/1 demo dirs: both views, rig.json, markers.json, "
            f"truth.npz and per-pixel marker masks. Tasks: {_tasks_text()}.",
            _generate_arguments, _generate,
            inputs=lambda a: _conditions_file(a), outputs=lambda a: [OutputFolder(Path(a.out), a.overwrite)],
        ),
        Command(
            "track", "find and track the markers of a demo dir in stereo",
            "Segment the glove markers by colour clustering, track each with an iterated EKF on stereo "
            "pixel measurements through predicted search windows, and write tracks.npz and tracks.csv. "
            "Works on any prvd-demo/1 demo dir (PNG or video views, any calibrated rig). Where "
            "truth.npz exists, prints the 3-D error and the oracle floor. A marker whose colour "
            "(markers.json) no frame shows is refused (exit 2). --video writes an overlay video "
            "of the tracker's work.",
            _track_arguments, _track,
            inputs=lambda a: _demo_files(a.demo),
            outputs=_track_outputs,
        ),
        Command(
            "compare-clustering", "score the colour clustering methods against truth masks",
            "Fit each clustering method on the same pixels of each demo's first stereo pair and score "
            "its segmentation of evenly spread frames against the truth masks: per method and marker, "
            "pixel precision, recall, F1, IoU, centroid error in px and time per frame. scikit-learn's "
            "GaussianMixture, with the same clusters and initial centres, is the outside baseline. Demos "
            "are grouped by the imaging conditions their meta.json records (clean when none); each "
            "condition gets a table, clustering_<condition>.csv, and a figure, clustering_<condition>.png "
            "(a frame beside each method's segmentation, like the paper's Fig. 4).",
            _compare_arguments, _compare, quiet=False,
            inputs=lambda a: a.demos, outputs=_compare_outputs,
        ),
        Command(
            "learn", "learn one optimal path and a robot program from a demo set",
            "Build the trajectory bundle of the demonstrations, fit the optimal smooth path inside it "
            "(the vector smoothing spline of eq. 1, lambda by GCV), cut it into sub-tasks from its "
            "velocity profile and write the robot program. Writes program.prvd, path.npz, bundle.npz, "
            "segments.json, learn.json, bundle.png and speed.png into --out.",
            _learn_arguments, _learn,
            inputs=_learn_inputs, outputs=lambda a: [OutputFolder(Path(a.out), a.overwrite)],
        ),
        Command(
            "execute", "run a program on a simulated arm and score it",
            "Run a .prvd program on a simulated 6-DOF arm in MuJoCo physics: mink IK, toppra and ruckig "
            "timing, position servos, a two-finger gripper that holds the object by friction. Writes "
            "report.json (accuracy, singularities, joint-limit margins, collisions, object pose error, "
            "success) and prints a summary.",
            _execute_arguments, _execute,
            inputs=lambda a: [a.program, a.path, *(_demo_files(a.demo) if a.demo else [])],
            outputs=lambda a: [OutputFile(_execute_out(a), (".json",), "--out", "report (JSON)"),
                               a.video and OutputFile(Path(a.video), (".mp4",), "--video", "video")],
        ),
        Command(
            "run", "generate, track, learn, execute and score, end to end",
            "The whole pipeline: generate demonstrations, track them with vision, learn the program, "
            "execute it on the arm and score it. Writes OUT/demos, OUT/learn (program, path, bundle, "
            "figures, tracks), OUT/report.json and OUT/execution.mp4. Exits 1 if the task failed.",
            _run_arguments, _run,
            inputs=lambda a: _conditions_file(a), outputs=lambda a: [OutputFolder(Path(a.out), a.overwrite)],
        ),
        *program_commands(),
    ]


def build_parser() -> argparse.ArgumentParser:
    """The ``prvd`` argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="prvd",
        description="Programming a robot by visual demonstration: generate stereo demonstrations "
        "of a marker-gloved hand with exact ground truth, track the markers, learn one optimal path "
        "and a robot program from them, and run the program on a simulated arm. `prvd run` does it "
        "all; `prvd COMMAND --help` explains each step.",
    )
    parser.add_argument("--version", action="version", version=f"prvd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    add_commands(sub, commands())
    return parser


def main(argv: list[str] | None = None) -> int:
    """Runs ``prvd`` on ``argv``; returns the exit status (2 for a usage error, which argparse
    reports as ``prvd CMD: error: ...``; 0 after ``--help`` or ``--version``)."""
    try:
        args, extra = build_parser().parse_known_args(argv)
        if extra:  # reported by the subcommand's parser: "prvd CMD: error: ...", as every other error
            args._parser.error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # argparse exits; the status is the result, as for a command
        return exc.code if isinstance(exc.code, int) else 2
    return run_command(args._command, args)


if __name__ == "__main__":
    sys.exit(main())
