"""Makes ``docs/overlay.png``, the README's still of ``prvd track --video``: a pick_place demo in
the ``lab`` conditions with a card passing in front of one camera, tracked, and one frame of
the overlay cropped to the hand in both views.

The frame is the one, in the card's pass, with the most markers in a state other than
"measured whole in both views" (cut arcs, one view, predicted). The image is written as a
palette PNG (256 colours) to stay small.
"""

import argparse
import inspect
import json
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from prvd.demo import DemoReader
from prvd.sim import generate_demo
from prvd.tracks import MEASURED_BOTH
from prvd.vision import track_demo
from prvd.vision.overlay import compose

CROP = (360, 240)  # [px] width and height of each view's cut-out, round the hand


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(Path(__file__).with_name("overlay.png")))
    parser.add_argument("--seed", type=int, default=3, help="demo seed (default: 3)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        extra = {}
        if "conditions" in inspect.signature(generate_demo).parameters:
            spec = Path(tmp) / "conditions.json"
            spec.write_text(json.dumps({"preset": "lab", "scene": {"occluder": 1, "occluder_duration": 1.5}}))
            extra["conditions"] = str(spec)
        demo = DemoReader(generate_demo("pick_place", args.seed, Path(tmp) / "demo", **extra))
        kept = []

        def keep(report, frames):
            interest = sum(int(s != MEASURED_BOTH) for s in report.status)
            interest += sum(v.kind == "cut" for views in report.views for v in views)
            kept.append((interest, report.index))

        track_demo(demo, on_report=keep)
        best = max(kept, key=lambda ik: (ik[0], -abs(ik[1] - len(kept) // 2)))[1]
        chosen = {}

        def grab(report, frames):
            if report.index == best:
                chosen["report"], chosen["frames"] = report, [f.copy() for f in frames]

        track_demo(demo, on_report=grab)
        report, frames = chosen["report"], chosen["frames"]
        crops = []
        for c, frame in enumerate(frames):
            pts = np.array([v[c].estimate for v in report.views if np.all(np.isfinite(v[c].estimate))])
            centre = pts.mean(axis=0) if len(pts) else np.array(frame.shape[1::-1]) / 2
            h, w = frame.shape[:2]
            x0 = int(np.clip(centre[0] - CROP[0] / 2, 0, w - CROP[0]))
            y0 = int(np.clip(centre[1] - CROP[1] / 2, 0, h - CROP[1]))
            crops.append((x0, y0, x0 + CROP[0], y0 + CROP[1]))
        image = compose(report, frames, demo.markers, crops=crops)
    Image.fromarray(image).quantize(256, method=Image.Quantize.FASTOCTREE).save(args.out, optimize=True)
    print(f"{args.out}: frame {best}, {Path(args.out).stat().st_size / 1024:.0f} kB")


if __name__ == "__main__":
    main()
