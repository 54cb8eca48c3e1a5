"""Benchmark demo generation: stereo frames per second per imaging preset, against the raw
render rate of the same scene, measured in one run.

For each preset (clean, lab, hard) it generates the same pick_place demonstration at 640x480
and 30 fps with PNG views, and times it (simulation, rendering, masks, truth, sensor model,
encoding and writing included). Just before and after, it measures the raw render rate of the
preset's scene: both views drawn and read back, no masks, no encoding, no writing, with the
hand posed where the demo's truth puts it (fingers at rest); the two are averaged per frame.
It prints the rates, their ratio, the CPU time per frame (all threads), the written left
views' mean size and their decoding time (``cv2.imdecode``, CPU per view), and the load
average before and after. With --stages it also prints what each stage of a frame costs,
timed one at a time on the preset's scene (CPU per stereo frame). Unless --quick, it also
times 320x240 views, mp4 views and the default 5-demo set, and reports the peak resident
memory, which stays flat however long the demos.
"""

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import cv2
import mujoco
import numpy as np

from prvd.demo import DemoReader
from prvd.rig import intrinsics_from_fovy
from prvd.sim import StereoRigSpec, generate_demo, generate_demos
from prvd.sim.conditions import load_conditions
from prvd.sim.generate import NOISY_PNG_PARAMS, PNG_PARAMS, build_demo_scene
from prvd.sim.render import StereoRenderer
from prvd.sim.sensor import Sensor, to_linear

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


def cpu_ms(fn, repeats: int) -> float:
    """CPU time in [ms] (all threads) of one call of ``fn``, averaged over ``repeats`` calls."""
    fn()
    start = time.process_time()
    for _ in range(repeats):
        fn()
    return 1e3 * (time.process_time() - start) / repeats


def decoding(path: Path, frames: int = 20) -> tuple[float, float]:
    """Mean size in [KB] and decoding CPU time in [ms] of the first left views of a demo."""
    blobs = [np.fromfile(f, np.uint8) for f in sorted((path / "left").glob("*.png"))[:frames]]
    start = time.process_time()
    for blob in blobs:
        cv2.imdecode(blob, cv2.IMREAD_COLOR)
    return np.mean([b.size for b in blobs]) / 1e3, 1e3 * (time.process_time() - start) / len(blobs)


def stage_costs(preset: str, rig: StereoRigSpec, repeats: int = 20) -> list[tuple[str, float]]:
    """CPU ms per stereo frame of each stage of generation, timed one at a time."""
    scene = build_demo_scene("pick_place", 0, rig, conditions=load_conditions(preset))
    model, data, hand, lens = scene.model, scene.data, scene.hand, scene.lens
    mujoco.mj_forward(model, data)
    camera = scene.conditions.camera
    K = intrinsics_from_fovy(rig.fovy_deg, rig.width, rig.height)
    sensor = Sensor(camera, rig.width, rig.height, (K[0, 2], K[1, 2]), 0, 0)
    renderer = StereoRenderer(model, rig.names, scene.view.width, scene.view.height, hand.marker_geom_ids)
    # Labels are rendered in windows round the markers' images; a 160x120 one stands for them.
    window = [(240, 180, 400, 300)] * len(rig.names)
    try:
        rows = [("render both views", cpu_ms(lambda: renderer.render_rgb(data), repeats)),
                ("labels, 160x120 window, both views", cpu_ms(lambda: renderer.render_labels(data, window),
                                                              repeats))]
        rgb = renderer.render_rgb(data)[0]
    finally:
        renderer.close()
    light = to_linear(rgb)
    if lens is not None or sensor.changes_light:
        rows.append(("linearise, 2 views", 2 * cpu_ms(lambda: to_linear(rgb), repeats)))
    if lens is not None:
        rows.append(("lens, 2 views", 2 * cpu_ms(lambda: lens.warp(light), repeats)))
        light = lens.warp(light)
    if sensor.changes_light:
        copy = cpu_ms(lambda: light.copy(), repeats)
        capture = cpu_ms(lambda: sensor.capture(light.copy(), 1), repeats)
        rows.append(("camera model, 2 views", 2 * (capture - copy)))
        out = sensor.capture(light.copy(), 1)
    else:
        out = rgb
    noisy = camera.full_well_e > 0 or camera.jpeg_quality > 0
    params = NOISY_PNG_PARAMS if noisy else PNG_PARAMS
    bgr = cv2.cvtColor(out, cv2.COLOR_RGB2BGR)
    rows.append(("PNG encode, 2 views", 2 * cpu_ms(lambda: cv2.imencode(".png", bgr, params), repeats)))
    substeps = 17  # 30 fps at the 2 ms step limit
    rows.append(("physics, 17 steps", cpu_ms(lambda: [mujoco.mj_step(model, data) for _ in range(substeps)],
                                            repeats)))
    if model.ntex:  # the render again with every material's textures taken off
        texid = model.mat_texid.copy()
        model.mat_texid[:] = -1
        bare = StereoRenderer(model, rig.names, scene.view.width, scene.view.height, hand.marker_geom_ids)
        try:
            untextured = cpu_ms(lambda: bare.render_rgb(data), repeats)
            rows.insert(1, ("  of which textures", rows[0][1] - untextured))
        finally:
            bare.close()
            model.mat_texid[:] = texid
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="skip the mp4 and 5-demo runs")
    parser.add_argument("--fps", type=float, default=30.0, help="frame rate of the demos in Hz")
    parser.add_argument("--presets", default=",".join(PRESETS), help="presets to time, comma-separated")
    parser.add_argument("--raw-frames", type=int, default=60, help="poses rendered for the raw rate")
    parser.add_argument("--stages", action="store_true", help="also time each stage of a frame per preset")
    args = parser.parse_args()
    rig = StereoRigSpec()
    load_before = os.getloadavg()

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
            rows.append((preset, demo.n_frames, wall, cpu, raw, f"{px[0]}x{px[1]}", *decoding(path)))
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

    load_after = os.getloadavg()
    print(f"640x480, {args.fps:g} fps, PNG views; raw = both views drawn and read back, nothing else; "
          f"load average {load_before[0]:.1f} before, {load_after[0]:.1f} after, on {os.cpu_count()} cores")
    print(f"{'preset':8s} {'frames':>6s} {'wall s':>7s} {'stereo fps':>10s} {'cpu ms/frame':>12s} "
          f"{'raw fps':>8s} {'gen / raw':>9s} {'render px':>10s} {'view KB':>8s} {'decode ms':>9s}")
    for preset, frames, wall, cpu, raw, px, kb, decode in rows:
        fps = frames / wall
        print(f"{preset:8s} {frames:6d} {wall:7.1f} {fps:10.1f} {1e3 * cpu / frames:12.1f} {raw:8.1f} "
              f"{fps / raw:9.2f} {px:>10s} {kb:8.0f} {decode:9.2f}")
    clean = next((r for r in rows if r[0] == "clean"), None)
    if clean:
        for preset, frames, wall, *_ in rows:
            if preset != "clean":
                ratio = (wall / frames) / (clean[2] / clean[1])
                print(f"{preset} costs {ratio:.1f}x the clean frame's wall time")
    for label, frames, wall in extra:
        print(f"{label:34s} {frames:6d} frames {wall:6.1f} s {frames / wall:6.1f} stereo fps")
    if args.stages:
        for preset in args.presets.split(","):
            print(f"{preset}: CPU ms per stereo frame, each stage timed alone")
            for label, ms in stage_costs(preset, rig):
                print(f"  {label:34s} {ms:6.1f}")
    print(f"peak RSS {peak_rss_mb():.0f} MB")


if __name__ == "__main__":
    main()
