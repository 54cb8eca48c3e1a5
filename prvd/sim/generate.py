"""Generating demo sets: simulate, render both views, write ``prvd-demo/1`` demo dirs.

A demo is its scene (:func:`build_demo_scene`: the task's world, the hand, the rig, the scene
dressing, and the lights and marker materials of the drawn imaging conditions,
:mod:`prvd.sim.conditions`), then a walk over the physics steps from the end of settling to
the last frame's exposure. At a frame's instant the truth is recorded and the labels are
rendered in windows round the markers' images; at each sub-frame of an exposure (one, the
instant itself, without motion blur) the colour views are rendered. Under ``clean``
conditions the render is written as it is; otherwise the sub-frames are averaged in linear
light and developed by the camera model (:mod:`prvd.sim.sensor`: lens, noise, ...).

Three things run at once: this thread steps the physics and keeps the truth, the renderer's
thread draws the previous state (:class:`~prvd.sim.render.StereoRenderer`), and two worker
threads develop and encode finished frames through a short bounded queue, so memory stays
flat however long the demonstration. Every demo is written into a hidden
``.<name>.partial`` folder next to its final place and renamed once complete, so an error or
Ctrl-C never leaves a half-written demo behind.
"""

from __future__ import annotations

import math
import shutil
from collections import Counter, deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import cv2
import mujoco
import numpy as np

from .. import __version__
from ..command import (
    BASELINE,
    DEMOS,
    FOVY,
    FPS,
    LAYOUT_SEED,
    PIXELS,
    SEED,
    VERGENCE,
    OutputFolder,
    check_folder,
    check_parents,
    missing_folders,
    not_prvd_output,
    remove_empty_folders,
)
from ..demo import DEMO_FORMAT, frame_name, write_json
from ..errors import OutputExistsError, PrvdError
from ..markers import save_markers
from ..rig import Camera, intrinsics_from_fovy, save_rig
from ..world import TaskLayout, compile_model, get_task
from .conditions import Conditions, LightingRig, apply_marker_materials, load_conditions, scene_stream
from .dressing import Dressing, SceneConditions, dress_scene
from .hand import GlovedHand, glove_markers, grip_poses
from .render import StereoRenderer, fully_visible, sphere_image_axes
from .scene import ADDED_LIGHT_PREFIX, compose_demo_scene
from .scripts import Script, script_for
from .sensor import Lens, Sensor, check_lens, subframe_offsets, to_linear
from .stereo import StereoRigSpec, rig_from_model

VIDEO_FORMATS = ("png", "mp4")
# A marker counts as visible in a view when its mask covers at least this many pixels.
MIN_VISIBLE_PIXELS = 4
# Fully visible: the mask holds at least this fraction of the sphere's analytic image area
# (the 28-sided tessellation loses ~1 %, pixel sampling a few % on small blobs) and no
# occluder or image edge reaches into it.
FULL_FRACTION = 0.985
SETTLE_TIME = 0.3  # [s] of physics before recording, for fingers and objects to come to rest
DRESSING_PATH_RATE = 30.0  # [Hz] samples of the scripted TCP the scene dressing keeps clear of
# Fast zlib and no PNG row filter: flat-shaded renders compress as well unfiltered, and the
# adaptive filter search would cost four times the encoding time.
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
# Views with sensor noise are stored without compression (deflate's stored blocks, no row
# filter). Noise leaves little to compress: on a 640x480 lab frame, one core, the best zlib
# setting (Huffman coding of the horizontal differences) took 8 ms to encode and 6 ms to
# decode for 401 KB, stored blocks 1.5 ms and 0.75 ms for 923 KB (the raw pixels).
NOISY_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 0, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
# Margin in [px] around a marker's analytic image inside which its labels are rendered.
LABEL_MARGIN = 3
MAX_PENDING_WRITES = 16
# Renders queued on the render thread while the physics steps on (one hides the physics and
# the truth bookkeeping behind the drawing; more would only hold more frames in memory).
RENDERS_IN_FLIGHT = 1
# Geom groups drawn by the renderer (MjvOption's default), so that a ray cast for a label
# meets what the render shows.
RENDERED_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)


def demo_name(index: int) -> str:
    return f"demo_{index:03d}"


def demo_seed(seed: int, index: int) -> int:
    """Seed of demo ``index`` of a set generated with ``seed``."""
    return seed * 1000 + index


class _FrameWriter:
    """Writes frames on worker threads (PNG) or in order to a video file (mp4)."""

    def __init__(self, root: Path, cameras: list[str], fmt: str, fps: float, size: tuple[int, int],
                 mp4_quality: int = 0):
        self.root, self.cameras, self.fmt = root, cameras, fmt
        self.pool = ThreadPoolExecutor(max_workers=2)
        self.pending: deque[Future] = deque()
        self.videos: dict[str, cv2.VideoWriter] = {}
        # Whether the video backend took camera.mp4_quality (OpenCV's FFmpeg backend does not).
        self.quality_applied: bool | None = None
        for cam in cameras:
            (root / "masks" / cam).mkdir(parents=True)
            if fmt == "png":
                (root / cam).mkdir()
            else:
                path = root / f"{cam}.mp4"
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
                if not writer.isOpened():
                    raise PrvdError(f"{path}: OpenCV cannot open an mp4 writer on this machine")
                if mp4_quality > 0:
                    self.quality_applied = bool(writer.set(cv2.VIDEOWRITER_PROP_QUALITY, float(mp4_quality)))
                self.videos[cam] = writer

    def _submit(self, fn, *args) -> None:
        self.pending.append(self.pool.submit(fn, *args))
        while len(self.pending) > MAX_PENDING_WRITES:
            self.pending.popleft().result()

    @staticmethod
    def _imwrite(path: Path, image: np.ndarray, params: list[int] = PNG_PARAMS) -> None:
        if not cv2.imwrite(str(path), image, params):
            raise PrvdError(f"{path}: could not write image")

    @classmethod
    def _imwrite_rgb(cls, path: Path, rgb: np.ndarray, params: list[int] = PNG_PARAMS) -> None:
        cls._imwrite(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)

    def write(self, index: int, views: list[tuple[np.ndarray, np.ndarray]]) -> None:
        for cam, (rgb, labels) in zip(self.cameras, views):
            if self.fmt == "png":
                self._submit(self._imwrite_rgb, self.root / cam / frame_name(index), rgb)
            else:
                self.videos[cam].write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            self._submit(self._imwrite, self.root / "masks" / cam / frame_name(index), labels)

    def write_developed(self, index: int, camera: int, develop: Callable[[], np.ndarray],
                        labels: np.ndarray, noisy: bool) -> None:
        """Writes a view whose RGB image ``develop()`` makes, on a worker thread for PNG views."""
        cam = self.cameras[camera]
        if self.fmt == "png":
            params = NOISY_PNG_PARAMS if noisy else PNG_PARAMS
            self._submit(lambda: self._imwrite_rgb(self.root / cam / frame_name(index), develop(), params))
        else:
            self.videos[cam].write(cv2.cvtColor(develop(), cv2.COLOR_RGB2BGR))
        self._submit(self._imwrite, self.root / "masks" / cam / frame_name(index), labels)

    def close(self) -> None:
        try:
            while self.pending:
                self.pending.popleft().result()
        finally:
            self.pool.shutdown(wait=True, cancel_futures=True)
            for writer in self.videos.values():
                writer.release()


def _label_window(
    pixels: np.ndarray, major: np.ndarray, width: int, height: int
) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) holding every marker's image: its labels can be nowhere else.

    The rendered sphere is a tessellation inscribed in the true one, so its image lies inside
    the analytic ellipse, whose semi-major axis bounds it; a margin covers rasterisation.
    """
    ok = np.isfinite(pixels).all(axis=1) & np.isfinite(major)
    if not ok.any():
        return (0, 0, 0, 0)
    reach = major[ok] + LABEL_MARGIN
    lo = np.floor(pixels[ok] - reach[:, None]).min(axis=0)
    hi = np.ceil(pixels[ok] + reach[:, None]).max(axis=0) + 1
    x0, y0 = int(np.clip(lo[0], 0, width)), int(np.clip(lo[1], 0, height))
    x1, y1 = int(np.clip(hi[0], 0, width)), int(np.clip(hi[1], 0, height))
    return (x0, y0, max(x0, x1), max(y0, y1))


@dataclass
class DemoScene:
    """A demonstration's compiled scene under its drawn imaging conditions.

    Attributes:
        model: Compiled scene: the world, the hand, the rig's cameras, the dressing, the
            drawn lights and marker materials.
        data: Its data.
        hand: The gloved hand in it.
        layout: The task's layout.
        script: The scripted demonstration.
        conditions: The drawn conditions (no ranges in lighting, markers and camera).
        lens: The rendered lens distortion, or None.
        view: The rig as it is rendered (wider than ``rig`` when there is a lens).
        lighting: The drawn lights, written into ``model`` frame by frame.
        dressing: The scene dressing, or None for an undressed scene.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    hand: GlovedHand
    layout: TaskLayout
    script: Script
    conditions: Conditions
    lens: Lens | None
    view: StereoRigSpec
    lighting: LightingRig
    dressing: Dressing | None


def build_demo_scene(task_name: str, seed: int, rig: StereoRigSpec,
                     conditions: str | Path | Conditions | None = None,
                     layout_seed: int | None = None) -> DemoScene:
    """Composes, dresses and compiles the scene of one demonstration and scripts it.

    Args:
        task_name: Task name.
        seed: The demo's seed (the script's variability and every drawn condition).
        rig: The stereo rig.
        conditions: Imaging conditions, as :func:`generate_demo` takes them (ranges are drawn
            here); None is ``clean``.
        layout_seed: Seed of the set's layout; the nominal layout when None.
    """
    drawn = load_conditions(conditions).draw(seed)
    # The set's layout: the task's nominal one, or one drawn from the layout seed alone, so
    # every demo of a set shares it.
    layout = get_task(task_name).layout(None if layout_seed is None else np.random.default_rng(layout_seed))
    # A distorting lens is rendered on a wider pinhole canvas with the same focal length.
    K = intrinsics_from_fovy(rig.fovy_deg, rig.width, rig.height)
    lens = Lens(K, drawn.camera.dist, rig.width, rig.height) if drawn.camera.has_distortion else None
    view = rig if lens is None else replace(rig, width=lens.canvas_width, height=lens.canvas_height,
                                            fovy_deg=lens.canvas_fovy_deg)
    root = compose_demo_scene(layout, view, lights=drawn.lighting.count)
    model = compile_model(root)
    data = mujoco.MjData(model)
    hand = GlovedHand(model, data)
    rng = np.random.default_rng(seed)
    script = script_for(task_name)(layout, hand, rng)
    dressing = None
    if drawn.scene != SceneConditions():
        # The dressing keeps clear of the hand's scripted path, so it is placed once the script
        # is known, and the dressed scene compiled again (the script is the hand's, not the
        # model's: it stays valid).
        times = np.arange(int(round(script.duration * DRESSING_PATH_RATE)) + 1) / DRESSING_PATH_RATE
        dressing = dress_scene(root, drawn.scene, scene_stream(seed), rig, script.sample(times)[0], times)
        model = compile_model(root)
        data = mujoco.MjData(model)
        hand = GlovedHand(model, data)
    workcell_lights = sum(not model.light(i).name.startswith(ADDED_LIGHT_PREFIX) for i in range(model.nlight))
    lighting = LightingRig(model, drawn.lighting, seed, workcell_lights)
    lighting.setup()
    apply_marker_materials(model, drawn.markers, hand.marker_geom_ids)
    return DemoScene(model, data, hand, layout, script, drawn, lens, view, lighting, dressing)


def _write_demo(
    tmp: Path, task_name: str, seed: int, rig: StereoRigSpec, fps: float, video: str,
    on_frame: Callable[[int, int], None] | None,
    layout_seed: int | None = None,
    conditions: Conditions | None = None,
) -> dict:
    scene = build_demo_scene(task_name, seed, rig, conditions, layout_seed)
    model, data, hand, layout, script = scene.model, scene.data, scene.hand, scene.layout, scene.script
    drawn, lens, view, dressing = scene.conditions, scene.lens, scene.view, scene.dressing
    lighting = scene.lighting
    camera = drawn.camera
    K = intrinsics_from_fovy(rig.fovy_deg, rig.width, rig.height)

    substeps = max(1, math.ceil(1.0 / (fps * 0.002)))
    model.opt.timestep = dt = 1.0 / (fps * substeps)
    # Physics steps, relative to each frame's instant, at which its exposure is rendered.
    offsets = subframe_offsets(camera.shutter_deg, camera.blur_samples, fps, dt)
    lead, trail = int(offsets.min()), int(offsets.max())
    weights = sorted(Counter(offsets.tolist()).items())

    n_frames = int(round(script.duration * fps)) + 1
    # The script at every physics step, sampled at once: step j runs from t = j * dt.
    step_times = np.arange((n_frames - 1) * substeps + 1 + trail) * dt
    _, step_quat, step_closure, step_wrist = script.sample(step_times)
    step_joints = grip_poses(script.grip, step_closure)

    def drive(j: int) -> None:
        hand.set_wrist_pose(step_wrist[j], step_quat[j])
        hand.set_joint_targets(step_joints[j])

    hand.place(step_wrist[0], step_quat[0])
    drive(0)
    data.qpos[hand.joint_qpos] = data.ctrl[hand.actuator_ids]
    mujoco.mj_forward(model, data)
    # Settling ends at the first instant rendered: the start of frame 0's exposure. State r is
    # the physics r steps after frame 0's instant, at time r dt (negative while settling).
    n_settle = max(int(round(SETTLE_TIME / dt)), -lead)  # a long exposure at a low rate starts earlier
    for r in range(-n_settle, lead):
        if dressing is not None:
            dressing.update(model, data, r * dt)
        mujoco.mj_step(model, data)

    mujoco.mj_forward(model, data)
    calib = rig_from_model(model, data, rig.names, rig.width, rig.height,
                           fovy_deg=None if lens is None else rig.fovy_deg,
                           dist=None if lens is None else camera.dist)
    markers = glove_markers()
    save_rig(calib, tmp / "rig.json")
    save_markers(markers, tmp / "markers.json")

    M, C = len(markers), len(calib)
    object_names = [o.name for o in layout.objects]
    object_bodies = [model.body(f"{n}/").id for n in object_names]
    truth = {
        "time": np.arange(n_frames) / fps,
        "marker_names": np.array(markers.names),
        "markers": np.zeros((n_frames, M, 3)),
        "pixels": np.zeros((n_frames, C, M, 2)),
        "visible": np.zeros((n_frames, C, M), bool),
        "visible_fraction": np.zeros((n_frames, C, M)),
        "fully_visible": np.zeros((n_frames, C, M), bool),
        "phase": np.zeros(n_frames, np.int64),
        "phase_names": np.array(script.phase_names),
        "phase_boundaries": script.boundaries,
        "aperture": np.zeros(n_frames),
        "tcp": np.zeros((n_frames, 3)),
        "tcp_script": script.sample(np.arange(n_frames) / fps)[0],
        "wrist": np.zeros((n_frames, 7)),
        "objects": np.zeros((n_frames, len(object_names), 7)),
        "object_names": np.array(object_names),
        "goal": np.asarray(layout.goal, float),
        "manipulated": np.array(layout.manipulated),
    }
    phase_ids = {name: i for i, name in enumerate(script.phase_names)}
    radii = np.array([m.radius for m in markers])
    sensors = [Sensor(camera, rig.width, rig.height, (K[0, 2], K[1, 2]), seed, c) for c in range(C)]
    # The clean path writes the render as it is; anything else develops linear light.
    develop = lens is not None or len(offsets) > 1 or sensors[0].changes_light

    def record_truth(k: int) -> tuple[list, list, np.ndarray, np.ndarray]:
        """Truth of frame k from the current state. Returns the windows of the image holding
        every marker's labels, the windows to render labels in (on the canvas with a lens), and
        each marker's analytic image area [px²] and minor semi-axis [px] (C, M)."""
        t = k / fps
        p = hand.marker_positions()
        truth["markers"][k] = p
        truth["pixels"][k] = np.swapaxes(calib.project(p), 0, 1)
        truth["phase"][k] = phase_ids[script.phases[script.phase_index(t)].name]
        truth["aperture"][k] = hand.aperture()
        truth["tcp"][k] = data.site_xpos[[hand.thumb_tip, hand.index_tip]].mean(axis=0)
        truth["wrist"][k] = hand.wrist_pose()
        truth["objects"][k, :, :3] = data.xpos[object_bodies]
        truth["objects"][k, :, 3:] = data.xquat[object_bodies]
        axes = np.array([sphere_image_axes(cam, p, radii) for cam in calib.cameras])  # (C, 2, M)
        major, minor = axes[:, 0], axes[:, 1]
        area = np.pi * major * minor
        if lens is None:
            windows = [_label_window(truth["pixels"][k, c], major[c], rig.width, rig.height)
                       for c in range(C)]
            return windows, windows, area, minor
        # The lens scales a marker's small image by the local Jacobian of the distortion.
        scales = [_distortion_scales(cam, p) for cam in calib.cameras]
        windows = [_label_window(truth["pixels"][k, c], major[c] * scales[c][2], rig.width, rig.height)
                   for c in range(C)]
        area = area * np.array([s[0] for s in scales])
        minor = minor * np.array([s[1] for s in scales])
        # The configuration at this instant, for the rays that label the masks' edges.
        state = (data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy())
        return windows, [lens.canvas_window(w) for w in windows], area, minor, state

    def record_visibility(k: int, labels: list[np.ndarray], windows: list, area: np.ndarray,
                          minor: np.ndarray) -> None:
        for c in range(C):
            x0, y0, x1, y1 = windows[c]  # labels are 0 outside the window
            counts = np.bincount(labels[c][y0:y1, x0:x1].ravel(), minlength=M + 1)[1 : M + 1]
            fraction = np.nan_to_num(counts / area[c])
            truth["visible_fraction"][k, c] = fraction
            for i in range(M):
                truth["fully_visible"][k, c, i] = (
                    fraction[i] >= FULL_FRACTION
                    and fully_visible(labels[c], i + 1, truth["pixels"][k, c, i], float(minor[c, i]))
                )
            truth["visible"][k, c] = counts >= MIN_VISIBLE_PIXELS

    rays = _LabelRays(model, hand.marker_geom_ids)
    renderer = StereoRenderer(model, rig.names, view.width, view.height, hand.marker_geom_ids)
    writer = _FrameWriter(tmp, list(rig.names), video, fps, (rig.width, rig.height), camera.mp4_quality)
    exposures: dict[int, list[np.ndarray]] = {}  # frame -> per camera sum of linear sub-frames
    labelled: dict[int, list[np.ndarray]] = {}  # frame -> per camera labels at its instant
    noisy = camera.full_well_e > 0 or camera.jpeg_quality > 0

    def collect(r: int, centre: int | None, samples: list, job, geometry) -> None:
        """Takes a finished render of state r: labels and truth of the frame whose instant it
        is, sub-frames of the exposures it belongs to, and the frames it completes."""
        rgbs, labels = job.result()
        if not develop:  # one render per frame, written as it is
            record_visibility(centre, labels, geometry[0], geometry[2], geometry[3])
            writer.write(centre, list(zip(rgbs, labels)))
            if on_frame:
                on_frame(centre, n_frames)
            return
        if centre is not None:
            windows, _, area, minor = geometry[:4]
            if lens is not None:
                labels = [lens.warp_labels(lab, w, rays.caster(geometry[4], calib.cameras[c]))
                          for c, (lab, w) in enumerate(zip(labels, windows))]
            record_visibility(centre, labels, windows, area, minor)
            labelled[centre] = labels
        for k, w in samples:
            if len(offsets) == 1:  # the frame's one render: a worker linearises it
                exposures[k] = list(rgbs)
                continue
            light = [to_linear(rgb) for rgb in rgbs]
            if k not in exposures:
                exposures[k] = [x * np.float32(w) if w != 1 else x for x in light]
            else:
                for total, x in zip(exposures[k], light):
                    total += x * np.float32(w) if w != 1 else x
        done = (r - trail) // substeps if r >= trail and (r - trail) % substeps == 0 else None
        if done is not None and done < n_frames:
            totals, labels = exposures.pop(done), labelled.pop(done)
            for c in range(C):
                total = totals[c]
                if len(offsets) > 1:
                    total *= np.float32(1.0 / len(offsets))
                writer.write_developed(done, c, _developer(total, lens, sensors[c], done), labels[c], noisy)
            if on_frame:
                on_frame(done, n_frames)

    # Renders in flight: the render thread draws state r while this one steps to the next.
    inflight: deque[tuple] = deque()
    try:
        for r in range(lead, (n_frames - 1) * substeps + trail + 1):
            if r > lead:
                if r > 0:
                    drive(r - 1)
                if dressing is not None:
                    dressing.update(model, data, (r - 1) * dt)
                mujoco.mj_step(model, data)
            centre = r // substeps if r >= 0 and r % substeps == 0 else None
            samples = [((r - o) // substeps, w) for o, w in weights
                       if (r - o) % substeps == 0 and 0 <= (r - o) // substeps < n_frames]
            if centre is None and not samples:
                continue
            if r > lead:
                mujoco.mj_forward(model, data)
            lighting.apply(r * dt)
            geometry = record_truth(centre) if centre is not None else None
            job = renderer.request(data, geometry[1] if geometry else None, rgb=bool(samples),
                                   labels=centre is not None)
            inflight.append((r, centre, samples, job, geometry))
            while len(inflight) > RENDERS_IN_FLIGHT:
                collect(*inflight.popleft())
        while inflight:
            collect(*inflight.popleft())
    finally:
        writer.close()
        renderer.close()

    placement_error = layout.placement_error(truth["objects"][-1, object_names.index(layout.manipulated), :3])
    np.savez_compressed(tmp / "truth.npz", **truth)
    meta = {
        "format": DEMO_FORMAT,
        "fps": float(fps),
        "frames": n_frames,
        "cameras": list(rig.names),
        "task": task_name,
        "seed": int(seed),
        "views": video,
        "width": rig.width,
        "height": rig.height,
        "duration_s": script.duration,
        "phase_names": list(script.phase_names),
        "placement_error_m": placement_error,
        "layout": layout.to_json(),
        "layout_seed": layout_seed,
        "rig_spec": asdict(rig),
        "conditions": {
            **drawn.to_json(),
            "scene": dressing.drawn if dressing is not None else drawn.scene.to_json(),
            "derived": {
                "lighting": lighting.describe(),
                "camera": {
                    "exposure_time_s": camera.shutter_deg / 360.0 / fps,
                    "subframe_offsets_s": (offsets * dt).tolist(),
                    "render_px": [view.width, view.height],
                    "mp4_quality_applied": writer.quality_applied,
                },
            },
        },
        "generator": f"prvd {__version__}",
    }
    write_json(tmp / "meta.json", meta)
    return meta


def _developer(total: np.ndarray, lens: Lens | None, sensor: Sensor, frame: int) -> Callable[[], np.ndarray]:
    """The work that turns a frame's light (linear float32, or its one uint8 render) into the
    camera's 8-bit image."""
    def develop() -> np.ndarray:
        light = to_linear(total) if total.dtype == np.uint8 else total
        return sensor.capture(light if lens is None else lens.warp(light), frame)
    return develop


class _LabelRays:
    """Marker labels of rays cast into the scene as it was at an earlier instant.

    ``mj_ray`` meets the geoms' exact shapes where the render shows their tessellations (a
    sphere's 28-gon is at most 0.03 px inside a 5 px marker's outline), in the groups the
    renderer draws, on scratch data put back in the instant's configuration. (``mj_multiRay``
    is not used: it missed 40 % of the rays through a 10 mm marker's image, measured.)
    """

    def __init__(self, model: mujoco.MjModel, marker_geom_ids: np.ndarray):
        self.model, self.scratch = model, mujoco.MjData(model)
        self.label = np.zeros(model.ngeom + 1, np.uint8)  # index -1 (no hit) is background
        self.label[np.asarray(marker_geom_ids)] = np.arange(1, len(marker_geom_ids) + 1)

    def caster(self, state: tuple[np.ndarray, ...], camera: Camera) -> Callable[[np.ndarray], np.ndarray]:
        """A function from rays (N, 3) in ``camera``'s frame to labels (N,) in the configuration
        ``state`` (qpos, mocap_pos, mocap_quat)."""
        def cast(rays: np.ndarray) -> np.ndarray:
            d = self.scratch
            d.qpos[:], d.mocap_pos[:], d.mocap_quat[:] = state
            mujoco.mj_kinematics(self.model, d)
            directions = rays @ camera.R  # camera frame to world: R^T d
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            origin, geom = camera.position, np.empty(1, np.int32)
            hits = np.empty(len(directions), np.int64)
            for i, v in enumerate(directions):
                mujoco.mj_ray(self.model, d, origin, v, RENDERED_GROUPS, 1, -1, geom)
                hits[i] = geom[0]
            return self.label[hits]
        return cast


def _distortion_scales(camera: Camera, p_world: np.ndarray) -> tuple[np.ndarray, ...]:
    """How the lens scales a small image at each point's projection: (area ratio, smallest and
    largest length ratio) of the distorted image over the canvas's pinhole image.

    The two share the pose and the focal length f (square pixels, no skew), so
    d(distorted px)/d(canvas px) = f D / f = D, the distortion's Jacobian d(x', y')/d(x, y) at
    the point's normalised coordinates: a symmetric 2x2 matrix, whose singular values are the
    absolute values of its eigenvalues.
    """
    p = camera.to_camera(p_world)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(p[..., 2] > 0, p[..., 2], np.nan)
    D = camera._distortion_jacobian(p[..., 0] / z, p[..., 1] / z)
    a, b, d = D[..., 0, 0], D[..., 0, 1], D[..., 1, 1]
    mean, spread = 0.5 * (a + d), np.hypot(0.5 * (a - d), b)
    lengths = np.abs(np.stack([mean - spread, mean + spread]))
    return np.abs(a * d - b * b), lengths.min(axis=0), lengths.max(axis=0)


def generate_demo(
    task: str,
    seed: int,
    out: str | Path,
    *,
    rig: StereoRigSpec | None = None,
    fps: float = 30.0,
    video: str = "png",
    overwrite: bool = False,
    on_frame: Callable[[int, int], None] | None = None,
    layout_seed: int | None = None,
    conditions: str | Path | Conditions | None = None,
) -> Path:
    """Simulates and renders one demonstration into the demo dir ``out``.

    Args:
        task: Task name (see ``prvd.world.TASKS``; each has a script in ``prvd.sim.SCRIPTS``).
        seed: Seed of the demonstration's variability.
        out: Demo dir to create.
        rig: Stereo rig parameters; the default rig when None.
        fps: Frame rate in [Hz].
        video: "png" for PNG frames, "mp4" for one video per camera.
        overwrite: Replace ``out`` if it exists.
        on_frame: Called as ``on_frame(k, n_frames)`` after each frame.
        layout_seed: Seed (>= 0) of the task's layout (``prvd.world.Task.layout``); the
            nominal layout when None.
        conditions: Imaging conditions (:mod:`prvd.sim.conditions`): a preset name
            (``clean``, ``lab``, ``hard``), a ``.json`` conditions file, or
            :class:`~prvd.sim.conditions.Conditions`; None is ``clean``. Ranges are drawn
            from ``seed``.

    Returns:
        The path of the demo dir.

    Raises:
        UnknownNameError: Unknown task.
        OutputExistsError: ``out`` exists and ``overwrite`` is False.
        ConditionsError: Unknown or invalid conditions.
    """
    script_for(task)
    if video not in VIDEO_FORMATS:
        raise PrvdError(f"unknown view format {video!r}; valid: {', '.join(VIDEO_FORMATS)}")
    rig = rig or StereoRigSpec()
    LAYOUT_SEED.check(seed, "seed")  # a 32-bit seed, as the layout's
    _check_arguments(fps, rig, layout_seed)
    conditions = _checked_conditions(conditions, rig)
    out = Path(out)
    check_parents(out, "out")
    if out.exists() or out.is_symlink():
        if not overwrite:
            raise OutputExistsError(f"{out} exists; pass overwrite=True (--overwrite) to replace it")
        # The rule of every command (prvd.command): only a demo dir prvd wrote may be replaced.
        reason = not_prvd_output(out)
        if reason is not None:
            raise OutputExistsError(f"{out} {reason}; overwrite=True replaces only a demo dir prvd "
                                    "wrote: move it away or choose another folder")
    created = missing_folders([out.parent])
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.partial"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        _write_demo(tmp, task, seed, rig, fps, video, on_frame, layout_seed=layout_seed,
                    conditions=conditions)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        remove_empty_folders(created)
        raise
    return out


def _checked_conditions(conditions: str | Path | Conditions | None, rig: StereoRigSpec) -> Conditions:
    """The conditions, loaded and checked against the rig before anything is written."""
    conditions = load_conditions(conditions)
    check_lens(conditions.camera, intrinsics_from_fovy(rig.fovy_deg, rig.width, rig.height), rig.width,
               rig.height)
    return conditions


def _check_arguments(fps: float, rig: StereoRigSpec, layout_seed: int | None) -> None:
    """Checks the API's arguments against the bounds of ``prvd generate``'s options (the same
    :class:`prvd.command.Bounded` constants), before anything is written.

    Raises:
        PrvdError: A value outside its bounds, named with its argument.
    """
    FPS.check(fps, "fps")
    PIXELS.check(rig.width, "rig.width")
    PIXELS.check(rig.height, "rig.height")
    FOVY.check(rig.fovy_deg, "rig.fovy_deg")
    BASELINE.check(rig.baseline, "rig.baseline")
    if rig.vergence_deg is not None:
        VERGENCE.check(rig.vergence_deg, "rig.vergence_deg")
    _check_layout_seed(layout_seed)


def _check_layout_seed(layout_seed: int | None) -> None:
    if layout_seed is None:
        return
    if isinstance(layout_seed, bool) or not isinstance(layout_seed, (int, np.integer)) or layout_seed < 0:
        raise PrvdError(f"layout_seed must be an integer >= 0 or None (the nominal layout), "
                        f"got {layout_seed!r}")


def _check_output(out: Path, overwrite: bool) -> list[Path]:
    """Existing demo dirs in ``out`` that may be replaced; refuses anything prvd did not write
    (:func:`prvd.command.check_folder`: a folder is prvd's demo dir by its format field and
    layout, a symbolic link never is)."""
    check_parents(out)
    existing = check_folder("generate", OutputFolder(out, overwrite))
    return [p for p in existing if p.is_dir() and (p / "meta.json").is_file()]


def generate_demos(
    task: str = "pick_place",
    demos: int = 5,
    seed: int = 0,
    out: str | Path = "demos",
    *,
    rig: StereoRigSpec | None = None,
    fps: float = 30.0,
    video: str = "png",
    overwrite: bool = False,
    progress: bool = True,
    layout_seed: int | None = None,
    conditions: str | Path | Conditions | None = None,
) -> list[Path]:
    """Generates a demo set: ``demos`` demonstrations of ``task`` in ``out/demo_000`` ...

    Demo ``i`` uses the seed ``seed * 1000 + i``, so the same arguments give the same set.

    Args:
        task: Task name (``pick_place`` or ``stack``).
        demos: Number of demonstrations.
        seed: Seed of the set.
        out: Folder of the demo set.
        rig: Stereo rig parameters; the default rig when None.
        fps: Frame rate in [Hz].
        video: "png" or "mp4".
        overwrite: Replace the demo dirs of a non-empty ``out``.
        progress: Show a progress bar.
        layout_seed: Seed (>= 0) of the set's layout, shared by all its demos; the task's
            nominal layout when None.
        conditions: Imaging conditions: a preset name (``clean``, ``lab``, ``hard``), a
            ``.json`` conditions file or :class:`~prvd.sim.conditions.Conditions`; None is
            ``clean``. Each demo draws the ranges from its own seed.

    Returns:
        Paths of the demo dirs written.
    """
    script_for(task)
    if video not in VIDEO_FORMATS:
        raise PrvdError(f"unknown view format {video!r}; valid: {', '.join(VIDEO_FORMATS)}")
    DEMOS.check(demos, "demos")
    SEED.check(seed, "seed")
    _check_arguments(fps, rig or StereoRigSpec(), layout_seed)
    conditions = _checked_conditions(conditions, rig or StereoRigSpec())
    out = Path(out)
    old = _check_output(out, overwrite)
    created = missing_folders([out])
    out.mkdir(parents=True, exist_ok=True)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=None, unit="frame", desc=f"{task} x{demos}", dynamic_ncols=True)

    paths = []
    try:
        for i in range(demos):
            def on_frame(k: int, n: int, i: int = i) -> None:
                if bar is not None:
                    if k == 0:
                        bar.set_postfix_str(f"demo {i + 1}/{demos}")
                    bar.update(1)
            paths.append(generate_demo(
                task, demo_seed(seed, i), out / demo_name(i), rig=rig, fps=fps, video=video,
                overwrite=True, on_frame=on_frame, layout_seed=layout_seed, conditions=conditions,
            ))
    finally:
        if bar is not None:
            bar.close()
        remove_empty_folders(created)  # a failed first demo leaves no empty set behind
    for stale in old:
        if stale not in paths:
            shutil.rmtree(stale)
    return paths
