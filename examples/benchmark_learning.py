"""Benchmark learning: wall time of `prvd learn` stages for a demo set, and program size
against reproduction error at three tolerances, measured in one run.

Uses DEMO_SET (default: generates 5 pick_place demos with tiny images: learning from truth
needs none).
"""

import argparse
import tempfile
import time
from pathlib import Path

from prvd.demo import demo_dirs
from prvd.learn import learn
from prvd.pipeline import load_effectors
from prvd.program.from_path import program_from_path
from prvd.sim import StereoRigSpec, generate_demos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("demo_set", nargs="?", help="a demo set (default: generate 5 demos)")
    parser.add_argument("--tracks", choices=("truth", "vision"), default="truth")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.demo_set:
            dirs = demo_dirs(args.demo_set)
        else:
            dirs = generate_demos("pick_place", demos=5, seed=0, out=Path(tmp) / "set",
                                  rig=StereoRigSpec(width=64, height=48), progress=False)
        t0 = time.perf_counter()
        effectors, features = load_effectors(dirs, args.tracks)
        t1 = time.perf_counter()
        learned = learn(effectors, features)
        t2 = time.perf_counter()
        program, _ = program_from_path(learned.path, learned.segmentation)
        t3 = time.perf_counter()
    print(f"{len(dirs)} demos ({args.tracks}): load {t1 - t0:.2f} s, align + bundle + spline + segment "
          f"{t2 - t1:.2f} s, program {t3 - t2:.2f} s; total {t3 - t0:.2f} s")
    print(f"{'tolerance mm':>12s} {'commands':>8s} {'max dev mm':>10s} {'RMS dev mm':>10s}")
    for tol in (0.001, 0.003, 0.01):
        _, r = program_from_path(learned.path, learned.segmentation, tolerance=tol)
        print(f"{1e3 * tol:12.1f} {r.commands:8d} {1e3 * r.max_deviation:10.2f} "
              f"{1e3 * r.rms_deviation:10.2f}")


if __name__ == "__main__":
    main()
