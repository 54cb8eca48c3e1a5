"""Stages tied together: ``prvd learn`` from a demo set to a program and its figures.

This is the one place that runs the vision stage on demand: learning reads tracks only.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from . import __version__
from .command import OutputFolder, check_folder, forget_outputs, record_outputs
from .demo import DemoReader, demo_dirs
from .errors import DatasetError, UnknownNameError
from .learn.effector import EffectorTrajectory
from .learn.pipeline import effector_from_demo, learn, orientation_error
from .learn.plots import plot_bundles, plot_speed_profile
from .program.from_path import check_tolerance, program_from_path
from .program.writer import save_program
from .schema import dumps

TRACK_SOURCES = ("truth", "vision")


def load_effectors(
    demo_dirs: Sequence[str | Path],
    source: str = "truth",
    tracks_dir: str | Path | None = None,
    on_demo: Callable[[int, int], None] | None = None,
) -> tuple[list[EffectorTrajectory], dict[str, list[np.ndarray]]]:
    """Gripper trajectories of demo dirs, and the grip markers' paths for their bundles.

    Args:
        demo_dirs: The demo dirs.
        source: "truth" (``truth.npz``) or "vision" (tracks; a demo's ``tracks.npz`` if it
            has one, else tracked now with the default tracker).
        tracks_dir: Where to write tracks made now (``<name>.npz``); not written when None.
        on_demo: Called with (demos done, demos in all) after each demo.
    """
    if source not in TRACK_SOURCES:
        raise UnknownNameError("tracks source", source, TRACK_SOURCES)
    effectors: list[EffectorTrajectory] = []
    features: dict[str, list[np.ndarray]] = {}
    first: tuple[Path, list[str]] | None = None
    for n, d in enumerate(demo_dirs):
        demo = DemoReader(d)
        tracks = None
        if source == "vision":
            tracks = _tracks_of(demo, tracks_dir)
        effector, paths = effector_from_demo(demo, tracks)
        # The grip markers' bundles pair each demo's path by name: every demo must grip with the same.
        if first is None:
            first = (demo.path, list(paths))
        elif list(paths) != first[1]:
            raise DatasetError(f"{demo.path / 'markers.json'}: grip.markers: {', '.join(paths)}; expected "
                               f"those of {first[0]}, {', '.join(first[1])}: the demos of one learned path "
                               "are of one glove")
        effectors.append(effector)
        for name, p in paths.items():
            features.setdefault(name, []).append(p)
        if on_demo:
            on_demo(n, len(demo_dirs))
    return effectors, features


def _tracks_of(demo: DemoReader, tracks_dir: str | Path | None):
    from .tracks import Tracks

    existing = demo.path / "tracks.npz"
    if existing.is_file():
        tracks = Tracks.load(existing)
        tracks.check_demo(demo.markers.names, demo.n_frames, str(existing), fps=demo.fps)
        return tracks
    from .vision import track_demo

    tracks = track_demo(demo)
    if tracks_dir is not None:
        Path(tracks_dir).mkdir(parents=True, exist_ok=True)
        tracks.save(Path(tracks_dir) / f"{demo.path.name}.npz")
    return tracks


LEARN_OUTPUTS = ("program.prvd", "path.npz", "bundle.npz", "segments.json", "learn.json",
                 "bundle.png", "speed.png", "tracks")


def learn_to_folder(
    demos: str | Path,
    out: str | Path,
    *,
    tracks: str = "truth",
    tolerance: float = 0.003,
    lam: float | None = None,
    overwrite: bool = False,
    progress: bool = False,
    mixed_tasks: bool = False,
) -> tuple[str, object]:
    """Learns from a demo set and writes the results into ``out``; returns a summary and the
    :class:`prvd.learn.pipeline.Learned` result.

    Outputs: ``program.prvd``, ``path.npz`` (``time``, ``position``, ``quat``, ``aperture``),
    ``bundle.npz`` (the TCP's trajectory bundle), ``segments.json`` (break points, nodes,
    gripper events, labelled segments), ``learn.json`` (inputs, λ, the program's deviation
    from the path), ``bundle.png`` and ``speed.png``; with vision tracks, ``tracks/``.
    Everything is written to a hidden folder next to ``out`` and moved in when complete.

    Args:
        demos: A demo set (folder of demo dirs) or one demo dir.
        out: The folder to write into.
        tracks: ``"truth"`` (truth.npz) or ``"vision"`` (tracks.npz, tracked now if missing).
        tolerance: Largest path deviation of a MOVES or CURVE in [m], in [1e-5, 0.1].
        lam: Smoothing parameter of eq. 1 for the position; by GCV when None.
        overwrite: Replace the results of a non-empty ``out``.
        progress: Show a progress bar.
        mixed_tasks: Learn from demos of different tasks (their meta.json's ``task``) as one;
            refused otherwise, since one path through two tasks' motions is neither's.

    Raises:
        ProgramValueError: ``tolerance`` out of its range (before any work).
        DatasetError: The demos show more than one task and ``mixed_tasks`` is False.
    """
    out = Path(out)
    dirs = demo_dirs(demos)
    check_tolerance(tolerance)
    if not mixed_tasks:
        _check_one_task(dirs)
    check_folder("learn", OutputFolder(out, overwrite))  # only what prvd wrote may be replaced
    start = time.perf_counter()
    tmp = out.parent / f".{out.name}.partial"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(dirs), unit="demo", desc=f"learn ({tracks})", dynamic_ncols=True)
        try:
            effectors, features = load_effectors(
                dirs, tracks, tracks_dir=tmp / "tracks" if tracks == "vision" else None,
                on_demo=(lambda k, n: bar.update(1)) if bar else None)
        finally:
            if bar is not None:
                bar.close()
        unusable = _unusable_frames(dirs, tracks, tmp / "tracks")
        learned = learn(effectors, features, lam=lam)
        name = _program_name(dirs[0])
        program, report = program_from_path(learned.path, learned.segmentation, name=name,
                                            tolerance=tolerance)
        save_program(program, tmp / "program.prvd")
        learned.path.save(tmp / "path.npz")
        learned.bundle.save(tmp / "bundle.npz")
        (tmp / "segments.json").write_text(dumps(learned.segmentation.to_json(), str(out / "segments.json")))
        summary = {
            "demos": [str(d) for d in dirs],
            "tracks": tracks,
            "reference_demo": str(dirs[learned.alignment.reference]),
            "duration_s": learned.reference_duration,
            "lambda_position": learned.splines["position"].lam,
            "effective_dof_position": learned.splines["position"].effective_dof,
            "bundle_volume_cm3": 1e6 * learned.bundle.volume,
            "unusable_frames": unusable,
            "orientation_against_truth": _orientation_against_truth(learned, dirs),
            "program": report.to_json(),
            "wall_time_s": time.perf_counter() - start,
            "generator": f"prvd {__version__}",
        }
        (tmp / "learn.json").write_text(dumps(summary, str(out / "learn.json"), "learn"))
        plot_bundles(learned, tmp / "bundle.png")
        plot_speed_profile(learned, tmp / "speed.png")
        written = sorted(p.name for p in tmp.iterdir())
        if out.exists():
            # check_folder made sure that every entry here is prvd's. Each new file replaces
            # its old version in one rename, so no moment leaves a result missing or half there.
            for name in written:
                if (out / name).is_dir():
                    shutil.rmtree(out / name)
                elif (tmp / name).is_dir() and (out / name).exists():
                    (out / name).unlink()
                (tmp / name).replace(out / name)
            tmp.rmdir()
            stale = [out / e for e in LEARN_OUTPUTS if e not in written and (out / e).exists()]
            for p in stale:
                if p.is_dir():
                    shutil.rmtree(p)
                else:
                    p.unlink()
            forget_outputs(stale)
        else:
            tmp.rename(out)
        record_outputs("learn", [out / name for name in written])
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    text = learned_summary(out, report, dirs, tracks, learned, tolerance, summary["wall_time_s"])
    return text + "\n" + _unusable_text(unusable), learned


def _check_one_task(dirs: Sequence[Path]) -> None:
    """Refuses demos of more than one task, naming the demos of each.

    Raises:
        DatasetError: The demos' meta.json give different tasks.
    """
    by_task: dict[str, list[str]] = {}
    for d in dirs:
        task = DemoReader(d).meta.get("task")
        by_task.setdefault(str(task), []).append(Path(d).name)
    if len(by_task) > 1:
        listing = "; ".join(f"{task}: {', '.join(names)}" for task, names in sorted(by_task.items()))
        raise DatasetError(f"the demos show {len(by_task)} tasks ({listing}); one learned path through "
                           "different tasks is neither's: learn from the demos of one task, or pass "
                           "--mixed-tasks to merge them anyway")


def _unusable_frames(dirs: Sequence[Path], source: str, tracks_dir: Path) -> dict:
    """Per demo, the frames learning could not use: the grip's markers or the wrist had no
    estimate (lost by the tracker), so the gripper's pose there is interpolated. A count and
    [first, last] runs of frame indices; ``learn.json``'s ``unusable_frames``."""
    from .learn.effector import effector_from_tracks, effector_from_truth
    from .markers import Grip
    from .tracks import Tracks

    out = {}
    for d in dirs:
        demo = DemoReader(d)
        grip = demo.markers.grip or Grip()
        if source == "vision":
            own = demo.path / "tracks.npz"
            t = Tracks.load(own if own.is_file() else tracks_dir / f"{demo.path.name}.npz")
            valid = effector_from_tracks(t, where=str(demo.path), grip=grip).valid
        else:
            valid = effector_from_truth(demo.truth(), where=str(demo.path), grip=grip).valid
        bad = np.flatnonzero(~np.asarray(valid, bool))
        runs = np.split(bad, np.flatnonzero(np.diff(bad) > 1) + 1) if bad.size else []
        out[demo.path.name] = {"frames": int(len(valid)), "unusable": int(bad.size),
                               "runs": [[int(r[0]), int(r[-1])] for r in runs]}
    return out


def _unusable_text(unusable: dict) -> str:
    bad = {name: u for name, u in unusable.items() if u["unusable"]}
    if not bad:
        return "  unusable frames: none (every frame had the grip's markers and the wrist)"
    parts = []
    for name, u in bad.items():
        runs = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in u["runs"][:6])
        more = ", ..." if len(u["runs"]) > 6 else ""
        parts.append(f"{name} {u['unusable']} of {u['frames']} ({runs}{more})")
    return "  unusable frames (a grip marker or the wrist lost; interpolated over): " + "; ".join(parts)


def _orientation_against_truth(learned, dirs: Sequence[Path]) -> dict | None:
    """``learn.json``'s orientation error against the truth hand pose (None without truth)."""
    hand = []
    for d in dirs:
        demo = DemoReader(d)
        truth = demo.truth() if demo.has_truth else None
        hand.append((truth["time"], truth["wrist"][:, 3:]) if truth is not None else None)
    error = orientation_error(learned, hand)
    return None if error is None else error.to_json()


def learned_summary(out, report, dirs, tracks, learned, tolerance, wall) -> str:
    labels = " → ".join(s.label for s in learned.segmentation.segments)
    return (f"{out}: {report.commands} commands from {len(dirs)} demos ({tracks}); "
            f"path {learned.reference_duration:.2f} s, λ = {learned.splines['position'].lam:.3g}\n"
            f"  sub-tasks: {labels}\n"
            f"  program vs smoothed path: max {1e3 * report.max_deviation:.2f} mm, "
            f"RMS {1e3 * report.rms_deviation:.2f} mm (tolerance {1e3 * tolerance:.1f} mm; "
            f"{report.free_motions} free MOVE segments)\n"
            f"  took {wall:.1f} s")


def _program_name(demo: Path) -> str | None:
    meta = demo / "meta.json"
    if meta.is_file():
        task = json.loads(meta.read_text()).get("task")
        if isinstance(task, str) and task.replace("_", "").isalnum() and not task[0].isdigit():
            return task
    return None
