"""The edge placement of a marker's centre (prvd.vision.measurement.fit_edges) on images of a
shaded sphere rendered here in closed form: Lambertian shading in linear light, the pixel the
mean of 8x8 samples (its area mix), encoded to 8-bit sRGB as a camera does. The centre is
known exactly, so each estimate is checked against it."""

import math

import numpy as np
import pytest

from prvd.vision.blobs import find_blobs
from prvd.vision.measurement import BlobMeasurement, fit_edges, measure_blob
from prvd.vision.sphere_image import SphereImage

SIZE = 48  # [px] image side
RADIUS = 6.0  # [px] the marker's image radius (a 10 mm marker 1.4 m from a 640x480 camera)
SAMPLES = 8  # per pixel side: the area mix of a boundary pixel to 1/64
# Light from above and in front (camera frame: x right, y down, z into the scene): the lower
# rim is lit by the ambient term alone.
LIGHT = np.array([0.0, -0.6, -0.8])
AMBIENT = 0.12
MARKER = np.array([0.05, 0.12, 0.85])  # linear albedo: a blue marker
BACKGROUND = np.array([0.30, 0.22, 0.32])  # linear: the lilac table of the lab conditions


def _srgb(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 encoding of linear light in [0, 1] to 8 bits."""
    v = np.clip(linear, 0.0, 1.0)
    encoded = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)
    return np.round(255 * encoded).astype(np.uint8)


def _render(centre: np.ndarray, occluder_x: float | None = None) -> np.ndarray:
    """(SIZE, SIZE, 3) uint8 image of the shaded sphere about ``centre`` [px] on the background;
    with ``occluder_x``, a grey card in front hides everything right of that column [px]."""
    offsets = (np.arange(SAMPLES) + 0.5) / SAMPLES - 0.5
    ys, xs = np.mgrid[0:SIZE, 0:SIZE].astype(float)
    x = xs[..., None, None] + offsets[None, None, None, :]
    y = ys[..., None, None] + offsets[None, None, :, None]
    qx, qy = (x - centre[0]) / RADIUS, (y - centre[1]) / RADIUS
    rho2 = qx * qx + qy * qy
    inside = rho2 < 1.0
    nz = -np.sqrt(np.clip(1.0 - rho2, 0.0, 1.0))
    light = LIGHT / np.linalg.norm(LIGHT)
    shade = AMBIENT + np.clip(qx * light[0] + qy * light[1] + nz * light[2], 0.0, None)
    radiance = np.where(inside[..., None], shade[..., None] * MARKER, BACKGROUND)
    if occluder_x is not None:
        radiance = np.where((x >= occluder_x)[..., None], np.array([0.5, 0.5, 0.5]), radiance)
    return _srgb(radiance.mean(axis=(2, 3)))


def _segment(image: np.ndarray) -> np.ndarray:
    """The marker's pixels as a colour model takes them: near its lit colour in sRGB (the dim
    rim falls out, as under the lab lights)."""
    lit = _srgb(MARKER * (AMBIENT + 0.75)).astype(float)
    return np.linalg.norm(image.astype(float) - lit, axis=2) < 70.0


def _predicted(centre: np.ndarray) -> SphereImage:
    """The marker's predicted image about ``centre`` [px] (a fronto-parallel sphere: a circle)."""
    return SphereImage(centre=np.asarray(centre, float), projected=np.asarray(centre, float),
                       shape=np.eye(2) * RADIUS, area=math.pi * RADIUS**2, radius=RADIUS)


TRUE_CENTRE = np.array([23.37, 24.61])
# The filter's prediction is off by about its pixel standard deviation (~0.5-1 px when tracking).
PREDICTION = TRUE_CENTRE + np.array([0.6, -0.5])
# Tolerance on the centre [px]: a ray's 50 % cover falls where the edge is to within the 1/64
# area quantisation and the 8-bit rounding (~0.05 px), and the bilinear profile's curvature
# across a 6 px circle moves it by about (0.5 px)² / (2 · 6 px) = 0.02 px; 0.15 px is well
# above both, and far below the segmented centroid's bias (the first test asserts it is 0.5 px
# or more).
TOLERANCE = 0.15


def _blob(image: np.ndarray):
    blobs = find_blobs(_segment(image))
    assert blobs, "the segmentation found no blob"
    return blobs[0]


def test_shaded_marker_centre_is_placed_on_its_true_edges():
    image = _render(TRUE_CENTRE)
    blob = _blob(image)
    predicted = _predicted(PREDICTION)
    fill = blob.area / predicted.area
    assert fill < 0.9  # the dim rim is lost to the segmentation
    # As the tracker learns it, the marker's fill ratio is that of its whole segmented blob.
    outline_only = measure_blob(blob, predicted, (SIZE, SIZE), kappa=fill)
    assert outline_only is not None and outline_only.kind == "whole"
    bias = outline_only.centre - TRUE_CENTRE
    assert bias[1] < -0.5  # the segmented disc sits high: its lower rim is missing
    edges = measure_blob(blob, predicted, (SIZE, SIZE), kappa=fill, image=image)
    assert isinstance(edges, BlobMeasurement) and edges.kind == "whole" and edges.edges >= 24
    assert np.linalg.norm(edges.centre - TRUE_CENTRE) <= TOLERANCE, edges.centre - TRUE_CENTRE
    # The covariance covers the error (3 sigma per axis, the pixel noise included).
    sd = np.sqrt(np.diag(edges.covariance))
    assert np.all(np.abs(edges.centre - TRUE_CENTRE) <= 3 * sd)


@pytest.mark.parametrize("occluder_x", [TRUE_CENTRE[0] + 1.0, TRUE_CENTRE[0] - 1.5])
def test_partly_hidden_shaded_marker_is_placed_on_its_visible_edges(occluder_x):
    """A card hides the right 40-60 % of the marker: its boundary is an edge too, but inside the
    marker's outline, so it is left out."""
    image = _render(TRUE_CENTRE, occluder_x=occluder_x)
    blob = _blob(image)
    predicted = _predicted(PREDICTION)
    centroid_error = np.linalg.norm(np.asarray(blob.centroid) - TRUE_CENTRE)
    assert centroid_error > 1.0
    fit = fit_edges(image, predicted, blob, [predicted.centre])
    assert fit is not None and 120.0 <= fit.arc_deg <= 250.0
    assert np.linalg.norm(fit.centre - TRUE_CENTRE) <= 2 * TOLERANCE, fit.centre - TRUE_CENTRE
    measured = measure_blob(blob, predicted, (SIZE, SIZE), kappa=0.8, image=image)
    assert measured is not None and measured.kind == "cut"
    assert np.linalg.norm(measured.centre - TRUE_CENTRE) <= 2 * TOLERANCE


def test_square_of_the_marker_colour_is_no_measurement():
    """A square patch of the marker's colour and width: rays at its sides meet edges near the
    predicted circle, but its corners stand outside any circle of the marker's size."""
    image = np.tile(_srgb(BACKGROUND), (SIZE, SIZE, 1))
    lo, hi = np.round(TRUE_CENTRE - RADIUS).astype(int), np.round(TRUE_CENTRE + RADIUS).astype(int)
    image[lo[1]:hi[1], lo[0]:hi[0]] = _srgb(MARKER * (AMBIENT + 0.75))
    blob = _blob(image)
    predicted = _predicted(PREDICTION)
    assert measure_blob(blob, predicted, (SIZE, SIZE), kappa=1.0, image=image) is None
