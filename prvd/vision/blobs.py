"""Marker blobs: connected components of a marker's pixels, with sub-pixel centroids."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import PrvdError


@dataclass(frozen=True)
class Window:
    """A pixel box of an image: columns [x0, x1), rows [y0, y1)."""

    x0: int
    y0: int
    x1: int
    y1: int

    @classmethod
    def around(cls, centre: np.ndarray, half_w: float, half_h: float, width: int, height: int) -> Window:
        """The box of half-size (half_w, half_h) [px] around ``centre``, clipped to the image."""
        u, v, half_w, half_h = float(centre[0]), float(centre[1]), float(half_w), float(half_h)
        if not all(map(math.isfinite, (u, v, half_w, half_h))):
            raise PrvdError(f"a window needs a finite centre and half-size [px], got centre ({u}, {v}) "
                            f"and half-size ({half_w}, {half_h})")
        x0 = min(max(math.floor(u - half_w), 0), width)
        x1 = min(max(math.ceil(u + half_w) + 1, 0), width)
        y0 = min(max(math.floor(v - half_h), 0), height)
        y1 = min(max(math.ceil(v + half_h) + 1, 0), height)
        return cls(x0, y0, max(x0, x1), max(y0, y1))

    @classmethod
    def full(cls, width: int, height: int) -> Window:
        return cls(0, 0, width, height)

    @property
    def empty(self) -> bool:
        return self.x1 <= self.x0 or self.y1 <= self.y0

    @property
    def area(self) -> int:
        return max(0, self.x1 - self.x0) * max(0, self.y1 - self.y0)

    def crop(self, image: np.ndarray) -> np.ndarray:
        return image[self.y0 : self.y1, self.x0 : self.x1]


@dataclass(frozen=True)
class Blob:
    """A connected set of a marker's pixels.

    Attributes:
        centroid: (2,) mean pixel position (u, v) in [px], OpenCV convention (pixel (0, 0) is
            the centre of the top-left pixel), in full-image coordinates.
        area: Number of pixels.
        bbox: (x0, y0, x1, y1) bounding box in full-image pixels, end exclusive.
        mean_rgb: (3,) mean colour of the blob's pixels, when the image was given.
        mask: (y1 - y0, x1 - x0) bool: the blob's own pixels within its bounding box.
    """

    centroid: np.ndarray
    area: int
    bbox: tuple[int, int, int, int]
    mean_rgb: np.ndarray | None = None
    mask: np.ndarray | None = None

    def touches(self, window: Window, image_size: tuple[int, int] | None = None) -> bool:
        """Whether the blob reaches an edge of the window (it may be cut off there).

        With ``image_size`` (width, height), window edges on the image border do not count:
        a blob there is cut by the image, not by the window.
        """
        x0, y0, x1, y1 = self.bbox
        w, h = image_size if image_size else (None, None)
        return ((x0 <= window.x0 and window.x0 > 0) or (y0 <= window.y0 and window.y0 > 0)
                or (x1 >= window.x1 and (w is None or window.x1 < w))
                or (y1 >= window.y1 and (h is None or window.y1 < h)))


def find_blobs(
    mask: np.ndarray, window: Window | None = None, min_area: int = 3, image: np.ndarray | None = None
) -> list[Blob]:
    """Connected components (8-connected) of a boolean mask, largest first.

    Args:
        mask: (h, w) boolean mask of a marker's pixels, the crop of ``window``.
        window: Where the mask sits in the full image; the whole image when None.
        min_area: Smallest blob kept, in [px].
        image: (h, w, 3) the crop's colours, to give each blob its mean colour.
    """
    x_off, y_off = (window.x0, window.y0) if window is not None else (0, 0)
    if mask.size == 0:
        return []
    mask8 = mask.view(np.uint8) if mask.dtype == bool and mask.flags.c_contiguous else mask.astype(np.uint8)
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask8, connectivity=8)
    if n == 1:
        return []
    means = None
    if image is not None:
        flat = labels.ravel()
        counts = np.maximum(np.bincount(flat, minlength=n), 1)
        means = np.stack([np.bincount(flat, weights=image[..., c].ravel().astype(float), minlength=n)
                          for c in range(3)], axis=1) / counts[:, None]
    blobs = []
    for i in range(1, n):
        area = int(stats[i, cv2.CC_STAT_AREA])
        if area < min_area:
            continue
        x, y = int(stats[i, cv2.CC_STAT_LEFT]), int(stats[i, cv2.CC_STAT_TOP])
        w, h = int(stats[i, cv2.CC_STAT_WIDTH]), int(stats[i, cv2.CC_STAT_HEIGHT])
        blobs.append(Blob(
            centroid=np.array([centroids[i, 0] + x_off, centroids[i, 1] + y_off]),
            area=area,
            bbox=(x + x_off, y + y_off, x + w + x_off, y + h + y_off),
            mean_rgb=None if means is None else means[i],
            mask=labels[y : y + h, x : x + w] == i,
        ))
    blobs.sort(key=lambda b: -b.area)
    return blobs
