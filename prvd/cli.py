"""The ``prvd`` command."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from . import __version__
from .errors import PrvdError


def _generate(args: argparse.Namespace) -> int:
    from .sim.generate import generate_demos
    from .sim.stereo import StereoRigSpec

    rig = StereoRigSpec(
        width=args.width, height=args.height, fovy_deg=args.fovy, baseline=args.baseline,
        vergence_deg=args.vergence,
    )
    start = time.perf_counter()
    paths = generate_demos(
        args.task, demos=args.demos, seed=args.seed, out=args.out, rig=rig, fps=args.fps,
        video=args.video, overwrite=args.overwrite, progress=not args.quiet,
    )
    wall = time.perf_counter() - start
    if not args.quiet:
        import json

        frames = 0
        for p in paths:
            meta = json.loads((p / "meta.json").read_text())
            frames += meta["frames"]
            err_mm = 1e3 * meta["placement_error_m"]
            print(f"{p}: {meta['frames']} frames, {meta['duration_s']:.2f} s, "
                  f"object {err_mm:.1f} mm from its target")
        print(f"{len(paths)} demos, {frames} stereo frames in {wall:.1f} s "
              f"({frames / wall:.1f} stereo frames/s)")
    return 0


def _track(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .demo import DemoReader
    from .tracks import STATUS_NAMES
    from .vision.evaluate import oracle_floor, track_error
    from .vision.tracker import TrackerConfig, track_demo

    demo = DemoReader(args.demo)
    out = Path(args.out) if args.out else demo.path / "tracks.npz"
    n_markers = len(demo.markers)
    if args.clusters is not None and args.clusters <= n_markers:
        raise PrvdError(f"--clusters must exceed the {n_markers} markers (one cluster each plus "
                        f"background), got {args.clusters}")
    background = args.clusters - n_markers if args.clusters is not None else TrackerConfig.n_background
    config = TrackerConfig(method=args.method, model=args.model, full_frame=args.full_frame,
                           n_background=background, order=args.order)
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=demo.n_frames, unit="frame", desc=f"track {demo.path.name}", dynamic_ncols=True)
    start = time.perf_counter()
    try:
        tracks = track_demo(demo, config, on_frame=(lambda k, n: bar.update(1)) if bar else None)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    out.parent.mkdir(parents=True, exist_ok=True)
    tracks.save(out)
    if args.quiet:
        return 0
    F = len(tracks.time)
    print(f"{out} (+ .csv): {F} frames, {F / wall:.1f} stereo frames/s, method {args.method}")
    for m, name in enumerate(tracks.marker_names):
        counts = np.bincount(tracks.status[:, m], minlength=4)
        print(f"  {name:8s} " + ", ".join(f"{STATUS_NAMES[s]} {counts[s]}" for s in range(4)))
    if demo.has_truth:
        truth = demo.truth()
        err = track_error(tracks, truth)
        floor = oracle_floor(demo)
        ratio = err.rms_mm / floor.rms_mm if floor.rms_mm > 0 else float("nan")
        print(f"3-D error against truth (measured frames): RMS {err.rms_mm:.2f} mm, "
              f"max {err.max_mm:.2f} mm over {err.n} samples")
        print(f"oracle floor (truth-mask centroids triangulated): RMS {floor.rms_mm:.2f} mm, "
              f"max {floor.max_mm:.2f} mm; tracker / floor = {ratio:.2f}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .demo import demo_dirs
    from .vision.compare import compare_clustering, format_table, save_figure, write_scores_csv

    dirs = [d for arg in args.demos for d in demo_dirs(arg)]
    methods = args.methods.split(",")
    scores, figure = compare_clustering(dirs, methods=methods, frames_per_demo=args.frames)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_scores_csv(scores, out / "clustering.csv")
    save_figure(figure, methods, out / "clustering.png")
    print(format_table(scores))
    print(f"wrote {out / 'clustering.csv'} and {out / 'clustering.png'}")
    return 0


def _learn(args: argparse.Namespace) -> int:
    from .pipeline import learn_to_folder

    summary, _ = learn_to_folder(args.demos, args.out, tracks=args.tracks, tolerance=args.tolerance,
                                 lam=args.lam, overwrite=args.overwrite, progress=not args.quiet)
    if not args.quiet:
        print(summary)
    return 0


def _execute(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .learn import LearnedPath
    from .program import load_program
    from .robot.execute import execute_program

    program = load_program(args.program)
    path = LearnedPath.load(args.path) if args.path else None
    report = execute_program(program, args.robot, args.task, learned_path=path, seed=args.seed,
                             where=str(args.program), video=args.video)
    out = Path(args.out) if args.out else Path(args.program).with_name("report.json")
    report.save(out)
    if not args.quiet:
        print(_report_summary(report, out))
    return 0


def _report_summary(report, out) -> str:
    path = (f"; from the learned path RMS {report.path_rms_error_mm:.2f} mm"
            if report.path_rms_error_mm is not None else "")
    return (f"{out}: {'success' if report.success else 'FAILED'} on {report.robot}: object "
            f"{report.object_error_mm:.1f} mm from its target, {report.duration_s:.1f} s\n"
            f"  TCP from the program's path: RMS {report.tcp_rms_error_mm:.2f} mm, max "
            f"{report.tcp_max_error_mm:.2f} mm{path}\n"
            f"  min manipulability {report.min_manipulability:.3f}, min singular value "
            f"{report.min_singular_value:.3f}, joint-limit margin {report.joint_limit_margin_deg:.0f} deg, "
            f"real-time factor {report.real_time_factor:.0f}")


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .learn import LearnedPath
    from .pipeline import learn_to_folder
    from .program import load_program
    from .robot.execute import execute_program
    from .sim.generate import generate_demos
    from .sim.stereo import StereoRigSpec

    out = Path(args.out)
    stages = {}
    t0 = time.perf_counter()
    generate_demos(args.task, demos=args.demos, seed=args.seed, out=out / "demos", overwrite=args.overwrite,
                   rig=StereoRigSpec(width=args.width, height=args.height), progress=not args.quiet)
    stages["generate"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    summary, learned = learn_to_folder(out / "demos", out / "learn", tracks="vision",
                                       overwrite=args.overwrite, progress=not args.quiet)
    stages["track + learn"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    from .world import robot_base

    base = robot_base(args.robot, args.placement)
    report = execute_program(load_program(out / "learn" / "program.prvd"), args.robot, args.task,
                             base=base, learned_path=LearnedPath.load(out / "learn" / "path.npz"),
                             seed=args.seed, where=str(out / "learn" / "program.prvd"),
                             video=out / "execution.mp4")
    stages["execute"] = time.perf_counter() - t0
    doc = report.to_json()
    # The paper's singularity-aware path: inside the bundle, away from the arm's singularities.
    from .program.from_path import program_from_path
    from .program.writer import save_program
    from .robot.singular import avoid_singularities

    t0 = time.perf_counter()
    aware_path, before, after = avoid_singularities(learned, args.robot, base)
    aware_program, _ = program_from_path(aware_path, learned.segmentation, name=load_program(
        out / "learn" / "program.prvd").name)
    save_program(aware_program, out / "learn" / "program_singularity_aware.prvd")
    aware_path.save(out / "learn" / "path_singularity_aware.npz")
    aware = execute_program(aware_program, args.robot, args.task, base=base, learned_path=aware_path,
                            seed=args.seed, where=str(out / "learn" / "program_singularity_aware.prvd"))
    stages["singularity-aware path + execute"] = time.perf_counter() - t0
    doc["learned_path_min_singular_value"] = before.min_sigma
    doc["singularity_aware"] = dict(aware.to_json(), path_min_singular_value=after.min_sigma)
    import json

    (out / "report.json").write_text(json.dumps(doc, indent=2) + "\n")
    if not args.quiet:
        print(summary)
        print(_report_summary(report, out / "report.json"))
        print(f"  singularity-aware path inside the bundle: min singular value along the path "
              f"{before.min_sigma:.3f} -> {after.min_sigma:.3f}; executed "
              f"{'success' if aware.success else 'FAILED'}, object {aware.object_error_mm:.1f} mm, "
              f"min singular value {aware.min_singular_value:.3f}")
        print("  stage wall times: " + ", ".join(f"{k} {v:.1f} s" for k, v in stages.items()))
    return 0 if report.success else 1


def build_parser() -> argparse.ArgumentParser:
    from .sim.stereo import StereoRigSpec
    from .world import TASKS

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

    tasks = ", ".join(f"{name} ({t.description})" for name, t in TASKS.items())
    gen = sub.add_parser(
        "generate",
        help="simulate and render a set of demonstrations",
        description="Simulate a person demonstrating a task several times with a marker glove "
        "before a stereo rig, and write a folder of prvd-demo/1 demo dirs: both views, rig.json, "
        "markers.json, truth.npz and per-pixel marker masks. "
        f"Tasks: {tasks}.",
    )
    gen.add_argument("--task", default="pick_place", help="task to demonstrate (default: pick_place)")
    gen.add_argument("--demos", type=int, default=5, help="number of demonstrations (default: 5)")
    gen.add_argument("--seed", type=int, default=0, help="seed of the set; demo i uses seed*1000+i")
    gen.add_argument("--out", required=True, help="folder of the demo set to write")
    gen.add_argument("--overwrite", action="store_true",
                     help="replace the demo dirs of a non-empty --out")
    gen.add_argument("--video", choices=("png", "mp4"), default="png",
                     help="views as PNG frames (lossless, default) or one mp4 per camera")
    d = StereoRigSpec()
    gen.add_argument("--fps", type=float, default=30.0, help="frame rate in Hz (default: 30)")
    gen.add_argument("--width", type=int, default=d.width, help=f"image width in px (default: {d.width})")
    gen.add_argument("--height", type=int, default=d.height,
                     help=f"image height in px (default: {d.height})")
    gen.add_argument("--fovy", type=float, default=d.fovy_deg,
                     help=f"vertical field of view in degrees (default: {d.fovy_deg:g})")
    gen.add_argument("--baseline", type=float, default=d.baseline,
                     help=f"distance between the cameras in m (default: {d.baseline:g})")
    gen.add_argument("--vergence", type=float, default=None,
                     help="angle between the optical axes in degrees (default: converge on the "
                     "workspace centre; 0 for parallel cameras)")
    gen.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    gen.set_defaults(func=_generate)

    trk = sub.add_parser(
        "track",
        help="find and track the markers of a demo dir in stereo",
        description="Segment the glove markers by colour clustering, track each with an iterated "
        "EKF on stereo pixel measurements through predicted search windows, and write tracks.npz "
        "and tracks.csv. Works on any prvd-demo/1 demo dir (PNG or video views, any calibrated "
        "rig). Where truth.npz exists, prints the 3-D error and the oracle floor.",
    )
    trk.add_argument("demo", help="the demo dir")
    trk.add_argument("--method", choices=("hos", "mahalanobis", "euclidean"), default="hos",
                     help="colour clustering (default: hos, the paper's eq. 2)")
    trk.add_argument("--clusters", type=int, default=None,
                     help="colour clusters in all: one per marker plus background ones "
                     "(default: markers + 6)")
    trk.add_argument("--order", type=int, default=4,
                     help="order m of the HOS (Gram-Charlier) expansion, >= 3 (default: 4)")
    trk.add_argument("--model", choices=("cv", "ca"), default="cv",
                     help="IEKF motion model: constant velocity or constant acceleration")
    trk.add_argument("--full-frame", action="store_true",
                     help="segment whole frames every frame instead of predicted windows")
    trk.add_argument("--out", help="tracks file to write (default: DEMO/tracks.npz)")
    trk.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    trk.set_defaults(func=_track)

    cmp_ = sub.add_parser(
        "compare-clustering",
        help="score the colour clustering methods against truth masks",
        description="Fit each clustering method on the same pixels of each demo's first stereo pair "
        "and score its segmentation of evenly spread frames against the truth masks: per method "
        "and marker, pixel precision, recall, F1, IoU, centroid error in px and time per frame. "
        "scikit-learn's GaussianMixture is the outside baseline. Writes clustering.csv and "
        "clustering.png (a frame beside each method's segmentation, like the paper's Fig. 4).",
    )
    cmp_.add_argument("demos", nargs="+", help="demo dirs or demo sets (synthetic, with masks)")
    cmp_.add_argument("--methods", default="hos,mahalanobis,euclidean,sklearn-gmm",
                      help="comma-separated methods (default: all three and sklearn-gmm)")
    cmp_.add_argument("--frames", type=int, default=6, help="frames per demo (default: 6)")
    cmp_.add_argument("--out", default=".", help="folder for clustering.csv and clustering.png")
    cmp_.set_defaults(func=_compare)

    lrn = sub.add_parser(
        "learn",
        help="learn one optimal path and a robot program from a demo set",
        description="Build the trajectory bundle of the demonstrations, fit the optimal smooth path "
        "inside it (the vector smoothing spline of eq. 1, lambda by GCV), cut it into sub-tasks from "
        "its velocity profile and write the robot program. Writes program.prvd, path.npz, bundle.npz, "
        "segments.json, bundle.png and speed.png into --out.",
    )
    lrn.add_argument("demos", help="a demo set (folder of demo dirs) or one demo dir")
    lrn.add_argument("--tracks", choices=("truth", "vision"), default="truth",
                     help="marker trajectories from truth.npz or from the vision tracker (a demo's "
                     "tracks.npz if it has one, else tracked now)")
    lrn.add_argument("--out", required=True, help="folder to write the results into")
    lrn.add_argument("--tolerance", type=float, default=0.003,
                     help="largest path deviation of a MOVES or CURVE in m (default: 0.003)")
    lrn.add_argument("--lam", type=float, default=None,
                     help="smoothing parameter of eq. 1 for the position (default: by GCV)")
    lrn.add_argument("--overwrite", action="store_true", help="replace the results in a non-empty --out")
    lrn.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    lrn.set_defaults(func=_learn)

    exe = sub.add_parser(
        "execute",
        help="run a program on a simulated arm and score it",
        description="Run a .prvd program on a simulated 6-DOF arm in MuJoCo physics: mink IK, toppra "
        "and ruckig timing, position servos, a two-finger gripper that holds the object by friction. "
        "Writes report.json (accuracy, singularities, joint-limit margins, collisions, object pose error, "
        "success) and prints a summary.",
    )
    exe.add_argument("program", help="the .prvd program")
    exe.add_argument("--robot", default="ur5e", help="ur5e or puma560 (default: ur5e)")
    exe.add_argument("--task", default="pick_place",
                     help="task whose workcell to run in (default: pick_place)")
    exe.add_argument("--path", help="a learned path.npz to score the execution against")
    exe.add_argument("--out", help="report file (default: report.json next to the program)")
    exe.add_argument("--seed", type=int, default=0, help="seed of the servo noise")
    exe.add_argument("--video", help="an mp4 file to film the execution into (left rig camera, 640x480)")
    exe.add_argument("-q", "--quiet", action="store_true", help="no summary")
    exe.set_defaults(func=_execute)

    run = sub.add_parser(
        "run",
        help="generate, track, learn, execute and score, end to end",
        description="The whole pipeline: generate demonstrations, track them with vision, learn the "
        "program, execute it on the arm and score it. Writes OUT/demos, OUT/learn (program, path, bundle, "
        "figures, tracks), OUT/report.json and OUT/execution.mp4. Exits 1 if the task failed.",
    )
    run.add_argument("--task", default="pick_place", help="task (default: pick_place)")
    run.add_argument("--demos", type=int, default=5, help="number of demonstrations (default: 5)")
    run.add_argument("--robot", default="ur5e", help="ur5e or puma560 (default: ur5e)")
    run.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    run.add_argument("--out", default="runs/run", help="run folder (default: runs/run)")
    run.add_argument("--width", type=int, default=640, help="image width in px (default: 640)")
    run.add_argument("--height", type=int, default=480, help="image height in px (default: 480)")
    run.add_argument("--placement", choices=("default", "singular"), default="default",
                     help="arm base: the default one, or one that brings the path near a singularity")
    run.add_argument("--overwrite", action="store_true", help="replace an existing run folder's results")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bars or summary")
    run.set_defaults(func=_run)

    from .program.cli import add_subcommands

    add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except PrvdError as exc:
        print(f"prvd {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"prvd {args.command}: interrupted; no partial demo was kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
