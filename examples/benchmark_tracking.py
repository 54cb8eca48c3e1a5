"""Benchmark marker tracking: accuracy against the targets per imaging condition, tracking speed
(windowed and full-frame, decoding included), and HOS clustering against scikit-learn's KMeans,
every ratio measured in one run.

Pins itself to one core. For each imaging condition the generator offers (``clean``, and
``lab`` and ``hard`` where ``prvd generate --conditions`` exists) it generates one 640x480,
30 fps demo of each task of the default set (or reuses them from ``--cache``), tracks them and
scores the tracks against truth: 3-D RMS and max error over the measured frames, the oracle
floor, coverage (frames measured in both views among those where both views show at least
half of the marker) and false two-view measurements (status "both" where a view does not show
the marker), each against the target. Then, on the first demo of each condition: stereo frames
per second of windowed and full-frame tracking and of PNG decoding alone (from the process's
CPU time, with the wall-clock rate and the load average beside it: on a shared machine other
jobs stretch the wall clock, much less the CPU time of a pinned process), and the fit of the
colour clustering on 20 000 pixels of the first frame plus the classification of the frame,
HOS (c = 11) against KMeans, and the marker F1 against the truth masks of the tracker's
segmentation with HOS as it runs (polynomial form, colour bins, tolerance) and with HOS exact
(eq. 2 per pixel, distinct colours only, exact fixed point).
"""

import argparse
import inspect
import os
import time
from pathlib import Path

import numpy as np

from prvd.demo import DemoReader
from prvd.sim import generate_demo
from prvd.vision import TrackerConfig, track_demo, truth_report
from prvd.vision.clustering import HOSClustering
from prvd.vision.colour_model import MarkerColourModel
from prvd.world import TASKS

# The targets of issue 10 per condition: (RMS [mm] or None, RMS over oracle or None,
# max [mm], coverage, false two-view measurements).
TARGETS = {
    "clean": (None, 1.3, 10.0, 0.98, 0),
    "lab": (2.0, 1.3, 15.0, 0.95, 0),
    "hard": (3.0, None, 15.0, 0.90, 0),
}


def _conditions_available() -> list[str]:
    if "conditions" not in inspect.signature(generate_demo).parameters:
        return ["clean"]
    from prvd.sim.conditions import PRESETS

    return [c for c in TARGETS if c in PRESETS]


def _demo(cache: Path, condition: str, task: str, seed: int) -> Path:
    path = cache / condition / f"{task}_{seed}"
    if not (path / "meta.json").is_file():
        extra = {"conditions": condition} if condition != "clean" else {}
        generate_demo(task, seed, path, overwrite=True, **extra)
    return path


def _pooled(reports) -> dict:
    """Error, coverage and false measurements pooled over demos (sample-weighted)."""
    n = sum(r.error.n for r in reports)
    rms = float(np.sqrt(sum(r.error.rms_mm**2 * r.error.n for r in reports) / n)) if n else float("nan")
    on = sum(r.oracle.n for r in reports)
    oracle = (float(np.sqrt(sum(r.oracle.rms_mm**2 * r.oracle.n for r in reports) / on)) if on
              else float("nan"))
    views = sum(r.in_view for r in reports)
    return {
        "rms": rms, "oracle": oracle, "max": max(r.error.max_mm for r in reports),
        "coverage": sum(r.coverage * r.in_view for r in reports) / views if views else float("nan"),
        "false": sum(r.false_two_view for r in reports),
    }


def _verdict(ok: bool) -> str:
    return "ok  " if ok else "MISS"


def _accuracy(condition: str, dirs: list[Path]) -> list[str]:
    reports = []
    lines = [f"{condition}: {len(dirs)} demos ({', '.join(d.name for d in dirs)})"]
    for d in dirs:
        demo = DemoReader(d)
        r = truth_report(track_demo(demo), demo)
        reports.append(r)
        lines.append(f"  {d.name:14s} RMS {r.error.rms_mm:6.2f} mm (oracle {r.oracle.rms_mm:.2f}), "
                     f"max {r.error.max_mm:6.2f} mm, coverage {r.coverage:.3f}, "
                     f"false two-view {r.false_two_view}")
    p = _pooled(reports)
    rms_t, ratio_t, max_t, cov_t, false_t = TARGETS[condition]
    ratio = p["rms"] / p["oracle"]
    lines.append(f"  all: RMS {p['rms']:.2f} mm = {ratio:.2f} x oracle {p['oracle']:.2f} mm, "
                 f"max {p['max']:.2f} mm, coverage {p['coverage']:.3f}, false two-view {p['false']}")
    checks = []
    if rms_t is not None:
        checks.append(f"RMS <= {rms_t} mm: {_verdict(p['rms'] <= rms_t)}")
    if ratio_t is not None:
        checks.append(f"RMS <= {ratio_t} x oracle: {_verdict(ratio <= ratio_t)}")
    checks += [f"max <= {max_t} mm: {_verdict(p['max'] <= max_t)}",
               f"coverage >= {cov_t}: {_verdict(p['coverage'] >= cov_t)}",
               f"false two-view = {false_t}: {_verdict(p['false'] <= false_t)}"]
    lines.append("  targets: " + "; ".join(checks))
    return lines


def _timed(run) -> tuple[float, float]:
    """(CPU, wall) seconds of ``run()``: the CPU time is this process's work on its one core,
    which other jobs on a shared machine slow down far less than the wall clock."""
    cpu, wall = time.process_time(), time.perf_counter()
    run()
    return time.process_time() - cpu, time.perf_counter() - wall


def _speed(path: Path, method: str) -> list[str]:
    demo = DemoReader(path)
    n = demo.n_frames

    def decode_all():
        for _ in zip(*(demo.frames(c) for c in demo.cameras[:2])):
            pass

    decode_all()  # files in the page cache for every run alike
    load = os.getloadavg()[0]
    decode = _timed(decode_all)
    runs = {label: _timed(lambda cfg=cfg: track_demo(demo, cfg))
            for label, cfg in (("windowed", TrackerConfig(method=method)),
                               ("full frame", TrackerConfig(method=method, full_frame=True)))}
    load = max(load, os.getloadavg()[0])
    # Per stereo frame [s]: CPU time (the rates below) and wall clock (in brackets).
    win_cpu, win_wall = (t / n for t in runs["windowed"])
    full_cpu, full_wall = (t / n for t in runs["full frame"])
    dec_cpu, dec_wall = (t / n for t in decode)
    windowed, full = win_cpu - dec_cpu, full_cpu - dec_cpu
    return [
        f"  speed on one core, CPU time (wall clock in brackets; load average {load:.1f} on "
        f"{os.cpu_count()} cores):",
        f"  tracking ({method}), decoding included: windowed {1 / win_cpu:.1f} stereo frames/s "
        f"({1 / win_wall:.1f}), full frame {1 / full_cpu:.1f} ({1 / full_wall:.1f}); "
        f"windowed / full-frame = {full_cpu / win_cpu:.1f}x (target >= 100 frames/s: "
        f"{_verdict(1 / win_cpu >= 100)})",
        f"  PNG decoding alone: {1 / dec_cpu:.1f} stereo frames/s ({1 / dec_wall:.1f}), "
        f"{1e3 * dec_cpu:.1f} ms a stereo frame; tracking proper, decoding taken out: windowed "
        f"{1e3 * windowed:.1f} ms, full frame {1e3 * full:.1f} ms a stereo frame, "
        f"{full / windowed:.1f}x (target >= 10x: {_verdict(full >= 10 * windowed)})",
    ]


def _f1(model: MarkerColourModel, demo: DemoReader, frames: dict) -> np.ndarray:
    """Per-marker pixel F1 of a colour model's segmentation (what the tracker sees) on ``frames``."""
    M = len(demo.markers)
    tp, fp, fn = np.zeros(M), np.zeros(M), np.zeros(M)
    for k, views in frames.items():
        for cam, image in zip(demo.cameras[:2], views):
            pred = model.marker_labels(image)
            truth = demo.mask(cam, k)
            for i in range(M):
                p, t = pred == i + 1, truth == i + 1
                tp[i] += np.sum(p & t)
                fp[i] += np.sum(p & ~t)
                fn[i] += np.sum(~p & t)
    return 2 * tp / np.maximum(2 * tp + fp + fn, 1)


def _clustering(path: Path) -> list[str]:
    from sklearn.cluster import KMeans

    demo = DemoReader(path)
    wanted = set(np.linspace(0, demo.n_frames - 1, 4).round().astype(int).tolist()) | {0}
    streams = zip(*(demo.frames(c) for c in demo.cameras[:2]))
    frames = {k: list(v) for k, v in enumerate(streams) if k in wanted}
    frame = frames[0][0]
    pixels = frame.reshape(-1, 3).astype(float)
    sample = pixels[np.random.default_rng(0).choice(len(pixels), 20000, replace=False)]
    c = len(demo.markers) + 6

    def timed(fit_predict, repeats=3):  # CPU time, the best of a few runs: the machine is shared
        return min(_timed(fit_predict)[0] for _ in range(repeats))

    t_km = timed(lambda: KMeans(n_clusters=c, n_init=1, random_state=0).fit(sample).predict(pixels))
    t_hos = timed(lambda: HOSClustering(n_clusters=c).fit(sample).predict(pixels))
    exact = {"fast": False, "tol": 0.0, "bin_levels": 1}
    t_ref = timed(lambda: HOSClustering(n_clusters=c, **exact).fit(sample).predict(pixels), repeats=1)
    lines = [f"  fit on 20k pixels + classify one frame, c = {c}: KMeans {1e3 * t_km:.0f} ms, HOS "
             f"{1e3 * t_hos:.0f} ms ({t_hos / t_km:.1f}x KMeans; target <= 3x: "
             f"{_verdict(t_hos <= 3 * t_km)}); "
             f"eq. 2 per pixel, exact fixed point, no colour bins {1e3 * t_ref:.0f} ms ({t_ref / t_km:.1f}x)"]
    # The same segmentation: the marker colour model with either HOS, scored by F1.
    f1 = {}
    for label, extra in (("HOS", {}), ("exact", exact)):
        def factory(n, seed=0, extra=extra, **kw):
            return HOSClustering(n, seed=seed, **extra, **kw)

        model = MarkerColourModel.fit(frames[0], demo.markers, clusterer_factory=factory)
        f1[label] = _f1(model, demo, frames)
    gap = float(np.max(np.abs(f1["HOS"] - f1["exact"])))
    lines.append(f"  marker F1 against the truth masks ({len(frames)} stereo frames): HOS "
                 f"{np.round(f1['HOS'], 3).tolist()}, exact {np.round(f1['exact'], 3).tolist()}; "
                 f"largest difference {gap:.4f} (target <= 0.01: {_verdict(gap <= 0.01)})")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cache", default="runs/benchmark_tracking",
                        help="folder of generated demos, reused when present (default: %(default)s)")
    parser.add_argument("--tasks", default=",".join(TASKS), help="comma-separated tasks (default: all)")
    parser.add_argument("--conditions", default=None,
                        help="comma-separated conditions (default: every one the generator offers)")
    parser.add_argument("--seed", type=int, default=0, help="demo seed (default: 0)")
    parser.add_argument("--method", default="hos", choices=("hos", "mahalanobis", "euclidean"))
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    conditions = args.conditions.split(",") if args.conditions else _conditions_available()
    tasks = args.tasks.split(",")
    cache = Path(args.cache)
    print(f"640x480, 30 fps, one core; tasks {', '.join(tasks)}; conditions {', '.join(conditions)}")
    for condition in conditions:
        dirs = [_demo(cache, condition, task, args.seed) for task in tasks]
        print("\n".join(_accuracy(condition, dirs)))
        print("\n".join(_speed(dirs[0], args.method)))
        print("\n".join(_clustering(dirs[0])))


if __name__ == "__main__":
    main()
