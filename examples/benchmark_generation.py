"""Benchmark demo generation: stereo frames per second per imaging preset, against the raw
render rate of the same scene, measured in one run.

For each preset (clean, lab, hard) it generates the same pick_place demonstration at 640x480
and 30 fps with PNG views, and times it (simulation, rendering, masks, truth, sensor model,
encoding and writing included). Just before and after, it measures the raw render rate of the
preset's scene: both views drawn and read back, no masks, no encoding, no writing, with the
hand posed where the demo's truth puts it (fingers at rest); the two are averaged per frame.
It prints the rates, their ratio and the CPU time per frame (all threads). Unless --quick, it
also times 320x240 views, mp4 views and the default 5-demo set, and reports the peak resident
memory, which stays flat however long the demos.
"""

import argparse
import resource
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from prvd.demo import DemoReader
from prvd.sim import StereoRigSpec, generate_demo, generate_demos
from prvd.sim.conditions import load_conditions
from prvd.sim.generate import build_demo_scene
from prvd.sim.render import StereoRenderer

PRESETS = ("clean", "lab", "hard")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def raw_render_fps(preset: str, rig: StereoRigSpec, truth: dict, frames: int) -> float:
    """Stereo frames per second of drawing and reading back both views of the preset's scene."""
    scene = build_demo_scene("pick_place", 0, rig, conditions=load_conditions(preset))
    model, data, hand = scene.model, scene.data, scene.hand
    renderer = StereoRenderer(model, rig.names, scene.view.width, scene.view.height, hand.marker_geom_ids)
    objects = [model.body(f"{n}/").id for n in truth["object_names"]]
    picks = np.linspace(0, len(truth["time"]) - 1, frames).astype(int)
    renderer.render_rgb(data)  # warm up
    spent = 0.0
    try:
        for k in picks:
            hand.place(truth["wrist"][k, :3], truth["wrist"][k, 3:])
            for body, pose in zip(objects, truth["objects"][k]):
                adr = model.jnt_qposadr[model.body_jntadr[body]]
                data.qpos[adr : adr + 7] = pose
            scene.lighting.apply(float(truth["time"][k]))
            mujoco.mj_forward(model, data)
            start = time.perf_counter()
            renderer.render_rgb(data)
            spent += time.perf_counter() - start
    finally:
        renderer.close()
    return len(picks) / spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="skip the mp4 and 5-demo runs")
    parser.add_argument("--fps", type=float, default=30.0, help="frame rate of the demos in Hz")
    parser.add_argument("--presets", default=",".join(PRESETS), help="presets to time, comma-separated")
    parser.add_argument("--raw-frames", type=int, default=60, help="poses rendered for the raw rate")
    args = parser.parse_args()
    rig = StereoRigSpec()

    rows, extra = [], []
    with tempfile.TemporaryDirectory() as tmp:
        # The demo's poses, from a tiny clean run (the physics does not depend on the images).
        truth = DemoReader(generate_demo("pick_place", 0, Path(tmp) / "poses", fps=args.fps,
                                         rig=StereoRigSpec(width=64, height=48))).truth()
        for preset in args.presets.split(","):
            # The raw rate is taken just before and just after the demo, so a change in the
            # machine's load during the run weighs on both sides of the ratio alike.
            before = raw_render_fps(preset, rig, truth, args.raw_frames)
            start, cpu = time.perf_counter(), time.process_time()
            path = generate_demo("pick_place", 0, Path(tmp) / preset, rig=rig, fps=args.fps,
                                 conditions=preset)
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu
            demo = DemoReader(path)
            raw = 2.0 / (1.0 / before + 1.0 / raw_render_fps(preset, rig, truth, args.raw_frames))
            px = demo.meta["conditions"]["derived"]["camera"]["render_px"]
            rows.append((preset, demo.n_frames, wall, cpu, raw, f"{px[0]}x{px[1]}"))
        if not args.quick:
            start = time.perf_counter()
            small = StereoRigSpec(width=320, height=240)
            path = generate_demo("pick_place", 0, Path(tmp) / "small", rig=small, fps=args.fps)
            extra.append(("clean 320x240 png", DemoReader(path).n_frames, time.perf_counter() - start))
            start = time.perf_counter()
            path = generate_demo("pick_place", 0, Path(tmp) / "mp4", rig=rig, fps=args.fps, video="mp4")
            extra.append(("clean 640x480 mp4", DemoReader(path).n_frames, time.perf_counter() - start))
            start = time.perf_counter()
            paths = generate_demos("pick_place", demos=5, seed=0, out=Path(tmp) / "set", fps=args.fps,
                                   progress=False)
            extra.append(("default set (5 demos, clean png)", sum(DemoReader(p).n_frames for p in paths),
                          time.perf_counter() - start))

    print(f"640x480, {args.fps:g} fps, PNG views; raw = both views drawn and read back, nothing else")
    print(f"{'preset':8s} {'frames':>6s} {'wall s':>7s} {'stereo fps':>10s} {'cpu ms/frame':>12s} "
          f"{'raw fps':>8s} {'gen / raw':>9s} {'render px':>10s}")
    for preset, frames, wall, cpu, raw, px in rows:
        fps = frames / wall
        print(f"{preset:8s} {frames:6d} {wall:7.1f} {fps:10.1f} {1e3 * cpu / frames:12.1f} {raw:8.1f} "
              f"{fps / raw:9.2f} {px:>10s}")
    clean = next((r for r in rows if r[0] == "clean"), None)
    if clean:
        for preset, frames, wall, *_ in rows:
            if preset != "clean":
                ratio = (wall / frames) / (clean[2] / clean[1])
                print(f"{preset} costs {ratio:.1f}x the clean frame's wall time")
    for label, frames, wall in extra:
        print(f"{label:34s} {frames:6d} frames {wall:6.1f} s {frames / wall:6.1f} stereo fps")
    print(f"peak RSS {peak_rss_mb():.0f} MB")


if __name__ == "__main__":
    main()
