"""Calibrated cameras and stereo rigs, and the ``prvd-rig/1`` file (``rig.json``).

The camera model is OpenCV's pinhole model with its five-coefficient lens distortion:

    p_camera = R @ p_world + t
    (x, y) = (X / Z, Y / Z)
    r² = x² + y²
    radial = 1 + k1 r² + k2 r⁴ + k3 r⁶
    x' = x · radial + 2 p1 x y + p2 (r² + 2 x²)
    y' = y · radial + p1 (r² + 2 y²) + 2 p2 x y
    u = fx x' + cx,   v = fy y' + cy

The camera looks along +z of its frame, image x points right and y down, and pixel (0, 0)
is the centre of the top-left pixel.

``rig.json`` follows the published schema ``prvd/schemas/rig.schema.json`` (checked with
:mod:`prvd.schema` on every load); what a schema cannot say is checked here: R is a rotation
(R Rᵀ = I and det R = +1 within 1e-6), camera names are unique, and the stereo pair's optical
centres in a file are at least :data:`MIN_BASELINE` apart.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import CalibrationError, UnknownNameError
from .schema import read_json, validate, write_json

RIG_FORMAT = "prvd-rig/1"
# [m] Closest the stereo pair's optical centres may be: at baseline b the depth error per pixel
# of disparity is z²/(f·b) (1 m away at f = 500 px and b = 1 mm: 2 m), and at b = 0 the two
# rays coincide and triangulation is singular.
MIN_BASELINE = 1e-3


@dataclass(frozen=True)
class Camera:
    """A calibrated camera.

    Attributes:
        name: Name of the camera, unique in its rig.
        width: Image width in [px].
        height: Image height in [px].
        K: (3, 3) intrinsic matrix in [px].
        dist: (5,) OpenCV distortion coefficients (k1, k2, p1, p2, k3).
        R: (3, 3) rotation from world to camera frame.
        t: (3,) translation from world to camera frame in [m]:
            ``p_camera = R @ p_world + t``.
    """

    name: str
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        for attr, shape in (("K", (3, 3)), ("dist", (5,)), ("R", (3, 3)), ("t", (3,))):
            value = np.asarray(getattr(self, attr), dtype=float)
            if value.shape != shape:
                raise CalibrationError(
                    f"camera {self.name!r}: {attr} must have shape {shape}, got {value.shape}"
                )
            if not np.all(np.isfinite(value)):
                raise CalibrationError(f"camera {self.name!r}: {attr} has non-finite entries")
            value.setflags(write=False)
            object.__setattr__(self, attr, value)
        if self.width <= 0 or self.height <= 0:
            raise CalibrationError(
                f"camera {self.name!r}: image size must be positive, got {self.width}x{self.height}"
            )
        if not np.allclose(self.R @ self.R.T, np.eye(3), atol=1e-6) or np.linalg.det(self.R) < 0:
            raise CalibrationError(f"camera {self.name!r}: R is not a rotation matrix "
                                   "(R Rᵀ = I and det R = +1, within 1e-6)")
        if self.K[0, 0] <= 0 or self.K[1, 1] <= 0:
            raise CalibrationError(f"camera {self.name!r}: focal lengths must be positive")
        # The calibration as Python floats for :meth:`project_point` (indexing numpy arrays
        # element by element costs ~0.1 µs a scalar; the filter projects ~80 points a frame).
        object.__setattr__(self, "_scalars", (
            tuple(float(v) for v in self.R.ravel()), tuple(float(v) for v in self.t),
            tuple(float(v) for v in self.dist),
            (float(self.K[0, 0]), float(self.K[0, 1]), float(self.K[0, 2]), float(self.K[1, 1]),
             float(self.K[1, 2])),
        ))

    @property
    def position(self) -> np.ndarray:
        """Optical centre in the world frame in [m]."""
        return -self.R.T @ self.t

    @property
    def T_world_camera(self) -> np.ndarray:
        """(4, 4) pose of the camera frame in the world frame."""
        T = np.eye(4)
        T[:3, :3] = self.R.T
        T[:3, 3] = self.position
        return T

    def to_camera(self, p_world: np.ndarray) -> np.ndarray:
        """Points (..., 3) in the world frame to the camera frame, in [m]."""
        return np.asarray(p_world, dtype=float) @ self.R.T + self.t

    def project(self, p_world: np.ndarray) -> np.ndarray:
        """Projects world points (..., 3) in [m] to pixels (..., 2) in [px].

        Points at or behind the optical centre (Z <= 0) give NaN.
        """
        p_camera = self.to_camera(p_world)
        z = p_camera[..., 2]
        z = np.where(z > 0, z, np.nan)  # NaN, not a warning, behind the camera
        x = p_camera[..., 0] / z
        y = p_camera[..., 1] / z
        k1, k2, p1, p2, k3 = self.dist
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        out = np.empty(np.shape(x) + (2,))
        out[..., 0] = self.K[0, 0] * xd + self.K[0, 1] * yd + self.K[0, 2]
        out[..., 1] = self.K[1, 1] * yd + self.K[1, 2]
        return out

    def _distortion_jacobian(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(..., 2, 2) derivative d(x', y') / d(x, y) of the lens distortion (unitless)."""
        k1, k2, p1, p2, k3 = self.dist
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dradial_dr2 = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
        cross = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y
        dxd_dx = radial + 2.0 * x * x * dradial_dr2 + 2.0 * p1 * y + 6.0 * p2 * x
        dyd_dy = radial + 2.0 * y * y * dradial_dr2 + 6.0 * p1 * y + 2.0 * p2 * x
        return np.stack(
            [np.stack([dxd_dx, cross], axis=-1), np.stack([cross, dyd_dy], axis=-1)], axis=-2
        )

    def projection_jacobian(self, p_world: np.ndarray) -> np.ndarray:
        """Analytic Jacobian of :meth:`project` with respect to the world point.

        The chain rule through the full model: d(u, v)/d(x', y') (the upper 2x2 of K),
        d(x', y')/d(x, y) (the distortion), d(x, y)/d p_camera (the perspective division)
        and d p_camera / d p_world = R.

        Args:
            p_world: Points (..., 3) in the world frame in [m].

        Returns:
            (..., 2, 3) d(pixel)/d(p_world) in [px/m]; NaN for points at or behind the
            optical centre (Z <= 0), where :meth:`project` is NaN too.
        """
        p_camera = self.to_camera(p_world)
        X, Y, Z = p_camera[..., 0], p_camera[..., 1], p_camera[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_z = np.where(Z > 0, 1.0 / Z, np.nan)
        x, y = X * inv_z, Y * inv_z
        zero = np.zeros_like(inv_z)
        # d(x, y)/d p_camera of the perspective division (x, y) = (X/Z, Y/Z).
        d_norm = np.stack(
            [np.stack([inv_z, zero, -x * inv_z], axis=-1), np.stack([zero, inv_z, -y * inv_z], axis=-1)],
            axis=-2,
        )
        return self.K[:2, :2] @ self._distortion_jacobian(x, y) @ d_norm @ self.R

    def project_point(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Pixel (2,) [px] and Jacobian (2, 3) [px/m] of one world point, in one pass.

        The same model as :meth:`project` and :meth:`projection_jacobian`, written out in
        scalar arithmetic for the per-frame filter updates, where array overhead would
        dominate. None for a point at or behind the optical centre.
        """
        (r00, r01, r02, r10, r11, r12, r20, r21, r22), (t0, t1, t2), dist, intrinsics = self._scalars
        px, py, pz = (float(v) for v in p_world[:3])
        X = r00 * px + r01 * py + r02 * pz + t0
        Y = r10 * px + r11 * py + r12 * pz + t1
        Z = r20 * px + r21 * py + r22 * pz + t2
        if Z <= 0.0:
            return None
        iz = 1.0 / Z
        x, y = X * iz, Y * iz
        k1, k2, p1, p2, k3 = dist
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dr = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        fx, skew, cx, fy, cy = intrinsics
        a = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x  # dxd/dx
        b = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y  # dxd/dy = dyd/dx
        d = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x  # dyd/dy
        # d(u, v)/d(x, y) = Kxy @ D, then d(x, y)/d p_camera = [[iz, 0, -x iz], [0, iz, -y iz]].
        j00, j01 = fx * a + skew * b, fx * b + skew * d
        j10, j11 = fy * b, fy * d
        a0, a1, a2 = j00 * iz, j01 * iz, -(j00 * x + j01 * y) * iz
        b0, b1, b2 = j10 * iz, j11 * iz, -(j10 * x + j11 * y) * iz
        J = np.array([  # d(u, v)/d p_camera times d p_camera / d p_world = R
            [a0 * r00 + a1 * r10 + a2 * r20, a0 * r01 + a1 * r11 + a2 * r21, a0 * r02 + a1 * r12 + a2 * r22],
            [b0 * r00 + b1 * r10 + b2 * r20, b0 * r01 + b1 * r11 + b2 * r21, b0 * r02 + b1 * r12 + b2 * r22],
        ])
        uv = np.array([fx * xd + skew * yd + cx, fy * yd + cy])
        return uv, J

    def undistort_pixels(self, pixels: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Normalised image coordinates of pixels, with the lens distortion removed.

        Inverts the pixel mapping and then the distortion by Newton's method on
        (x', y') = distort(x, y), started at the distorted point. It converges to
        machine precision within a few steps anywhere the distortion is invertible
        (inside the calibrated field of view). OpenCV's ``undistortPoints`` is not used:
        its fixed-point iteration leaves ~0.4 px of reprojection error in the corners of
        a k1 = -0.2 lens.

        Args:
            pixels: (..., 2) pixel coordinates in [px].
            iterations: Maximum Newton steps.

        Returns:
            (..., 2) undistorted normalised coordinates (x, y) = (X/Z, Y/Z) (unitless):
            the ray of each pixel is (x, y, 1) in the camera frame. NaN pixels give NaN.
        """
        pixels = np.asarray(pixels, dtype=float)
        fx, skew, cx = self.K[0]
        fy, cy = self.K[1, 1], self.K[1, 2]
        yd = (pixels[..., 1] - cy) / fy
        xd = (pixels[..., 0] - cx - skew * yd) / fx
        target = np.stack([xd, yd], axis=-1)
        if not np.any(self.dist):
            return target
        k1, k2, p1, p2, k3 = self.dist
        xy = target.copy()
        for _ in range(iterations):
            x, y = xy[..., 0], xy[..., 1]
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            distorted = np.stack(
                [
                    x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                    y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
                ],
                axis=-1,
            )
            J = self._distortion_jacobian(x, y)
            residual = target - distorted
            # Closed-form 2x2 solve, vectorised over the leading axes.
            det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
            step = np.stack(
                [
                    J[..., 1, 1] * residual[..., 0] - J[..., 0, 1] * residual[..., 1],
                    J[..., 0, 0] * residual[..., 1] - J[..., 1, 0] * residual[..., 0],
                ],
                axis=-1,
            ) / det[..., None]
            xy = xy + step
            with np.errstate(invalid="ignore"):
                if not np.any(np.abs(step) > 1e-15):
                    break
        return xy

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether pixels (..., 2) lie inside the image, at least ``margin`` [px] from its edge."""
        u, v = pixels[..., 0], pixels[..., 1]
        return (
            (u >= -0.5 + margin)
            & (u <= self.width - 0.5 - margin)
            & (v >= -0.5 + margin)
            & (v <= self.height - 0.5 - margin)
        )

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "width": int(self.width),
            "height": int(self.height),
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
        }

    @classmethod
    def from_json(cls, entry: dict, where: str = "rig.json", field: str = "camera") -> Camera:
        """A camera from its ``rig.json`` entry, checked against the rig schema's camera.

        Args:
            entry: The camera's object.
            where: The file, for messages.
            field: Where ``entry`` is in the file (``cameras[1]``), for messages.

        Raises:
            CalibrationError: The entry breaks the schema or is not a valid camera.
        """
        validate(entry, "rig", where, CalibrationError, part="camera", at=field)
        try:
            return cls(
                name=str(entry["name"]),
                width=int(entry["width"]),
                height=int(entry["height"]),
                K=np.asarray(entry["K"], dtype=float),
                dist=np.asarray(entry["dist"], dtype=float),
                R=np.asarray(entry["R"], dtype=float),
                t=np.asarray(entry["t"], dtype=float),
            )
        except (TypeError, ValueError, CalibrationError) as exc:
            raise CalibrationError(f"{where}: {field}: {exc}") from exc


@dataclass(frozen=True)
class StereoRig:
    """Two or more calibrated cameras; the first two are the stereo pair."""

    cameras: tuple[Camera, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "cameras", tuple(self.cameras))
        if len(self.cameras) < 2:
            raise CalibrationError(
                f"a stereo rig needs at least two cameras, got {len(self.cameras)}"
            )
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            raise CalibrationError(f"camera names must be unique, got {names}")

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    def camera(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise UnknownNameError("camera", name, self.names)

    def __getitem__(self, index: int) -> Camera:
        return self.cameras[index]

    def __len__(self) -> int:
        return len(self.cameras)

    @property
    def baseline(self) -> float:
        """Distance between the optical centres of the stereo pair in [m]."""
        return float(np.linalg.norm(self.cameras[0].position - self.cameras[1].position))

    def project(self, p_world: np.ndarray) -> np.ndarray:
        """Projects world points (..., 3) into every camera: (..., C, 2) in [px]."""
        return np.stack([cam.project(p_world) for cam in self.cameras], axis=-2)

    def to_json(self) -> dict:
        return {"format": RIG_FORMAT, "cameras": [c.to_json() for c in self.cameras]}

    @classmethod
    def from_json(cls, doc: dict, where: str = "rig.json") -> StereoRig:
        """A rig from a ``prvd-rig/1`` document.

        Raises:
            CalibrationError: The document breaks ``rig.schema.json``, or a camera is not
                valid (R not a rotation), or names repeat, or the stereo pair shares a centre.
        """
        if not isinstance(doc, dict) or doc.get("format") != RIG_FORMAT:
            validate(doc, "rig", where, CalibrationError)  # says what is wrong at the top
        cameras = []
        for i, entry in enumerate(doc["cameras"] if isinstance(doc.get("cameras"), list) else []):
            # Each camera first: what is wrong inside one says more than a count of them.
            cameras.append(Camera.from_json(entry, where, f"cameras[{i}]"))
        validate(doc, "rig", where, CalibrationError)
        try:
            rig = cls(tuple(cameras))
        except CalibrationError as exc:
            raise CalibrationError(f"{where}: cameras: {exc}") from exc
        if rig.baseline < MIN_BASELINE:
            raise CalibrationError(
                f"{where}: cameras: the stereo pair {rig.names[0]!r} and {rig.names[1]!r} has its optical "
                f"centres {1e3 * rig.baseline:.3g} mm apart; expected at least {1e3 * MIN_BASELINE:g} mm "
                "(two cameras at one place see no depth: triangulation is singular)"
            )
        return rig


def save_rig(rig: StereoRig, path: str | Path) -> None:
    """Writes ``rig`` as a ``prvd-rig/1`` JSON file (checked against ``rig.schema.json``)."""
    write_json(path, rig.to_json(), "rig")


def load_rig(path: str | Path) -> StereoRig:
    """Reads a ``prvd-rig/1`` JSON file.

    Raises:
        CalibrationError: The file is missing, not JSON, or not a valid rig.
    """
    path = Path(path)
    if path.is_dir():
        raise CalibrationError(f"{path}: is a folder; a prvd-rig/1 rig.json file is required here")
    if not path.is_file():
        raise CalibrationError(f"{path}: no such rig file (a prvd-rig/1 rig.json is required)")
    doc = read_json(path, CalibrationError)
    return StereoRig.from_json(doc, where=str(path))  # validates against rig.schema.json


def intrinsics_from_fovy(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """Intrinsic matrix of an ideal symmetric-frustum camera (MuJoCo's model).

    Args:
        fovy_deg: Vertical field of view in [deg].
        width: Image width in [px].
        height: Image height in [px].

    Returns:
        (3, 3) K with square pixels and the principal point at the image centre,
        ((w - 1) / 2, (h - 1) / 2) in OpenCV's pixel-centre convention.
    """
    f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def look_at_rotation(eye: Sequence[float], target: Sequence[float], up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation R (world to camera, OpenCV axes) of a camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise CalibrationError("camera looks along its up vector; choose another up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])
