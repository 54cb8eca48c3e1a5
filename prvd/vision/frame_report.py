"""What the tracker did in one stereo frame, marker by marker and view by view: the record an
overlay video draws (:mod:`prvd.vision.overlay`) so that a person can check the tracker.

Pixels follow the rig's OpenCV convention (pixel (0, 0) is the centre of the top-left pixel);
NaN where there is nothing to show.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .blobs import Window


class MarkerView(NamedTuple):
    """One marker in one view.

    Attributes:
        window: The search window segmented for the marker (None: the marker was searched
            for in the whole frame, or not at all).
        predicted: (2,) the IEKF's predicted pixel (projection of the predicted position)
            in [px].
        measured: (2,) the measurement the filter was updated with, as the projection of the
            marker's centre, in [px].
        kind: How it was measured: "whole" (centroid), "cut" (arc fit to a partly hidden
            blob), "search" (found by a full-frame search) or "" (not measured).
        estimate: (2,) reprojection of the 3-D estimate after the update in [px].
        radius: Predicted radius of the marker's image in [px].
    """

    window: Window | None
    predicted: np.ndarray
    measured: np.ndarray
    kind: str
    estimate: np.ndarray
    radius: float


class FrameReport(NamedTuple):
    """The tracker's work in one stereo frame.

    Attributes:
        index: Frame index.
        time: Frame time in [s].
        status: (M,) status codes (``prvd.tracks``) of the markers.
        views: ``views[m][c]``: marker m in camera c.
    """

    index: int
    time: float
    status: np.ndarray
    views: list[list[MarkerView]]


def nothing_seen(window: Window | None = None, radius: float = float("nan")) -> MarkerView:
    """A :class:`MarkerView` with no prediction, measurement or estimate."""
    nan = np.full(2, np.nan)
    return MarkerView(window, nan, nan, "", nan, radius)
