"""Iterated extended Kalman filter tracking one 3-D point from stereo pixel measurements.

The filter of the paper's tracking loop: an IEKF (Bell & Cathey, "The iterated Kalman
filter update as a Gauss–Newton method", IEEE TAC 38(2), 1993 — the paper's [16]) with
a 3-D translational motion model (the paper's [17]) and, as measurement, the pixels of
the point in every camera that saw it, through the full calibrated camera model.

Motion models (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking
and Navigation*, 2001, sec. 6.3.2 and 6.3.3), per world axis, with sampling period T = ``dt``:

- ``"cv"``, state (p, v): discrete white-noise acceleration. The acceleration is constant
  over each period and independent between periods, with std ``accel_sigma`` [m/s²]:
  F = [[1, T], [0, 1]], Γ = [T²/2, T], Q = Γ Γᵀ σa².
- ``"ca"``, state (p, v, a): discrete white-noise jerk (the discrete Wiener-process
  acceleration model with acceleration increment σj T per period). The jerk is constant
  over each period with std ``accel_sigma`` [m/s³]:
  F = [[1, T, T²/2], [0, 1, T], [0, 0, 1]], Γ = [T³/6, T²/2, T], Q = Γ Γᵀ σj².

The state is ordered (px, py, pz, vx, vy, vz[, ax, ay, az]).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..errors import PrvdError
from ..rig import Camera

MODELS = ("cv", "ca")


class UpdateResult(NamedTuple):
    """What one measurement update did.

    Attributes:
        measured: Whether any view had a measurement (else the state was left as predicted).
        iterations: Linearisations performed (0 when not measured).
        mahalanobis: Mahalanobis distance of the measurement from the prediction,
            sqrt(νᵀ S⁻¹ ν) with ν = z − h(x_pred) (unitless; its square is χ² with
            2 × views degrees of freedom). NaN when not measured.
        residual_px: (C, 2) measured minus reprojected pixels of the updated position in
            [px]; NaN rows for views without a measurement.
    """

    measured: bool
    iterations: int
    mahalanobis: float
    residual_px: np.ndarray


class _Linearisation(NamedTuple):
    """The measurement model of every camera at one state (2C rows, x then y per camera)."""

    h: np.ndarray  # (2C,) predicted pixels [px]; NaN for cameras the point is behind
    Hp: np.ndarray  # (2C, 3) d(pixel)/d(position) [px/m]
    PHt: np.ndarray  # (n, 2C) P Hᵀ
    HPHt: np.ndarray  # (2C, 2C) H P Hᵀ [px²]
    in_front: np.ndarray  # (C,) bool: the point is in front of each camera
    uv: np.ndarray  # (C, 2) h by camera
    cov: np.ndarray  # (C, 2, 2) predicted pixel covariance J P Jᵀ + σ² I [px²]


def _rows(views: np.ndarray) -> np.ndarray:
    """The rows (x, y) of the cameras ``views`` in a stacked 2C measurement."""
    return np.stack([2 * views, 2 * views + 1], axis=1).ravel()


def _motion_model(model: str, dt: float, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Transition F and process noise Q of the discrete white-noise models (module doc)."""
    if model == "cv":
        F1 = np.array([[1.0, dt], [0.0, 1.0]])
        gamma = np.array([dt * dt / 2.0, dt])
    else:
        F1 = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        gamma = np.array([dt**3 / 6.0, dt * dt / 2.0, dt])
    Q1 = np.outer(gamma, gamma) * sigma**2
    eye = np.eye(3)
    # Per-axis blocks, ordered by derivative then axis: kron(F1, I3).
    return np.kron(F1, eye), np.kron(Q1, eye)


class StereoIEKF:
    """Iterated EKF of one 3-D point seen by calibrated cameras.

    Typical use, once per frame: :meth:`predict`, then :meth:`predicted_pixels` for the
    search windows, then :meth:`update` with what the detector found (NaN rows where the
    marker was not seen; an occluded frame is an all-NaN update and keeps the prediction).

    Args:
        cameras: The C calibrated cameras whose pixels are measured.
        dt: Time between frames in [s].
        model: ``"cv"`` (constant velocity, state (p, v), 6-D) or ``"ca"`` (constant
            acceleration, state (p, v, a), 9-D).
        accel_sigma: Process noise: white-noise acceleration std in [m/s²] for ``"cv"``,
            white-noise jerk std in [m/s³] for ``"ca"`` (module doc).
        pixel_sigma: Measurement noise std per pixel coordinate in [px].
        iterations: Maximum linearisations per update; 1 is the ordinary EKF.
        tol: Stop iterating once the state step is below this (∞-norm, in state units).

    Raises:
        PrvdError: An unknown model, no cameras, or a non-positive dt, sigma or iterations.
    """

    def __init__(
        self,
        cameras: Sequence[Camera],
        dt: float,
        *,
        model: str = "cv",
        accel_sigma: float = 2.0,
        pixel_sigma: float = 0.5,
        iterations: int = 5,
        tol: float = 1e-9,
    ) -> None:
        if model not in MODELS:
            raise PrvdError(f"unknown motion model {model!r}; valid: {', '.join(MODELS)}")
        if len(cameras) == 0:
            raise PrvdError("StereoIEKF needs at least one camera")
        for name, value in (("dt", dt), ("accel_sigma", accel_sigma), ("pixel_sigma", pixel_sigma)):
            if not (math.isfinite(value) and value > 0):
                raise PrvdError(f"StereoIEKF: {name} must be positive, got {value}")
        if iterations < 1:
            raise PrvdError(f"StereoIEKF: iterations must be >= 1, got {iterations}")
        self.cameras = tuple(cameras)
        self.dt = float(dt)
        self.model = model
        self.pixel_sigma = float(pixel_sigma)
        self.iterations = int(iterations)
        self.tol = float(tol)
        self.dim = 6 if model == "cv" else 9
        self.F, self.Q = _motion_model(model, self.dt, float(accel_sigma))
        self._x: np.ndarray | None = None
        self._P: np.ndarray | None = None
        self._at_state: _Linearisation | None = None  # the measurement model at the state, once

    # -- state ------------------------------------------------------------------------

    def initialize(
        self,
        p_world: np.ndarray,
        P_position: np.ndarray | None = None,
        v: np.ndarray | None = None,
        *,
        velocity_sigma: float = 0.5,
        acceleration_sigma: float = 2.0,
    ) -> None:
        """Starts the track at a point, e.g. the triangulation of the first detection.

        Args:
            p_world: (3,) initial position in [m].
            P_position: (3, 3) position covariance in [m²]. By default the first-order
                covariance of stereo triangulation at ``p_world``, (Σ Jᵀ J)⁻¹ σ², over the
                cameras that see the point: it is long along the viewing rays (the depth
                floor) and thin across them.
            v: (3,) initial velocity in [m/s]; zero by default.
            velocity_sigma: Std of the initial velocity per axis in [m/s].
            acceleration_sigma: Std of the initial acceleration per axis in [m/s²]
                (``"ca"`` only; the initial acceleration is zero).

        Raises:
            PrvdError: Bad shapes, or no ``P_position`` and fewer than two cameras see the point.
        """
        p = np.asarray(p_world, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise PrvdError(f"initial position must be 3 finite numbers, got {p!r}")
        if P_position is None:
            P_position = self.triangulation_covariance(p)
        P_position = np.asarray(P_position, dtype=float)
        if P_position.shape != (3, 3):
            raise PrvdError(f"P_position must be (3, 3), got {P_position.shape}")
        v = np.zeros(3) if v is None else np.asarray(v, dtype=float)
        if v.shape != (3,):
            raise PrvdError(f"initial velocity must be 3 numbers, got shape {v.shape}")
        x = np.zeros(self.dim)
        x[:3], x[3:6] = p, v
        P = np.zeros((self.dim, self.dim))
        P[:3, :3] = 0.5 * (P_position + P_position.T)
        P[3:6, 3:6] = np.eye(3) * velocity_sigma**2
        if self.dim == 9:
            P[6:, 6:] = np.eye(3) * acceleration_sigma**2
        self._set(x, P)

    def triangulation_covariance(self, p_world: np.ndarray) -> np.ndarray:
        """(3, 3) first-order covariance in [m²] of triangulating ``p_world`` from all cameras.

        Raises:
            PrvdError: Fewer than two cameras see the point.
        """
        J = np.stack([cam.projection_jacobian(p_world) for cam in self.cameras])
        seen = np.all(np.isfinite(J), axis=(1, 2))
        if seen.sum() < 2:
            raise PrvdError(
                f"point {np.round(p_world, 4).tolist()} is in front of {int(seen.sum())} camera(s); "
                "the default covariance needs two, pass P_position"
            )
        info = np.einsum("cij,cik->jk", J[seen], J[seen]) / self.pixel_sigma**2
        return np.linalg.inv(info)

    def _set(self, x: np.ndarray, P: np.ndarray) -> None:
        self._x, self._P, self._at_state = x, P, None

    def _linearisation(self) -> _Linearisation:
        """The measurement model in every camera at the current state, computed once a state:
        the tracker gates several candidate pairs against the same prediction."""
        if self._at_state is None:
            x, P = self._require()
            C = len(self.cameras)
            h, Hp = self._measurement(x[:3], np.arange(C))
            PHt = P[:, :3] @ Hp.T  # (n, 2C)
            in_front = np.isfinite(h[::2])
            HPHt = Hp @ PHt[:3]  # NaN rows and columns for cameras the point is behind
            uv = h.reshape(C, 2)
            cov = np.stack([HPHt[2 * c : 2 * c + 2, 2 * c : 2 * c + 2] for c in range(C)])
            cov = cov + np.eye(2) * self.pixel_sigma**2
            for a in (h, Hp, PHt, HPHt, uv, cov):
                a.flags.writeable = False  # shared by every caller until the state changes
            self._at_state = _Linearisation(h, Hp, PHt, HPHt, in_front, uv, cov)
        return self._at_state

    def _require(self) -> tuple[np.ndarray, np.ndarray]:
        if self._x is None or self._P is None:
            raise PrvdError("StereoIEKF is not initialised; call initialize(p_world) first")
        return self._x, self._P

    @property
    def state(self) -> np.ndarray:
        """(n,) state (p [m], v [m/s][, a [m/s²]])."""
        return self._require()[0].copy()

    @property
    def covariance(self) -> np.ndarray:
        """(n, n) state covariance in state units squared."""
        return self._require()[1].copy()

    @property
    def position(self) -> np.ndarray:
        """(3,) position in the world frame in [m]."""
        return self._require()[0][:3].copy()

    @property
    def velocity(self) -> np.ndarray:
        """(3,) velocity in the world frame in [m/s]."""
        return self._require()[0][3:6].copy()

    @property
    def position_covariance(self) -> np.ndarray:
        """(3, 3) position covariance in [m²]."""
        return self._require()[1][:3, :3].copy()

    # -- filter -----------------------------------------------------------------------

    def carry(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Replaces the predicted position and velocity by those of a carrier.

        An occluded glove marker moves with the hand: the tracker moves it with the markers
        still measured. Any acceleration state is zeroed; the covariance is left as the
        motion model predicted it.

        Args:
            position: (3,) position in [m].
            velocity: (3,) velocity in [m/s].
        """
        x, _ = self._require()
        x = np.zeros_like(x)
        x[:3] = position
        x[3:6] = velocity
        self._set(x, self._P)

    def update_distance(self, anchor: np.ndarray, distance: float, sigma: float) -> float:
        """Corrects the state with a soft constraint: the point lies ``distance`` from ``anchor``.

        An EKF update with the scalar measurement h(p) = |p − anchor|, H = (p − anchor)ᵀ / |p − anchor|
        (one direction only: the constraint says nothing across the line to the anchor). The
        tracker holds a marker's depth with the glove's rigid pairs this way.

        Args:
            anchor: (3,) the other point in [m].
            distance: Expected distance in [m].
            sigma: Std of the constraint in [m] (the pair's spread and the anchor's error).

        Returns:
            The normalised innovation (|p − anchor| − distance) / sqrt(H P Hᵀ + σ²) before the
            update (unitless); NaN, and nothing changed, when the point sits on the anchor.

        Raises:
            PrvdError: The filter is not initialised, or a non-positive or non-finite sigma.
        """
        if not (math.isfinite(sigma) and sigma > 0):
            raise PrvdError(f"update_distance: sigma must be positive, got {sigma}")
        x, P = self._require()
        delta = x[:3] - np.asarray(anchor, dtype=float)
        r = float(np.linalg.norm(delta))
        if not (math.isfinite(r) and r > 1e-9):
            return math.nan
        H = delta / r
        PHt = P[:, :3] @ H  # (n,)
        S = float(H @ PHt[:3]) + sigma * sigma
        nu = float(distance) - r
        K = PHt / S
        A = np.eye(self.dim)
        A[:, :3] -= np.outer(K, H)
        P_new = A @ P @ A.T + np.outer(K, K) * sigma * sigma  # Joseph form
        self._set(x + K * nu, 0.5 * (P_new + P_new.T))
        return -nu / math.sqrt(S)

    def predict(self) -> None:
        """Propagates the state by one frame, ``dt``, with the motion model."""
        x, P = self._require()
        self._set(self.F @ x, self.F @ P @ self.F.T + self.Q)

    def _measurement(self, p: np.ndarray, views: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h(p) (2m,) in [px] and its Jacobian (2m, 3) [px/m] with respect to the position (h
        depends on nothing else) for the cameras in ``views``; NaN for cameras p is behind."""
        h = np.empty(2 * len(views))
        Hp = np.empty((2 * len(views), 3))
        for i, c in enumerate(views):
            hit = self.cameras[c].project_point(p)
            if hit is None:
                h[2 * i : 2 * i + 2] = Hp[2 * i : 2 * i + 2] = np.nan
                continue
            h[2 * i : 2 * i + 2], Hp[2 * i : 2 * i + 2] = hit
        return h, Hp

    def _noise(self, views: np.ndarray, covariances: np.ndarray | None) -> np.ndarray:
        """Measurement covariance R (2m, 2m) in [px²] of the ``views``: block-diagonal."""
        if covariances is None:
            return np.eye(2 * len(views)) * self.pixel_sigma**2
        covariances = np.asarray(covariances, dtype=float)
        if covariances.shape != (len(self.cameras), 2, 2):
            raise PrvdError(f"pixel covariances must have shape ({len(self.cameras)}, 2, 2), one per "
                            f"camera, got {covariances.shape}")
        R = np.zeros((2 * len(views), 2 * len(views)))
        for i, c in enumerate(views):
            block = covariances[c]
            a, b, c_, d = (float(v) for v in block.ravel())
            if not (math.isfinite(a + b + c_ + d) and a > 0 and a * d - b * c_ > 0):
                raise PrvdError(f"pixel covariance of camera {c} must be positive definite, got "
                                f"{block.tolist()}")
            R[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = block
        return R

    def _views(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pixels = np.asarray(pixels, dtype=float)
        if pixels.shape != (len(self.cameras), 2):
            raise PrvdError(
                f"pixels must have shape ({len(self.cameras)}, 2), one row per camera, got {pixels.shape}"
            )
        finite = np.isfinite(pixels[:, 0]) & np.isfinite(pixels[:, 1])
        # A view in which the predicted point is behind the camera cannot be linearised.
        return pixels, np.flatnonzero(finite & self._linearisation().in_front)

    def innovation_distance(self, pixels: np.ndarray, covariances: np.ndarray | None = None) -> float:
        """Mahalanobis distance of a measurement from the current (predicted) state.

        For gating and association: its square is χ² with 2 × (finite views) degrees of
        freedom if the measurement belongs to the track.

        Args:
            pixels: (C, 2) candidate pixels in [px]; NaN rows for views without one.
            covariances: (C, 2, 2) measurement covariance of each view in [px²]; the
                isotropic ``pixel_sigma``² for every view when None.

        Returns:
            sqrt(νᵀ S⁻¹ ν) (unitless), with ν = z − h(x) and S = H P Hᵀ + R; NaN if no
            view has a measurement.
        """
        pixels, views = self._views(pixels)
        if views.size == 0:
            return math.nan
        lin = self._linearisation()
        rows = _rows(views)
        nu = pixels[views].ravel() - lin.h[rows]
        S = lin.HPHt[np.ix_(rows, rows)] + self._noise(views, covariances)
        return float(math.sqrt(nu @ np.linalg.solve(S, nu)))

    def predicted_pixels(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the point should appear in each camera, for the search windows.

        Returns:
            (C, 2) pixels of the current (predicted) position in [px] and (C, 2, 2) their
            covariance J P_pp Jᵀ + R in [px²]; NaN for cameras the point is behind. Both are
            read-only: they are computed once a state and shared.
        """
        lin = self._linearisation()
        return lin.uv, lin.cov

    def update(self, pixels: np.ndarray, covariances: np.ndarray | None = None) -> UpdateResult:
        """Corrects the state with the pixels measured in this frame.

        Iterates the Gauss–Newton form of the IEKF (Bell & Cathey 1993):
        x_{i+1} = x̂ + K_i (z − h(x_i) − H_i (x̂ − x_i)), K_i = P Hᵢᵀ (H_i P Hᵢᵀ + R)⁻¹,
        from x_0 = x̂ (the prediction), until the step is below ``tol`` or after
        ``iterations`` linearisations; the covariance is updated in Joseph form with the
        last gain and Jacobian. With ``iterations=1`` this is the ordinary EKF update.

        Args:
            pixels: (C, 2) measured pixels in [px]; NaN rows for views without a
                measurement. Only the finite views are used.
            covariances: (C, 2, 2) measurement covariance R of each view in [px²] (a partly
                hidden marker's centre is known less well than a whole one's); the isotropic
                ``pixel_sigma``² for every view when None.

        Returns:
            The :class:`UpdateResult`. With no finite view nothing changes and
            ``measured`` is False.

        Raises:
            PrvdError: The filter is not initialised, ``pixels`` is not (C, 2) or a
                covariance is not (C, 2, 2) positive definite.
        """
        pixels, views = self._views(pixels)
        C = len(self.cameras)
        if views.size == 0:
            return UpdateResult(False, 0, math.nan, np.full((C, 2), np.nan))
        x_pred, P = self._require()
        z = pixels[views].ravel()
        R = self._noise(views, covariances)
        lin = self._linearisation()
        rows = _rows(views)
        x_i = x_pred
        mahalanobis = math.nan
        done = 0
        for i in range(self.iterations):
            if i == 0:  # at the prediction: the model the gates used
                h, Hp, PHt = lin.h[rows], lin.Hp[rows], lin.PHt[:, rows]
            else:
                h, Hp = self._measurement(x_i[:3], views)
                if not (np.all(np.isfinite(h)) and np.all(np.isfinite(Hp))):
                    break  # the iterate left the field of view: keep the last good one
                PHt = P[:, :3] @ Hp.T
            S = Hp @ PHt[:3] + R
            if i == 0:  # the gain P Hᵀ S⁻¹ and S⁻¹ ν in one solve
                nu = z - h
                solved = np.linalg.solve(S, np.column_stack([PHt.T, nu]))
                K = solved[:, :-1].T
                mahalanobis = float(math.sqrt(nu @ solved[:, -1]))
            else:
                K = np.linalg.solve(S, PHt.T).T  # S and P symmetric
            x_next = x_pred + K @ (z - h - Hp @ (x_pred[:3] - x_i[:3]))
            step = float(np.max(np.abs(x_next - x_i)))
            x_i, K_last, Hp_last = x_next, K, Hp
            done = i + 1
            if step < self.tol:
                break
        if done == 0:
            return UpdateResult(False, 0, math.nan, np.full((C, 2), np.nan))
        A = np.eye(self.dim)
        A[:, :3] -= K_last @ Hp_last
        P_new = A @ P @ A.T + K_last @ R @ K_last.T
        self._set(x_i, 0.5 * (P_new + P_new.T))
        residual = np.full((C, 2), np.nan)
        for c in views:
            hit = self.cameras[c].project_point(x_i[:3])
            if hit is not None:
                residual[c] = pixels[c] - hit[0]
        return UpdateResult(True, done, mahalanobis, residual)
