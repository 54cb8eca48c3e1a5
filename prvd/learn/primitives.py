"""Approximating a path segment by the motion primitives a robot language has.

A moving segment becomes a straight line where every sample lies within ``tolerance`` of
its chord, else a cubic Bézier fitted by least squares (ends fixed, chord-length
parameters, a few rounds of parameter correction) where that lies within ``tolerance``,
else it is split at its worst sample and each half is tried again. A segment whose position
barely changes but whose orientation does becomes a rotation in place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import bezier_points

# Orientation change [rad] below which a segment is not a rotation.
MIN_ROTATION = np.radians(3.0)


@dataclass(frozen=True)
class Primitive:
    """One motion.

    Attributes:
        kind: "line", "curve" or "rotate".
        i0: First path sample it covers.
        i1: Last path sample it covers.
        end: (3,) end position [m].
        quat: (4,) end orientation (w, x, y, z).
        controls: (2, 3) Bézier control points [m] for a curve, else None.
        max_deviation: Largest distance [m] of the covered path samples from the primitive.
    """

    kind: str
    i0: int
    i1: int
    end: np.ndarray
    quat: np.ndarray
    controls: np.ndarray | None
    max_deviation: float


def _chord_params(points: np.ndarray) -> np.ndarray:
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return d / d[-1] if d[-1] > 0 else np.linspace(0.0, 1.0, len(points))


def fit_bezier(points: np.ndarray, rounds: int = 4) -> tuple[np.ndarray, float]:
    """Inner control points (2, 3) of the cubic Bézier through ``points[0]`` and
    ``points[-1]`` closest to ``points`` in least squares, and its max deviation [m]."""
    p0, p3 = points[0], points[-1]
    u = _chord_params(points)
    dense = np.linspace(0.0, 1.0, 200)
    for _ in range(rounds + 1):
        w = 1.0 - u
        a1, a2 = 3 * w**2 * u, 3 * w * u**2
        rhs = points - (w**3)[:, None] * p0 - (u**3)[:, None] * p3
        A = np.stack([a1, a2], axis=1)
        ctrl, *_ = np.linalg.lstsq(A, rhs, rcond=None)
        # Parameter correction: each sample's nearest point on the current curve.
        curve = bezier_points(np.stack([p0, ctrl[0], ctrl[1], p3]), dense)
        u = dense[np.argmin(np.linalg.norm(points[:, None] - curve[None], axis=2), axis=1)]
        u = np.maximum.accumulate(u)
    curve = bezier_points(np.stack([p0, ctrl[0], ctrl[1], p3]), np.linspace(0.0, 1.0, 400))
    deviation = float(np.linalg.norm(points[:, None] - curve[None], axis=2).min(axis=1).max())
    return ctrl, deviation


def line_deviation(points: np.ndarray) -> float:
    """Largest distance [m] of ``points`` from the segment between the first and last."""
    a, b = points[0], points[-1]
    ab = b - a
    L2 = float(ab @ ab)
    if L2 < 1e-18:
        return float(np.linalg.norm(points - a, axis=1).max())
    u = np.clip((points - a) @ ab / L2, 0.0, 1.0)
    return float(np.linalg.norm(points - (a + u[:, None] * ab), axis=1).max())


def _angle(q0: np.ndarray, q1: np.ndarray) -> float:
    return float(2.0 * np.arccos(np.clip(abs(float(q0 @ q1)), -1.0, 1.0)))


def approximate(position: np.ndarray, quat: np.ndarray, i0: int, i1: int, tolerance: float,
                min_samples: int = 4) -> list[Primitive]:
    """Primitives covering path samples ``i0..i1`` within ``tolerance`` [m]."""
    pts = position[i0 : i1 + 1]
    travel = float(np.linalg.norm(pts[-1] - pts[0]))
    if travel < tolerance and line_deviation(pts) < tolerance:
        if _angle(quat[i0], quat[i1]) >= MIN_ROTATION:
            return [Primitive("rotate", i0, i1, position[i1].copy(), quat[i1].copy(), None,
                              float(np.linalg.norm(pts - pts[0], axis=1).max()))]
        if travel < 1e-4:
            return []
    dev = line_deviation(pts)
    if dev <= tolerance or i1 - i0 + 1 <= min_samples:
        return [Primitive("line", i0, i1, position[i1].copy(), quat[i1].copy(), None, dev)]
    ctrl, dev = fit_bezier(pts)
    if dev <= tolerance:
        return [Primitive("curve", i0, i1, position[i1].copy(), quat[i1].copy(), ctrl, dev)]
    # Split where the path strays farthest from its chord and try each half.
    a, b = pts[0], pts[-1]
    ab = b - a
    L2 = float(ab @ ab) or 1.0
    u = np.clip((pts - a) @ ab / L2, 0.0, 1.0)
    far = int(np.argmax(np.linalg.norm(pts - (a + u[:, None] * ab), axis=1)))
    k = i0 + int(np.clip(far, 2, len(pts) - 3))
    return approximate(position, quat, i0, k, tolerance) + approximate(position, quat, k, i1, tolerance)


def primitive_path(prim: Primitive, start: np.ndarray, n: int = 100) -> np.ndarray:
    """Positions (n, 3) along a primitive that starts at ``start``."""
    u = np.linspace(0.0, 1.0, n)
    if prim.kind == "curve":
        return bezier_points(np.stack([start, prim.controls[0], prim.controls[1], prim.end]), u)
    if prim.kind == "rotate":
        return np.repeat(start[None], n, axis=0)
    return start + u[:, None] * (prim.end - start)
