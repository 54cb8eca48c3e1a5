"""The image of a spherical marker: where its outline should appear, how large, in which shape.

A sphere of radius r whose centre lies at P = (X, Y, Z) in the camera frame is seen along the
cone of rays tangent to it. A ray d = (x, y, 1) through the normalised image point (x, y)
touches the sphere when (d·P)² = |d|² s with s = |P|² − r², so the outline is the conic

    (X x + Y y + Z)² − s (x² + y² + 1) = 0,

an ellipse (for Z > r) with, in normalised coordinates (solved in closed form; Sherman–Morrison
inverts the 2x2 part),

    centre  x₀ = (X, Y) · Z / (Z² − r²)
    semi-axis along (X, Y):      a = r √s / (Z² − r²)
    semi-axis across it:         b = r / √(Z² − r²)

(the ``a`` and ``b`` of ``prvd.sim.render.sphere_image_axes`` divided by the focal length).
The ellipse's centre is not the projection (X/Z, Y/Z) of the sphere's centre: it lies farther
from the principal point by the factor Z²/(Z² − r²), a fraction of a pixel for glove markers.

Lens distortion bends the small ellipse by the local Jacobian of the pixel mapping at x₀
(the distortion's curvature across a marker's image is far below a pixel), so the outline in
pixels is {c + S u : |u| = 1} with S = J_pixel · S_normalised. Everything is in the rig's
OpenCV conventions (``prvd.rig``). Cost: a few microseconds a call, scalar arithmetic.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..rig import Camera


class SphereImage(NamedTuple):
    """The predicted image of a sphere in one camera.

    Attributes:
        centre: (2,) centre of the outline ellipse in [px] (what a blob's centroid measures).
        projected: (2,) projection of the sphere's centre in [px] (what the IEKF's
            measurement function h(p) predicts).
        shape: (2, 2) matrix S in [px]: the outline is centre + S u for unit vectors u.
        area: Area of the outline ellipse in [px²], π |det S|.
        radius: Geometric-mean radius √|det S| in [px].
    """

    centre: np.ndarray
    projected: np.ndarray
    shape: np.ndarray
    area: float
    radius: float

    @property
    def offset(self) -> np.ndarray:
        """(2,) outline centre minus projected centre in [px]."""
        return self.centre - self.projected

    def extent(self) -> np.ndarray:
        """(2,) half-widths of the outline's bounding box along u and v in [px]."""
        return np.sqrt(np.sum(self.shape**2, axis=1))


def sphere_image(camera: Camera, p_world: np.ndarray, radius: float) -> SphereImage | None:
    """The outline of a sphere in ``camera`` (module docstring).

    Args:
        camera: The calibrated camera.
        p_world: (3,) sphere centre in the world frame in [m].
        radius: Sphere radius in [m].

    Returns:
        The :class:`SphereImage`, or None when the sphere is not wholly in front of the
        camera (Z <= r), where its outline is no ellipse.
    """
    X, Y, Z = (float(v) for v in camera.to_camera(p_world))
    r = float(radius)
    if not (Z > r * 1.0001) or not all(map(math.isfinite, (X, Y, Z))):
        return None
    zz = Z * Z - r * r
    s = X * X + Y * Y + Z * Z - r * r
    cx, cy = X * Z / zz, Y * Z / zz  # outline centre, normalised
    a = r * math.sqrt(s) / zz
    b = r / math.sqrt(zz)
    rho = math.hypot(X, Y)
    if rho > 0.0:
        ex, ey = X / rho, Y / rho
        S_n = np.array([[b + (a - b) * ex * ex, (a - b) * ex * ey],
                        [(a - b) * ex * ey, b + (a - b) * ey * ey]])
    else:
        S_n = np.eye(2) * b
    # The pixel mapping and its Jacobian at the outline centre, from the camera's own model:
    # d(pixel)/d(x, y) = Z · d(pixel)/d(p_camera) restricted to the lateral directions.
    R, t = camera.R, camera.t
    q_world = R.T @ (np.array([cx * Z, cy * Z, Z]) - t)
    hit = camera.project_point(q_world)
    centre_hit = camera.project_point(np.asarray(p_world, dtype=float))
    if hit is None or centre_hit is None:
        return None
    centre, J_world = hit
    J_norm = Z * (J_world @ R.T)[:, :2]
    S = J_norm @ S_n
    det = abs(float(S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]))
    return SphereImage(centre=centre, projected=centre_hit[0], shape=S, area=math.pi * det,
                       radius=math.sqrt(det))
