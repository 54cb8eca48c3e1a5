"""Triangulation of a point seen by two or more calibrated cameras, and the stereo depth floor.

A point is first found by the linear DLT on undistorted normalised coordinates
(Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., sec. 12.2), then refined by
Gauss–Newton on the reprojection error through the full camera model, lens distortion
included (the maximum-likelihood estimate under equal, independent pixel noise).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import PrvdError
from ..rig import Camera


def _check_pixels(cameras: Sequence[Camera], pixels: np.ndarray, leading: int) -> np.ndarray:
    pixels = np.asarray(pixels, dtype=float)
    expected = "(C, 2)" if leading == 0 else "(N, C, 2)"
    if pixels.ndim != leading + 2 or pixels.shape[-2:] != (len(cameras), 2):
        raise PrvdError(
            f"pixels must have shape {expected} with C = {len(cameras)} cameras, got {pixels.shape}"
        )
    return pixels


def _dlt(cameras: Sequence[Camera], normalised: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Linear triangulation of (N, C, 2) normalised points; rows of unseen views are zeroed."""
    n = normalised.shape[0]
    rows = np.zeros((n, 2 * len(cameras), 4))
    for c, cam in enumerate(cameras):
        P = np.hstack([cam.R, cam.t[:, None]])  # [R | t]: normalised camera matrix
        x = np.where(valid[:, c], normalised[:, c, 0], 0.0)[:, None]
        y = np.where(valid[:, c], normalised[:, c, 1], 0.0)[:, None]
        w = valid[:, c, None].astype(float)
        rows[:, 2 * c] = w * (x * P[2] - P[0])
        rows[:, 2 * c + 1] = w * (y * P[2] - P[1])
    # Scale each row to unit norm so near and far views weigh alike in the algebraic error.
    norms = np.linalg.norm(rows, axis=-1, keepdims=True)
    rows = np.divide(rows, norms, out=np.zeros_like(rows), where=norms > 0)
    _, _, vt = np.linalg.svd(rows)
    X = vt[:, -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return X[:, :3] / X[:, 3:4]


def triangulate_many(
    cameras: Sequence[Camera], pixels: np.ndarray, *, iterations: int = 10, tol: float = 1e-12
) -> np.ndarray:
    """Triangulates N points, each seen in any two or more of the cameras.

    Args:
        cameras: The C calibrated cameras.
        pixels: (N, C, 2) pixel coordinates in [px]; a NaN row means the point was not
            seen in that view.
        iterations: Maximum Gauss–Newton steps of the refinement.
        tol: Stop once every point moved less than this in a step, in [m].

    Returns:
        (N, 3) points in the world frame in [m]; NaN for points seen in fewer than two
        views, or whose rays coincide (cameras at one place), which fix no depth.

    Raises:
        PrvdError: ``pixels`` does not have the shape (N, C, 2).
    """
    pixels = _check_pixels(cameras, pixels, leading=1)
    valid = np.all(np.isfinite(pixels), axis=-1)  # (N, C)
    enough = valid.sum(axis=1) >= 2
    n = pixels.shape[0]
    points = np.full((n, 3), np.nan)
    if not np.any(enough):
        return points
    pix, ok = pixels[enough], valid[enough]
    normalised = np.stack([cam.undistort_pixels(pix[:, c]) for c, cam in enumerate(cameras)], axis=1)
    X = _dlt(cameras, normalised, ok)
    # Rays from cameras at one place coincide: no pair of the views that saw a point lies apart.
    centres = np.array([cam.position for cam in cameras])
    apart = np.linalg.norm(centres[:, None] - centres[None], axis=-1) > 1e-9  # [m]
    coincident = ~np.any(ok[:, :, None] & ok[:, None, :] & apart[None], axis=(1, 2))

    def residuals_and_jacobians(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.stack([pix[:, c] - cam.project(X) for c, cam in enumerate(cameras)], axis=1)
        J = np.stack([cam.projection_jacobian(X) for cam in cameras], axis=1)
        mask = ok[..., None]
        return np.where(mask, r, 0.0), np.where(mask[..., None], J, 0.0)

    for _ in range(iterations):
        r, J = residuals_and_jacobians(X)
        JtJ = np.einsum("ncij,ncik->njk", J, J)
        Jtr = np.einsum("ncij,nci->nj", J, r)
        finite = np.all(np.isfinite(JtJ), axis=(1, 2)) & np.all(np.isfinite(Jtr), axis=1)
        # Rays that coincide (two cameras at one place) leave JtJ singular: its determinant,
        # relative to the cube of its trace (scale-free), falls to rounding error.
        scale = np.einsum("nii->n", np.where(finite[:, None, None], JtJ, 0.0)) ** 3
        with np.errstate(invalid="ignore"):
            singular = finite & ~(np.abs(np.linalg.det(np.where(finite[:, None, None], JtJ, np.eye(3))))
                                  > 1e-12 * scale)
        coincident |= singular
        finite &= ~singular
        # A DLT point behind a camera has no reprojection gradient: it keeps the DLT value.
        step = np.zeros_like(X)
        if np.any(finite):
            step[finite] = np.linalg.solve(JtJ[finite], Jtr[finite][..., None])[..., 0]
        X = X + step
        if np.max(np.abs(step)) < tol:
            break
    X[coincident] = np.nan
    points[enough] = X
    return points


def triangulate(cameras: Sequence[Camera], pixels: np.ndarray) -> np.ndarray:
    """Triangulates one point seen in two or more of the cameras.

    Args:
        cameras: The C calibrated cameras.
        pixels: (C, 2) pixel coordinates in [px]; a NaN row means the point was not seen
            in that view.

    Returns:
        (3,) the point in the world frame in [m] that minimises the reprojection error
        through the full camera model.

    Raises:
        PrvdError: ``pixels`` is not (C, 2), or fewer than two rows are finite.
    """
    pixels = _check_pixels(cameras, pixels, leading=0)
    seen = int(np.all(np.isfinite(pixels), axis=-1).sum())
    if seen < 2:
        raise PrvdError(f"triangulation needs the point in at least two views, got {seen} of {len(cameras)}")
    return triangulate_many(cameras, pixels[None])[0]


def stereo_depth_sigma(z: float, f_px: float, baseline: float, sigma_px: float) -> float:
    """Standard deviation of stereo depth, the floor set by pixel noise.

    Depth from disparity is z = f b / d, so σz = |dz/dd| σd = z² σd / (f b). The disparity
    d = u_left − u_right is the difference of two independent pixel measurements, each
    with noise σ_px, hence σd = √2 σ_px. Valid for a rectified (parallel) pair and a point
    near the optical axes; a converging pair is close to it for points near the centre.

    Args:
        z: Depth of the point in [m].
        f_px: Focal length in [px].
        baseline: Distance between the optical centres in [m].
        sigma_px: Pixel noise standard deviation per coordinate in [px].

    Returns:
        The depth standard deviation in [m].
    """
    return z * z * math.sqrt(2.0) * sigma_px / (f_px * baseline)
