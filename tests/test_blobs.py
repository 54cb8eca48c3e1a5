"""Marker blobs and windows: connected components, centroids in full-image pixels, clipping."""

import numpy as np
import pytest

from prvd.errors import PrvdError
from prvd.vision.blobs import Window, find_blobs


def test_window_around_clips_to_the_image_and_contains_its_centre():
    w = Window.around(np.array([100.3, 200.7]), 29.5, 10.2, 640, 480)
    assert (w.x0, w.y0, w.x1, w.y1) == (70, 190, 131, 212)
    corner = Window.around(np.array([3.0, 478.0]), 10.0, 10.0, 640, 480)
    assert (corner.x0, corner.y0, corner.x1, corner.y1) == (0, 468, 14, 480)
    outside = Window.around(np.array([-50.0, 100.0]), 10.0, 10.0, 640, 480)
    assert outside.empty and outside.area == 0
    with pytest.raises(PrvdError, match="finite centre"):
        Window.around(np.array([np.nan, 1.0]), 5.0, 5.0, 640, 480)


def test_blobs_in_a_window_are_found_largest_first_at_their_centres():
    """Two discs in a crop: the centroid of a pixel disc symmetric about (u, v) is (u, v)
    exactly; sizes order the blobs and specks under min_area are dropped."""
    window = Window(200, 100, 280, 160)
    y, x = np.mgrid[window.y0:window.y1, window.x0:window.x1]
    mask = ((x - 230) ** 2 + (y - 130) ** 2 <= 81) | ((x - 265) ** 2 + (y - 140) ** 2 <= 16)
    mask[2, 2] = True  # a one-pixel speck
    blobs = find_blobs(mask, window, min_area=3)
    assert [b.area for b in blobs] == [int(((x - 230) ** 2 + (y - 130) ** 2 <= 81).sum()),
                                       int(((x - 265) ** 2 + (y - 140) ** 2 <= 16).sum())]
    np.testing.assert_allclose(blobs[0].centroid, [230.0, 130.0], atol=1e-9)
    np.testing.assert_allclose(blobs[1].centroid, [265.0, 140.0], atol=1e-9)
    x0, y0, x1, y1 = blobs[0].bbox
    assert (x0, y0, x1, y1) == (221, 121, 240, 140)
    assert blobs[0].mask.shape == (y1 - y0, x1 - x0) and blobs[0].mask.sum() == blobs[0].area
    assert find_blobs(np.zeros((5, 5), bool)) == []
    assert find_blobs(mask[:, ::2], window) != []  # a strided view is copied, not misread
