"""Overlay video of the tracker's work: both views side by side with, for every marker, what
the tracker searched, saw, predicted and concluded. A person checks a tracker by watching it.

Drawn per marker and view (the marker's name beside it):

- its search **window**, a rectangle in the marker's **status colour** (both views green,
  one view amber, predicted orange, lost red; the legend at the bottom);
- the **measurement** the IEKF was updated with, a magenta dot (with a ring when the marker
  was partly hidden and its centre fitted to the visible arc);
- the IEKF's **prediction**, a cyan cross;
- the **reprojection of the 3-D estimate**, a circle of the marker's predicted image radius
  in the status colour;

and per frame the frame number and time. Colours are RGB here; OpenCV's writer gets BGR.
Cost: ~1 ms a stereo frame to draw at 640x480, plus the video encoder's time.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import PrvdError
from ..markers import MarkerSet
from ..tracks import STATUS_NAMES
from .frame_report import FrameReport

STATUS_RGB = ((0, 200, 0), (255, 190, 0), (255, 110, 0), (230, 0, 0))  # both, one, predicted, lost
MEASURED_RGB = (255, 0, 255)
PREDICTED_RGB = (0, 255, 255)
TEXT_RGB = (255, 255, 255)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _point(p: np.ndarray) -> tuple[int, int] | None:
    """Integer pixel of a float pixel (OpenCV convention), None if not finite."""
    if not np.all(np.isfinite(p)):
        return None
    return int(round(float(p[0]))), int(round(float(p[1])))


def _label(image: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.4) -> None:
    (w, h), base = cv2.getTextSize(text, FONT, scale, 1)
    x, y = org
    cv2.rectangle(image, (x - 1, y - h - 2), (x + w + 1, y + base), (0, 0, 0), -1)
    cv2.putText(image, text, (x, y), FONT, scale, TEXT_RGB, 1, cv2.LINE_AA)


def compose(report: FrameReport, frames: list[np.ndarray], markers: MarkerSet,
            crops: list[tuple[int, int, int, int]] | None = None) -> np.ndarray:
    """The overlay of one stereo frame: (h, C·w, 3) uint8 RGB, the views side by side.

    Args:
        report: The tracker's report of the frame.
        frames: The C views (h, w, 3) uint8 RGB.
        markers: The marker set (names).
        crops: Per view, a box (x0, y0, x1, y1) in [px] to cut out after drawing (all of one
            size), to show the hand larger; the whole views when None.
    """
    views = []
    for c, frame in enumerate(frames):
        image = np.ascontiguousarray(frame, dtype=np.uint8).copy()
        # Names first, so that no name hides a window's edge drawn after it.
        for m, marker in enumerate(markers):
            view = report.views[m][c]
            anchor = _point(view.estimate) or _point(view.measured) or _point(view.predicted)
            if view.window is not None and not view.window.empty:
                anchor = (view.window.x0, view.window.y0)
            if anchor is not None:
                x = int(np.clip(anchor[0], 0, image.shape[1] - 40))
                y = int(np.clip(anchor[1] - 4, 10, image.shape[0] - 2))
                _label(image, marker.name, (x, y), 0.35)
        for m in range(len(markers)):
            view = report.views[m][c]
            colour = STATUS_RGB[int(report.status[m])]
            if view.window is not None and not view.window.empty:
                w = view.window
                cv2.rectangle(image, (w.x0, w.y0), (w.x1 - 1, w.y1 - 1), colour, 1)
            estimate = _point(view.estimate)
            if estimate is not None:
                radius = view.radius if np.isfinite(view.radius) else 6.0
                cv2.circle(image, estimate, max(2, int(round(radius))), colour, 1, cv2.LINE_AA)
            predicted = _point(view.predicted)
            if predicted is not None:
                cv2.drawMarker(image, predicted, PREDICTED_RGB, cv2.MARKER_CROSS, 9, 1)
            measured = _point(view.measured)
            if measured is not None:
                cv2.circle(image, measured, 3, (0, 0, 0), -1)
                cv2.circle(image, measured, 2, MEASURED_RGB, -1)
                if view.kind == "cut":
                    cv2.circle(image, measured, 5, MEASURED_RGB, 1, cv2.LINE_AA)
        if crops is not None:
            x0, y0, x1, y1 = crops[c]
            image = image[y0:y1, x0:x1]
        views.append(image)
    out = np.concatenate(views, axis=1)
    _label(out, f"frame {report.index}   t = {report.time:.3f} s", (6, 16), 0.5)
    x = 6
    for name, rgb in zip(STATUS_NAMES, STATUS_RGB):
        cv2.rectangle(out, (x, out.shape[0] - 14), (x + 10, out.shape[0] - 4), rgb, -1)
        _label(out, name, (x + 14, out.shape[0] - 4), 0.4)
        x += 24 + cv2.getTextSize(name, FONT, 0.4, 1)[0][0]
    for text, rgb in (("measured", MEASURED_RGB), ("IEKF prediction", PREDICTED_RGB)):
        cv2.circle(out, (x + 5, out.shape[0] - 9), 3, rgb, -1)
        _label(out, text, (x + 12, out.shape[0] - 4), 0.4)
        x += 22 + cv2.getTextSize(text, FONT, 0.4, 1)[0][0]
    _label(out, "circle: 3-D estimate reprojected", (x, out.shape[0] - 4), 0.4)
    return out


class OverlayWriter:
    """Writes overlay frames to a video file (mp4 through OpenCV's ``mp4v`` codec).

    Args:
        path: The video file to write.
        markers: The marker set (names).
        fps: Frame rate in [Hz].

    Raises:
        PrvdError: OpenCV cannot open a writer for ``path``.
    """

    def __init__(self, path: str | Path, markers: MarkerSet, fps: float):
        self.path = Path(path)
        self.markers = markers
        self.fps = float(fps)
        self._writer: cv2.VideoWriter | None = None
        self.frames = 0

    def add(self, report: FrameReport, frames: list[np.ndarray]) -> None:
        """Draws and writes the overlay of one stereo frame."""
        image = compose(report, frames, self.markers)
        if self._writer is None:
            h, w = image.shape[:2]
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._writer.isOpened():
                raise PrvdError(f"{self.path}: OpenCV cannot write a video here (mp4v); give a path "
                                "ending in .mp4 in a writable folder")
        self._writer.write(np.ascontiguousarray(image[:, :, ::-1]))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None

    def __enter__(self) -> OverlayWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
