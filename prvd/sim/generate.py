"""Generating demo sets: simulate, render both views, write ``prvd-demo/1`` demo dirs.

Every demo is written into a hidden ``.<name>.partial`` folder next to its final place and
renamed once complete, so an error or Ctrl-C never leaves a half-written demo behind.
Frames are encoded on worker threads as they are rendered, with a short bounded queue, so
memory stays flat however long the demonstration.
"""

from __future__ import annotations

import math
import shutil
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

import cv2
import mujoco
import numpy as np

from .. import __version__
from ..demo import DEMO_FORMAT, demo_dirs, frame_name, write_json
from ..errors import OutputExistsError, PrvdError
from ..markers import save_markers
from ..rig import save_rig
from ..world import compile_model, get_task
from .hand import GlovedHand, glove_markers, grip_poses
from .render import StereoRenderer, fully_visible, sphere_image_axes
from .scene import compose_demo_scene
from .scripts import script_for
from .stereo import StereoRigSpec, rig_from_model

VIDEO_FORMATS = ("png", "mp4")
# A marker counts as visible in a view when its mask covers at least this many pixels.
MIN_VISIBLE_PIXELS = 4
# Fully visible: the mask holds at least this fraction of the sphere's analytic image area
# (the 28-sided tessellation loses ~1 %, pixel sampling a few % on small blobs) and no
# occluder or image edge reaches into it.
FULL_FRACTION = 0.985
SETTLE_TIME = 0.3  # [s] of physics before recording, for fingers and objects to come to rest
# Fast zlib and no PNG row filter: flat-shaded renders compress as well unfiltered, and the
# adaptive filter search would cost four times the encoding time.
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
# Margin in [px] around a marker's analytic image inside which its labels are rendered.
LABEL_MARGIN = 3
MAX_PENDING_WRITES = 16


def demo_name(index: int) -> str:
    return f"demo_{index:03d}"


def demo_seed(seed: int, index: int) -> int:
    """Seed of demo ``index`` of a set generated with ``seed``."""
    return seed * 1000 + index


class _FrameWriter:
    """Writes frames on worker threads (PNG) or in order to a video file (mp4)."""

    def __init__(self, root: Path, cameras: list[str], fmt: str, fps: float, size: tuple[int, int]):
        self.root, self.cameras, self.fmt = root, cameras, fmt
        self.pool = ThreadPoolExecutor(max_workers=2)
        self.pending: deque[Future] = deque()
        self.videos: dict[str, cv2.VideoWriter] = {}
        for cam in cameras:
            (root / "masks" / cam).mkdir(parents=True)
            if fmt == "png":
                (root / cam).mkdir()
            else:
                path = root / f"{cam}.mp4"
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
                if not writer.isOpened():
                    raise PrvdError(f"{path}: OpenCV cannot open an mp4 writer on this machine")
                self.videos[cam] = writer

    def _submit(self, fn, *args) -> None:
        self.pending.append(self.pool.submit(fn, *args))
        while len(self.pending) > MAX_PENDING_WRITES:
            self.pending.popleft().result()

    @staticmethod
    def _imwrite(path: Path, image: np.ndarray) -> None:
        if not cv2.imwrite(str(path), image, PNG_PARAMS):
            raise PrvdError(f"{path}: could not write image")

    @classmethod
    def _imwrite_rgb(cls, path: Path, rgb: np.ndarray) -> None:
        cls._imwrite(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))

    def write(self, index: int, views: list[tuple[np.ndarray, np.ndarray]]) -> None:
        for cam, (rgb, labels) in zip(self.cameras, views):
            if self.fmt == "png":
                self._submit(self._imwrite_rgb, self.root / cam / frame_name(index), rgb)
            else:
                self.videos[cam].write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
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


def _write_demo(
    tmp: Path, task_name: str, seed: int, rig: StereoRigSpec, fps: float, video: str,
    on_frame: Callable[[int, int], None] | None,
    layout_seed: int | None = None,
) -> dict:
    # The set's layout: the task's nominal one, or one drawn from the layout seed alone, so
    # every demo of a set shares it.
    layout = get_task(task_name).layout(None if layout_seed is None else np.random.default_rng(layout_seed))
    model = compile_model(compose_demo_scene(layout, rig))
    data = mujoco.MjData(model)
    hand = GlovedHand(model, data)
    rng = np.random.default_rng(seed)
    script = script_for(task_name)(layout, hand, rng)

    substeps = max(1, math.ceil(1.0 / (fps * 0.002)))
    model.opt.timestep = 1.0 / (fps * substeps)

    n_frames = int(round(script.duration * fps)) + 1
    # The script at every physics step, sampled at once: step j runs from t = j * dt.
    step_times = np.arange((n_frames - 1) * substeps + 1) * model.opt.timestep
    _, step_quat, step_closure, step_wrist = script.sample(step_times)
    step_joints = grip_poses(script.grip, step_closure)

    def drive(j: int) -> None:
        hand.set_wrist_pose(step_wrist[j], step_quat[j])
        hand.set_joint_targets(step_joints[j])

    hand.place(step_wrist[0], step_quat[0])
    drive(0)
    data.qpos[hand.joint_qpos] = data.ctrl[hand.actuator_ids]
    mujoco.mj_forward(model, data)
    for _ in range(int(round(SETTLE_TIME / model.opt.timestep))):
        mujoco.mj_step(model, data)

    mujoco.mj_forward(model, data)
    calib = rig_from_model(model, data, rig.names, rig.width, rig.height)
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

    renderer = StereoRenderer(model, rig.names, rig.width, rig.height, hand.marker_geom_ids)
    writer = _FrameWriter(tmp, list(rig.names), video, fps, (rig.width, rig.height))
    try:
        for k in range(n_frames):
            if k:
                for j in range((k - 1) * substeps, k * substeps):
                    drive(j)
                    mujoco.mj_step(model, data)
                mujoco.mj_forward(model, data)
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
            axes = [sphere_image_axes(cam, p, radii) for cam in calib.cameras]
            windows = [
                _label_window(truth["pixels"][k, c], axes[c][0], cam.width, cam.height)
                for c, cam in enumerate(calib.cameras)
            ]
            views = renderer.render(data, windows)
            for c, (_, labels) in enumerate(views):
                counts = np.bincount(labels.ravel(), minlength=M + 1)[1 : M + 1]
                for i in range(M):
                    a, b = axes[c][0][i], axes[c][1][i]
                    truth["visible_fraction"][k, c, i] = np.nan_to_num(counts[i] / (np.pi * a * b))
                    truth["fully_visible"][k, c, i] = (
                        truth["visible_fraction"][k, c, i] >= FULL_FRACTION
                        and fully_visible(labels, i + 1, truth["pixels"][k, c, i], float(b))
                    )
                truth["visible"][k, c] = counts >= MIN_VISIBLE_PIXELS
            writer.write(k, views)
            if on_frame:
                on_frame(k, n_frames)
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
        "generator": f"prvd {__version__}",
    }
    write_json(tmp / "meta.json", meta)
    return meta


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

    Returns:
        The path of the demo dir.

    Raises:
        UnknownNameError: Unknown task.
        OutputExistsError: ``out`` exists and ``overwrite`` is False.
    """
    script_for(task)
    if video not in VIDEO_FORMATS:
        raise PrvdError(f"unknown view format {video!r}; valid: {', '.join(VIDEO_FORMATS)}")
    if fps <= 0:
        raise PrvdError(f"fps must be positive, got {fps}")
    _check_layout_seed(layout_seed)
    rig = rig or StereoRigSpec()
    out = Path(out)
    if out.exists() and not overwrite:
        raise OutputExistsError(f"{out} exists; pass overwrite=True (--overwrite) to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.partial"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        _write_demo(tmp, task, seed, rig, fps, video, on_frame, layout_seed=layout_seed)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _check_layout_seed(layout_seed: int | None) -> None:
    if layout_seed is None:
        return
    if isinstance(layout_seed, bool) or not isinstance(layout_seed, (int, np.integer)) or layout_seed < 0:
        raise PrvdError(f"layout_seed must be an integer >= 0 or None (the nominal layout), "
                        f"got {layout_seed!r}")


def _check_output(out: Path, overwrite: bool) -> list[Path]:
    """Existing demo dirs in ``out`` that may be replaced; refuses anything else."""
    if not out.exists():
        return []
    if not out.is_dir():
        raise OutputExistsError(f"{out} exists and is not a folder")
    entries = [p for p in out.iterdir()]
    if not entries:
        return []
    if not overwrite:
        raise OutputExistsError(
            f"{out} is not empty; pass --overwrite (overwrite=True) to replace its demos"
        )
    foreign = [p.name for p in entries if not (p / "meta.json").is_file()
               and not p.name.endswith(".partial")]
    if foreign:
        raise OutputExistsError(
            f"refusing to overwrite {out}: it holds entries that are not prvd demo dirs: "
            + ", ".join(sorted(foreign)[:5])
        )
    return demo_dirs(out) if any((p / "meta.json").is_file() for p in entries) else []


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

    Returns:
        Paths of the demo dirs written.
    """
    script_for(task)
    if video not in VIDEO_FORMATS:
        raise PrvdError(f"unknown view format {video!r}; valid: {', '.join(VIDEO_FORMATS)}")
    if demos < 1:
        raise PrvdError(f"demos must be at least 1, got {demos}")
    _check_layout_seed(layout_seed)
    out = Path(out)
    old = _check_output(out, overwrite)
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
                overwrite=True, on_frame=on_frame, layout_seed=layout_seed,
            ))
    finally:
        if bar is not None:
            bar.close()
    for stale in old:
        if stale not in paths:
            shutil.rmtree(stale)
    return paths
