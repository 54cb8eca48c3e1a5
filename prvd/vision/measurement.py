"""Measuring a marker from one blob: its outline centre, how sure that is, or why the blob is no
measurement at all.

The predicted image of the marker sphere (:mod:`prvd.vision.sphere_image`) says how large and
how round the blob must be. Against it each blob is one of:

- **whole**: its outline is the predicted ellipse, nowhere cut (every outline point within
  ``ROUND_TOL`` of the ellipse fitted about the blob's centroid, none on the image border)
  and its area, holes filled, is the predicted area times the marker's learnt fill ratio κ
  to within ``WHOLE_FILL``. It is measured by its centroid with the tracker's pixel noise
  (by the outline's centre if it has holes, such as a specular highlight of another
  colour). Before any of this the blob is opened with a 3x3 cross: compression and noise
  leave one-pixel spurs that would read as bumps.
- **cut**: part of the marker is hidden (by an occluder, another finger or the image
  border) or too dark to segment (the shaded side of a sphere lit from aside), so the
  centroid of the visible part is not the marker's centre. The centre is fitted to the
  visible arc instead: the outline points are mapped by the predicted shape onto a circle of
  known radius, candidate centres come from every pair of outline points (two unit circles
  through both), the candidate that puts most points on the circle and none outside it wins
  (points of the cut lie inside), and Gauss–Newton refines it on its inliers. The radius is
  that of the marker's segmented whole blobs (√κ times the predicted outline's: a rim a
  little darker all round), or, if the visible arc reaches beyond that circle, the predicted
  outline's (the lit side of a sphere lit from aside reaches it, the dark side is lost).
  Its covariance follows from the arc, σ_e² (Σ n nᵀ)⁻¹ over the inliers' normals n, plus the
  centre's sensitivity to the radius, g = −(Σ n nᵀ)⁻¹ Σ n, times the radius's uncertainty,
  plus the scatter of the centres of the rival candidates that fit nearly as well: a short
  or ragged arc (a marker cut by a round finger) admits many circles, constrains the centre
  little across it, and the measurement weighs accordingly.
- **rejected**: too small (``MIN_FILL``), too large (``MAX_FILL``: merged with something of
  the same colour, or not a marker), points outside the fitted circle, or an arc too short
  (``MIN_ARC_DEG``) to fix a centre.

**Edges** (with the frame, :func:`fit_edges`). Colour segmentation loses what is too dark:
under light from above a sphere's lower rim is dim, so its segmented disc is round but ~7 %
smaller and 0.6–1.3 px higher than the marker's image, and passes as whole with a biased
centroid (measured on the ``lab`` conditions against truth). So, wherever the segmentation
may miss the rim (a cut blob, a whole one whose fill is under ``EDGE_KAPPA``, a blob whose
outline fixes no circle), the centre is placed on the image's true edges instead. 32 rays
cross the predicted outline about a start centre (the prediction first, then the blob's
centroid or arc centre). Along each, in linear light (the sRGB transfer function of IEC
61966-2-1: a boundary pixel is an area mix of two radiances there, not in the encoded
values), a pixel p is unmixed as a m̂ + β B: the marker's colour direction m̂ (its blob's
mean) at any brightness a, since shading dims a rim but keeps its hue, and the background B
sampled 2–2.5 px outside. The marker's cover is 1 − β, and its edge is the outermost fall of
the cover through 50 %. Where B is dark or of the marker's hue and nothing unmixes, a dark
background still gives a brightness step from the marker 1.5 px inside. With the radius
fixed, the edge offsets t ≈ n · δc give the centre's shift by least squares, the rays whose
edges lie off the fitted outline (an occluder's boundary, a terminator) left out. A fit must
hold every pixel of the blob within its outline, put ``MIN_EDGE_RAYS`` rays on an arc of
``MIN_EDGE_ARC_DEG`` (``MIN_WHOLE_EDGE_ARC_DEG`` for a whole blob), and distinct fits from
other starts with nearly as many rays widen its covariance. It measures the shaded ``lab``
markers to 0.2 px RMS against truth, against 0.9 px for the outline alone.

Areas are pixel counts, lengths in [px]. Cost: ~20 µs for a whole blob (one contour), up
to ~0.5 ms for a cut one (the candidate pairs), ~0.3 ms more for the edges (CPU time).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np

from .blobs import Blob
from .sphere_image import SphereImage

# A blob is whole when its filled area is κ · predicted area within this fraction (the
# rasterised area of a marker of 5-30 px radius scatters by a few percent about the
# ellipse's, measured on the generator's masks: 0.99-1.04).
WHOLE_FILL = 0.2
# ... and every outline point lies within this [px] of the ellipse fitted about the centroid
# (pixel quantisation of an outline moves points by up to ~0.7 px).
ROUND_TOL = 1.2
# A blob below MIN_FILL of a whole marker's segmented area (κ · predicted area) fixes no
# centre; one above MAX_FILL of the predicted area itself is a merge or another object.
MIN_FILL = 0.2
MAX_FILL = 1.4
# Outline points (pixel centres of the boundary pixels) lie half a pixel inside the outline.
EDGE_INSET = 0.5
# Arc fit: a point is on the circle within this [px]; outside it beyond OUTSIDE_TOL [px].
ARC_TOL = 0.75
OUTSIDE_TOL = 1.5
MIN_ARC_DEG = 100.0  # shorter arcs leave the centre unfixed across them
MIN_ARC_POINTS = 8
MAX_ARC_POINTS = 28  # outline points used for the candidate pairs (evenly spaced)
EDGE_SIGMA = 0.5  # [px] noise of an outline point
OPEN_MIN_AREA = 20  # [px] smaller blobs (a marker of under 2.5 px radius) are not opened
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
RADIUS_SIGMA = 0.04  # relative uncertainty of the predicted radius (κ, depth)
AMBIGUITY_SCORE = 2  # candidates within this many outline points of the best are its rivals
# An outline point's normal from its tangent over ±2 points of a pixel outline scatters by
# ~20 deg; one farther than this from the radial direction is not on the arc.
NORMAL_TOL_DEG = 20.0
_COS_NORMAL = math.cos(math.radians(NORMAL_TOL_DEG))


# Edge refinement (module docstring): rays across the predicted outline, sampled in linear light.
EDGE_RAYS = 32
# A whole blob of a marker whose segmented area is at least this fraction of its image keeps
# its centroid: the segmentation holds the marker's rim all round (clean lighting).
EDGE_KAPPA = 0.95
# [px] offsets along each ray's normal, the outline at 0: half-pixel steps, the 50 % cover
# interpolated between them (bilinear samples vary smoothly over a blurred edge).
_RAY_T = np.arange(-3.0, 2.51, 0.5, dtype=np.float32)
_INSIDE_SAMPLE = 3  # the sample 1.5 px inside: the marker's level for a step edge
_RAY_T3 = _RAY_T[None, :, None]
_ROWS = np.arange(EDGE_RAYS)
_ANGLES = np.arange(EDGE_RAYS) * (2 * math.pi / EDGE_RAYS)
_UNIT = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)
# [px] a fit that moved the centre farther samples its rays again about the new centre (the
# edge offset along a ray is n · δc to within δc²/2r, 0.05 px at 0.75 px and 6 px radius)
EDGE_RESAMPLE = 0.75
_NO_EDGE = 1e9  # a ray's edge offset where it has none
EDGE_SURE_RAYS = 20  # a fit from the prediction with this many rays on its outline needs no rival
# A background darker than this (linear light, 0-1) carries no colour to unmix: ~ sRGB 50 of 255.
UNMIX_FLOOR = 0.03
# ... nor one whose colour lies within this angle [rad] of the marker's (sin of the angle).
UNMIX_MIN_SIN = 0.1
# A step edge against a dark background needs this contrast [linear light] to place its 50 %.
STEP_MIN_CONTRAST = 0.1
EDGE_GATE = 0.75  # [px] a ray's edge farther than this from the fitted outline is not the outline
EDGE_START_GATE = 1.5  # [px] ... and, before the first fit, from the starting outline
EDGE_START_MERGE = 0.5  # [px] starts this close give the same fit: one is tried
EDGE_RIVAL_FRACTION = 0.7  # fits with this fraction of the best's rays on their outline are its rivals
# Fewest rays on the fitted outline, and the shortest arc [deg] they span, that fix a centre
# (10 rays, 120 deg: the old arc fit's 8 points and 100 deg let a fit that followed a drifting
# prediction past, measured on the lab insert demo). A whole blob needs more: where the
# background takes no unmixing all round (a white marker on grey), the step edges left lie on
# the dark side and the blob's centroid is the surer (measured on the clean pick_place demo).
MIN_EDGE_RAYS = 10
MIN_EDGE_ARC_DEG = 120.0
MIN_WHOLE_EDGE_ARC_DEG = 240.0
EDGE_SIGMA_FLOOR = 0.1  # [px] least noise of a ray's edge (rasterisation, blur)
# IEC 61966-2-1 transfer function: 8-bit sRGB to linear light (cameras encode their output so).
_V = np.arange(256) / 255.0
SRGB_TO_LINEAR = np.where(_V <= 0.04045, _V / 12.92, ((_V + 0.055) / 1.055) ** 2.4).astype(np.float32)
_SRGB_LUT = SRGB_TO_LINEAR.reshape(1, 256)  # as cv2.LUT takes it (the same table, one pass in C)
del _V


class EdgeFit(NamedTuple):
    """The outline centre fitted to the true edges of a marker's image.

    Attributes:
        centre: (2,) outline centre in [px].
        covariance: (2, 2) its covariance from the rays in [px²] (pixel noise not included).
        rays: Rays whose edge lies on the fitted outline.
        arc_deg: Angle the rays on the outline span, in [deg].
    """

    centre: np.ndarray
    covariance: np.ndarray
    rays: int
    arc_deg: float


class BlobMeasurement(NamedTuple):
    """A marker's outline centre measured from one blob.

    Attributes:
        centre: (2,) measured outline centre in [px] (the predicted ``SphereImage.centre``'s
            counterpart).
        covariance: (2, 2) its covariance in [px²], the pixel noise included.
        kind: "whole" (centroid) or "cut" (arc fit).
        fill: Filled area over the predicted area (κ for a whole marker).
        arc_deg: Angle of the outline seen, in [deg] (360 for a whole marker).
        inliers: Outline points on the fitted outline.
        edges: Rays whose true edge placed the centre (:func:`fit_edges`); 0 where the
            outline alone did.
    """

    centre: np.ndarray
    covariance: np.ndarray
    kind: str
    fill: float
    arc_deg: float
    inliers: int
    edges: int = 0


def _outline(blob: Blob) -> tuple[np.ndarray, float] | None:
    """(n, 2) outline points in full-image pixels and the filled area in [px] of a blob.

    The mask is opened with a 3x3 cross first (blobs of ``OPEN_MIN_AREA`` pixels or more):
    compression and noise leave one-pixel spurs on an outline that would read as a bump.
    """
    if blob.mask is None:
        return None
    mask = blob.mask.astype(np.uint8)
    if blob.area >= OPEN_MIN_AREA:
        # Outside the box is background (border 0), not OpenCV's default of no erosion there.
        opened = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _CROSS, borderType=cv2.BORDER_CONSTANT,
                                  borderValue=0)
        if cv2.countNonZero(opened):
            mask = opened
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    outline = max(contours, key=len)
    # Pick's theorem: pixels of the filled region = polygon area + boundary points / 2 + 1.
    filled = cv2.contourArea(outline) + len(outline) / 2.0 + 1.0
    contour = outline[:, 0, :] + np.array([blob.bbox[0], blob.bbox[1]], float)
    return contour, filled


def _inverse(S: np.ndarray) -> tuple[np.ndarray, float]:
    """Inverse of a 2x2 shape matrix and its geometric-mean radius √|det S| [px]."""
    det = float(S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0])
    return np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det, math.sqrt(abs(det))


def blob_fill(blob: Blob, predicted: SphereImage) -> float:
    """Filled area of a blob over the predicted area of the whole marker (NaN without a mask)."""
    got = _outline(blob)
    return float("nan") if got is None else got[1] / predicted.area


def measure_blob(
    blob: Blob,
    predicted: SphereImage,
    image_size: tuple[int, int],
    kappa: float = 1.0,
    pixel_sigma: float = 0.5,
    image: np.ndarray | None = None,
) -> BlobMeasurement | None:
    """Measures a marker's outline centre from a blob, or rejects the blob (module docstring).

    Args:
        blob: The blob, with its ``mask``.
        predicted: The marker's predicted image in this view (at the predicted position).
        image_size: (width, height) of the image in [px].
        kappa: The marker's fill ratio in this view: segmented area over predicted area of a
            whole marker (shading at the rim can keep it below 1).
        pixel_sigma: Noise of a whole blob's centroid in [px] per coordinate.
        image: (H, W, 3) uint8 frame the blob was segmented from; with it the centre is placed
            on the image's true edges (:func:`fit_edges`), from the prediction, the blob's
            measurement and its centroid, wherever the segmentation may miss the rim (a cut
            blob, a whole one short of the marker's area, a blob whose outline fixes nothing).

    Returns:
        The :class:`BlobMeasurement`, or None if the blob measures nothing.
    """
    got = _outline(blob)
    if got is None:
        return None
    points, filled = got
    fill = filled / predicted.area
    if not MIN_FILL * kappa <= fill <= MAX_FILL:
        return None
    w, h = image_size
    bx0, by0, bx1, by1 = blob.bbox  # the outline lies in the box: away from the border, none on it
    if bx0 > 0 and by0 > 0 and bx1 < w and by1 < h:
        on_border = np.zeros(len(points), bool)
    else:
        on_border = ((points[:, 0] <= 0) | (points[:, 1] <= 0) | (points[:, 0] >= w - 1)
                     | (points[:, 1] >= h - 1))
    whole = _whole(blob, points, filled, fill, on_border, predicted, kappa, pixel_sigma)
    if whole is not None and (image is None or fill >= EDGE_KAPPA):
        return whole
    if image is not None:
        # From the prediction (and the centroid): the segmentation misses the rim, or the
        # outline is cut.
        starts = [predicted.centre, whole.centre if whole is not None else np.asarray(blob.centroid, float)]
        fit = fit_edges(image, predicted, blob, starts, contain=True)
        if fit is not None and (whole is None or fit.arc_deg >= MIN_WHOLE_EDGE_ARC_DEG):
            covariance = fit.covariance + np.eye(2) * pixel_sigma**2
            if whole is not None:
                return whole._replace(centre=fit.centre, covariance=covariance, edges=fit.rays)
            return BlobMeasurement(fit.centre, covariance, "cut", float(fill), fit.arc_deg, 0, fit.rays)
        if whole is not None:
            return whole
    cut = _cut(points, on_border, fill, predicted, kappa, pixel_sigma)
    if cut is None or image is None:
        return cut
    # The arc's circle is a start of its own: with the prediction far off (a track resumed
    # after an occlusion) it may be the only one near the marker.
    fit = fit_edges(image, predicted, blob, [cut.centre], contain=True)
    if fit is None:
        return cut
    return cut._replace(centre=fit.centre, covariance=fit.covariance + np.eye(2) * pixel_sigma**2,
                        arc_deg=fit.arc_deg, edges=fit.rays)


def _whole(blob: Blob, points: np.ndarray, filled: float, fill: float, on_border: np.ndarray,
           predicted: SphereImage, kappa: float, pixel_sigma: float) -> BlobMeasurement | None:
    """The blob as a whole marker, measured by its centroid, or None if it is not one (cut by
    the border, short of κ's area, or not round)."""
    if on_border.any() or abs(fill / kappa - 1.0) > WHOLE_FILL:
        return None
    S_inv, r = _inverse(predicted.shape * math.sqrt(kappa))  # the segmented outline: u -> c + S u
    centroid = (np.asarray(blob.centroid, float) if filled - blob.area < 0.5
                else points.mean(axis=0))  # holes (highlights): the outline's centre
    q = (points - centroid) @ S_inv.T
    radial = np.sqrt(np.einsum("ij,ij->i", q, q)) * r
    if np.abs(radial - radial.mean()).max() > ROUND_TOL:
        return None
    return BlobMeasurement(centroid, np.eye(2) * pixel_sigma**2, "whole", float(fill), 360.0, len(points))


def _cut(points: np.ndarray, on_border: np.ndarray, fill: float, predicted: SphereImage, kappa: float,
         pixel_sigma: float) -> BlobMeasurement | None:
    """The centre of a cut blob fitted to the visible arc of its outline (module docstring), or
    None if no circle of the marker's size fits it."""
    # Outward normals of the outline from its tangents (the contour is ordered): a point is on
    # the marker's arc only if its normal points away from the circle's centre, which tells a
    # short straight or concave cut from an arc of the marker's radius.
    n = len(points)
    tangent = points[(np.arange(n) + 2) % n] - points[(np.arange(n) - 2) % n]
    outward = np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)
    if np.sum(np.einsum("ij,ij->i", outward, points - points.mean(axis=0))) < 0:
        outward = -outward
    arc, arc_normals = points[~on_border], outward[~on_border]
    if len(arc) < MIN_ARC_POINTS:
        return None
    fit = None
    for scale in dict.fromkeys((math.sqrt(kappa), 1.0)):  # κ's outline, then the full one
        S = predicted.shape * scale
        S_inv, r = _inverse(S)
        rho = max(r - EDGE_INSET, 0.5) / r
        u = (arc - predicted.centre) @ S_inv.T  # the outline in the unit frame, about the prediction
        nu = arc_normals @ S  # normals are covectors: they map by Sᵀ
        nu /= np.maximum(np.linalg.norm(nu, axis=1, keepdims=True), 1e-12)
        fit = _fit_arc(u, nu, rho, ARC_TOL / r, OUTSIDE_TOL / r)
        if fit is not None:
            break
    if fit is None:
        return None
    c_u, inliers, spread = fit
    normals = u[inliers] - c_u
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    angles = np.sort(np.arctan2(normals[:, 1], normals[:, 0]))
    gaps = np.diff(np.concatenate([angles, angles[:1] + 2 * math.pi]))
    arc_deg = math.degrees(2 * math.pi - gaps.max())
    if arc_deg < MIN_ARC_DEG:
        return None
    info = normals.T @ normals
    info_inv = np.linalg.inv(info)
    g = -info_inv @ normals.sum(axis=0)
    cov_u = (EDGE_SIGMA / r) ** 2 * info_inv + (RADIUS_SIGMA * rho) ** 2 * np.outer(g, g) + spread
    centre = predicted.centre + S @ c_u
    covariance = S @ cov_u @ S.T + np.eye(2) * pixel_sigma**2
    return BlobMeasurement(centre, covariance, "cut", float(fill), arc_deg, int(inliers.sum()))


def _fit_arc(
    u: np.ndarray, normals: np.ndarray, rho: float, tol: float, outside_tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Centre (2,) of the circle of radius ``rho`` through most points ``u`` (n, 2) with none
    outside it, the inlier mask, and the (2, 2) scatter of the centres of the candidates that
    fit almost as well (within ``AMBIGUITY_SCORE`` points): a short or ragged arc admits many
    circles, and the measurement must say so. A point is on a circle when it lies within
    ``tol`` of it and its outward normal (``normals``, unit) is within ``NORMAL_TOL_DEG`` of
    the circle's radial direction. None if no candidate has enough inliers."""
    n = len(u)
    pick = np.unique(np.linspace(0, n - 1, min(n, MAX_ARC_POINTS)).round().astype(int))
    q = u[pick]
    i, j = np.triu_indices(len(q), 1)
    chord = q[j] - q[i]
    length = np.linalg.norm(chord, axis=1)
    ok = (length > 0.2 * rho) & (length < 2 * rho)
    if not ok.any():
        return None
    i, j, chord, length = i[ok], j[ok], chord[ok], length[ok]
    mid = 0.5 * (q[i] + q[j])
    perp = np.stack([-chord[:, 1], chord[:, 0]], axis=1) / length[:, None]
    height = np.sqrt(np.maximum(rho * rho - 0.25 * length * length, 0.0))[:, None]
    centres = np.concatenate([mid + height * perp, mid - height * perp])
    radial = u[None, :, :] - centres[:, None, :]  # (candidates, n, 2)
    d = np.linalg.norm(radial, axis=2)
    facing = np.einsum("cnk,nk->cn", radial, normals) >= _COS_NORMAL * d
    on = (np.abs(d - rho) <= tol) & facing
    out = d > rho + outside_tol
    score = on.sum(axis=1) - 4 * out.sum(axis=1)
    best = int(np.argmax(score))
    c = centres[best]
    inliers = on[best]
    if inliers.sum() < MIN_ARC_POINTS or out[best].any():
        return None
    rivals = centres[(score >= score[best] - AMBIGUITY_SCORE) & ~out.any(axis=1)]
    spread = np.cov(rivals.T, bias=True) if len(rivals) > 1 else np.zeros((2, 2))
    for _ in range(5):  # Gauss-Newton on the inliers, radius fixed
        diff = u[inliers] - c
        dist = np.linalg.norm(diff, axis=1)
        n_hat = diff / dist[:, None]
        res = dist - rho
        step = np.linalg.solve(n_hat.T @ n_hat, n_hat.T @ res)
        c = c + step
        if np.max(np.abs(step)) < 1e-6:
            break
    d = np.linalg.norm(u - c, axis=1)
    inliers = (np.abs(d - rho) <= tol) & (np.einsum("nk,nk->n", u - c, normals) >= _COS_NORMAL * d)
    if inliers.sum() < MIN_ARC_POINTS or np.any(d > rho + outside_tol):
        return None
    return c, inliers, spread


def fit_edges(
    image: np.ndarray, predicted: SphereImage, blob: Blob, starts: list[np.ndarray],
    contain: bool = False,
) -> EdgeFit | None:
    """The centre of the predicted outline placed on the true edges of a marker's image.

    Rays cross the outline (the predicted shape about a start centre) along its normals. Along
    each, in linear light, a pixel is a mix p = a m̂ + β B of the marker's colour m̂ (its
    blob's mean, any brightness a: shading darkens a sphere's rim but keeps its colour) and
    the background B beyond the outline, so 1 − β is the marker's cover of the pixel whatever
    the shading. Where B is too dark or too like the marker to unmix, the cover is the
    brightness step from the marker 1.5 px inside. The edge is the outermost 50 % cover. The
    centre then follows by least squares from the rays whose edges lie on the outline (an
    occluder's or a shadow's boundary lies inside it and is left out), the radius fixed.

    Args:
        image: (H, W, 3) uint8 sRGB frame the blob was segmented from.
        predicted: The marker's predicted image (its shape and size are used).
        blob: The blob (its pixels give the marker's colour).
        starts: Centres [px] to start from, the prediction first; the fit with the most rays
            on its outline wins, its covariance widened by the scatter of distinct fits with
            nearly as many.
        contain: Whether a fit must hold every pixel of the blob within its outline (by
            ``OUTSIDE_TOL``): a marker's pixels lie within its image, and a blob that does
            not fit in the marker's outline is not the marker (or not it alone).

    Returns:
        The :class:`EdgeFit`, or None when too few rays, or too short an arc, show an edge.
    """
    S = predicted.shape
    S_inv, r = _inverse(S)
    ray = _rays(S, S_inv, r)
    reach = np.sqrt(np.einsum("ij,ij->i", S, S)) + 3.0 + float(_RAY_T[-1])  # the outline's extent, and more
    starts = [np.asarray(start, float) for start in starts]
    corners = np.array(starts)
    lo = corners.min(axis=0) - reach
    hi = corners.max(axis=0) + reach
    h, w = image.shape[:2]
    x0, y0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    x1, y1 = min(int(hi[0]) + 2, w), min(int(hi[1]) + 2, h)
    if x1 - x0 < 2 or y1 - y0 < 2 or blob.mask is None:
        return None
    linear = cv2.LUT(image[y0:y1, x0:x1], _SRGB_LUT)
    bx0, by0, bx1, by1 = blob.bbox
    mask = blob.mask.view(np.uint8)
    if x0 <= bx0 and y0 <= by0 and bx1 <= x1 and by1 <= y1:
        colour = np.array(cv2.mean(linear[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0], mask)[:3])
    else:
        colour = np.array(cv2.mean(cv2.LUT(image[by0:by1, bx0:bx1], _SRGB_LUT), mask)[:3])
    norm = float(np.linalg.norm(colour))
    if norm <= 0:
        return None
    m_hat = (colour / norm).astype(np.float32)  # the crop's precision: no mixed-type products
    offset = np.array([x0, y0], float)
    if contain:
        # The farthest pixel from a centre in the outline's metric is a corner of the blob's
        # convex hull (the metric is convex): the hull's points stand for all the pixels.
        hull = cv2.convexHull(cv2.findNonZero(mask))[:, 0, :]
        pixels = (hull + (bx0, by0)).astype(float)
    fits: list[EdgeFit] = []
    tried: list[np.ndarray] = []
    for start in starts:
        if any(np.linalg.norm(start - t) < EDGE_START_MERGE for t in tried):
            continue
        tried.append(start)
        fit = _fit_edges_from(linear, offset, start, S, ray, m_hat)
        if fit is not None and contain:
            q = (pixels - fit.centre) @ S_inv.T
            if math.sqrt(float(np.einsum("ij,ij->i", q, q).max())) * r > r + OUTSIDE_TOL:
                fit = None
        if fit is not None:
            fits.append(fit)
            if len(tried) == 1 and fit.rays >= EDGE_SURE_RAYS:
                return fit
    if not fits:
        return None
    most = max(f.rays for f in fits)
    # Distinct outlines that fit nearly as well (a marker cut by two straight edges can pass
    # for an arc): their scatter about the best joins its covariance, so the filter leans on
    # the prediction and the other view.
    rivals = [f for f in fits if f.rays >= EDGE_RIVAL_FRACTION * most]
    best = max(rivals, key=lambda f: f.rays)
    if all(np.linalg.norm(f.centre - best.centre) <= EDGE_GATE for f in rivals):
        return best
    spread = np.mean([np.outer(f.centre - best.centre, f.centre - best.centre) for f in rivals], axis=0)
    return best._replace(covariance=best.covariance + spread)


class _Rays(NamedTuple):
    """The rays of one predicted outline, about a centre at the origin.

    Attributes:
        samples: (rays, samples, 2) the sample points in [px]: the outline's points plus the
            offsets ``_RAY_T`` along the normals.
        normals: (rays, 2) unit outward normals.
        radius: The outline's geometric-mean radius √|det S| in [px].
    """

    samples: np.ndarray
    normals: np.ndarray
    radius: float


def _rays(S: np.ndarray, S_inv: np.ndarray, radius: float) -> _Rays:
    """The rays across the outline u -> S u (``EDGE_RAYS`` of them, evenly spaced in u)."""
    normals = _UNIT @ S_inv  # normals of the ellipse c + S u map by S⁻ᵀ
    normals /= np.sqrt(np.einsum("ij,ij->i", normals, normals))[:, None]
    samples = _RAY_T3 * normals[:, None, :]
    samples += (_UNIT @ S.T)[:, None, :]
    return _Rays(samples, normals, radius)


def _ray_edges(linear: np.ndarray, offset: np.ndarray, centre: np.ndarray, ray: _Rays,
               m_hat: np.ndarray) -> np.ndarray:
    """(rays,) offset [px] of the edge along each ray's normal from the outline about ``centre``
    (``_NO_EDGE``: none, or the ray leaves the image crop ``linear`` whose corner is ``offset``)."""
    maps = (ray.samples + (centre - offset)).astype(np.float32)
    h, w = linear.shape[:2]
    ends = maps[:, ::maps.shape[1] - 1]  # (rays, 2, 2): a ray is a segment, its extremes its ends
    inside = ((ends >= 0) & (ends <= (w - 1, h - 1))).all(axis=(1, 2))
    profile = cv2.remap(linear, maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    B = profile[:, -2:].sum(axis=1)
    B *= 0.5  # (rays, 3): 2-2.5 px outside
    step = profile[:, _INSIDE_SAMPLE] - B
    bb = np.einsum("ij,ij->i", B, B)
    contrast = np.einsum("ij,ij->i", step, step)
    bs = np.einsum("ij,ij->i", B, step)
    mb = B @ m_hat
    det = bb - mb * mb  # Gram determinant of (m̂, B), |m̂| = 1
    unmix = (bb >= UNMIX_FLOOR**2) & (det >= UNMIX_MIN_SIN**2 * bb)
    # The cover is linear in the pixel, p · W + c: unmixed, 1 − p·(B − (m̂·B) m̂)/det; as a
    # step, (p − B)·step/|step|².
    den = np.maximum(np.where(unmix, det, contrast), 1e-12)
    W = np.where(unmix[:, None], mb[:, None] * m_hat - B, step)
    W /= den[:, None]
    c = np.where(unmix, 1.0, -bs / den)
    cover = np.einsum("ntk,nk->nt", profile, W)
    cover += c[:, None]
    usable = inside & (unmix | ((bb < UNMIX_FLOOR**2) & (contrast >= STEP_MIN_CONTRAST**2)))
    # The outermost fall of the cover through 50 %, interpolated.
    above = cover >= 0.5
    cross = above[:, :-1] > above[:, 1:]
    last = cross.shape[1] - 1 - np.argmax(cross[:, ::-1], axis=1)
    a, b = cover[_ROWS, last], cover[_ROWS, last + 1]
    t = _RAY_T[last] + (a - 0.5) / np.maximum(a - b, 1e-12) * float(_RAY_T[1] - _RAY_T[0])
    return np.where(usable & cross.any(axis=1), t, _NO_EDGE)


def _shift(ray: _Rays, t: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Least-squares shift δc [px] of the outline's centre from edge offsets t ≈ n · δc."""
    A = ray.normals[on]
    (xx, xy), (_, yy) = A.T @ A
    gx, gy = t[on] @ A
    det = xx * yy - xy * xy
    return np.array([yy * gx - xy * gy, xx * gy - xy * gx]) / det


def _fit_edges_from(linear: np.ndarray, offset: np.ndarray, start: np.ndarray, S: np.ndarray,
                    ray: _Rays, m_hat: np.ndarray) -> EdgeFit | None:
    """:func:`fit_edges` from one start: rays about the start, a robust least-squares fit of the
    centre's shift, and rays again about the shifted centre if it moved far
    (``EDGE_RESAMPLE``)."""
    centre = start.copy()
    normals = ray.normals
    gate = EDGE_START_GATE
    for _ in range(2):
        t = _ray_edges(linear, offset, centre, ray, m_hat)
        on = np.abs(t) <= gate
        n_on = np.count_nonzero(on)
        shift = np.zeros(2)
        for _ in range(4):
            if n_on < MIN_EDGE_RAYS:
                return None
            shift = _shift(ray, t, on)
            kept = on & (np.abs(t - normals @ shift) <= EDGE_GATE)
            n_kept = np.count_nonzero(kept)
            if n_kept == n_on:  # kept lies within on: the same rays
                break
            on, n_on = kept, n_kept
        if n_on < MIN_EDGE_RAYS:
            return None
        centre = centre + shift
        gate = EDGE_GATE
        if abs(shift[0]) <= EDGE_RESAMPLE and abs(shift[1]) <= EDGE_RESAMPLE:
            break
    idx = np.flatnonzero(on)
    largest_gap = max(int(np.max(np.diff(idx))) if len(idx) > 1 else 0, int(idx[0] + len(on) - idx[-1]))
    arc_deg = 360.0 * (1.0 - (largest_gap - 1) / len(on))
    if arc_deg < MIN_EDGE_ARC_DEG:
        return None
    A = normals[on]
    residual = t[on] - A @ shift
    (xx, xy), (_, yy) = A.T @ A
    info_inv = np.array([[yy, -xy], [-xy, xx]]) / (xx * yy - xy * xy)
    sigma2 = max(float(residual @ residual) / max(n_on - 2, 1), EDGE_SIGMA_FLOOR**2)
    g = -info_inv @ A.sum(axis=0)  # the centre's shift per pixel of radius error
    covariance = sigma2 * info_inv + (RADIUS_SIGMA * ray.radius) ** 2 * np.outer(g, g)
    return EdgeFit(centre, covariance, n_on, arc_deg)
