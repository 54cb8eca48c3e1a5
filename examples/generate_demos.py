"""Generate a set of synthetic stereo demonstrations and print what each holds.

The same as ``prvd generate``, through the Python API: one demo dir per demonstration, in
the ``prvd-demo/1`` format, with exact ground truth.
"""

import argparse

import numpy as np

import prvd
from prvd.sim import StereoRigSpec, generate_demos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="pick_place", choices=sorted(prvd.sim.SCRIPTS))
    parser.add_argument("--demos", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--out", default="demos/example")
    args = parser.parse_args()

    rig = StereoRigSpec(width=args.width, height=args.height)
    paths = generate_demos(args.task, demos=args.demos, seed=args.seed, out=args.out, rig=rig,
                           fps=args.fps, overwrite=True)
    for path in paths:
        demo = prvd.DemoReader(path)
        truth = demo.truth()
        seen = truth["visible"].mean(axis=(0, 1))
        grasp = truth["aperture"][truth["phase"] == list(truth["phase_names"]).index("grasp")]
        print(f"{path.name}: {demo.n_frames} frames at {demo.fps:g} Hz; "
              f"cameras {', '.join(demo.cameras)}; baseline {demo.rig.baseline * 1e3:.0f} mm")
        print("  markers seen: " + ", ".join(
            f"{name} {100 * s:.0f} %" for name, s in zip(truth["marker_names"], seen)))
        print(f"  aperture when grasping: {1e3 * np.median(grasp):.1f} mm; "
              f"object {1e3 * demo.meta['placement_error_m']:.1f} mm from its target")


if __name__ == "__main__":
    main()
