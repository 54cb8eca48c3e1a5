"""Edits of generated demos for the tracking tests: a copy of a demo dir, its PNG frames
repainted, and discs of a marker's own rendered colour fixed in the world."""

import shutil

import cv2
import numpy as np

from prvd.demo import DemoReader, frame_name


def copy_demo(demo_dir, dest) -> DemoReader:
    """A copy of the demo dir ``demo_dir`` at ``dest``, to repaint."""
    shutil.copytree(demo_dir, dest)
    return DemoReader(dest)


def paint_frames(demo: DemoReader, frames, paint, cameras=None) -> None:
    """Rewrites PNG frames: ``paint(rgb, camera, k)`` edits an RGB copy in place."""
    for cam in cameras or demo.cameras:
        for k in frames:
            path = demo.path / cam / frame_name(k)
            rgb = cv2.imread(str(path))[:, :, ::-1].copy()
            paint(rgb, cam, k)
            cv2.imwrite(str(path), np.ascontiguousarray(rgb[:, :, ::-1]))


def rendered_colour(demo: DemoReader, m: int) -> tuple[int, int, int]:
    """Marker ``m``'s median RGB in the first frame of the first view, as rendered."""
    cam = demo.cameras[0]
    first = next(demo.frames(cam))
    return tuple(int(c) for c in np.median(first[demo.mask(cam, 0) == m + 1], axis=0))


def paint_disc(demo: DemoReader, rgb: np.ndarray, camera: str, spot: np.ndarray, radius: float,
               colour) -> None:
    """Draws in ``rgb`` (the view of ``camera``) the disc a sphere of ``radius`` [m] at the world
    point ``spot`` [m] shows: centred on its projection, ``f r / z`` px across its radius."""
    cam = demo.rig.camera(camera)
    u, v = cam.project(spot)
    r = cam.K[0, 0] * radius / cam.to_camera(spot)[2]
    cv2.circle(rgb, (int(round(u)), int(round(v))), int(round(r)), tuple(int(x) for x in colour), -1)


def hand_moved(truth, markers, travel: float) -> int:
    """The first frame at which the wrist marker is ``travel`` [m] from where it started."""
    wrist = truth["markers"][:, markers.index("wrist")]
    return int(np.argmax(np.linalg.norm(wrist - wrist[0], axis=1) > travel))
