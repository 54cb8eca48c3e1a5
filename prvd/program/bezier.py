"""Cubic Bézier curves of CURVE commands flattened into straight segments (the curves
themselves are :func:`prvd.geometry.bezier_points`)."""

from __future__ import annotations

import math

import numpy as np

from ..geometry import bezier_points
from .errors import ProgramValueError

# Chord tolerance of sampled curves in [m]: the polyline stays within 1 mm of the curve.
DEFAULT_CHORD_TOLERANCE = 1e-3
# Cap on the segments of one curve. Wang's bound never needs it at the default tolerance for
# curves inside the format's ±10 m box (that needs at most ~250), but it bounds the output.
MAX_SEGMENTS = 256


def segments_for_tolerance(control: np.ndarray, tolerance: float = DEFAULT_CHORD_TOLERANCE) -> int:
    """Number of equal parameter steps whose chords stay within ``tolerance`` of the curve.

    Wang's formula (Wang 1984; e.g. Sederberg, *Computer Aided Geometric Design*, flattening
    of Bézier curves): n uniform steps of a degree-d Bézier deviate at most
    ``d(d-1)/8 · M / n²`` from the curve, where ``M = max |P_i - 2 P_(i+1) + P_(i+2)|``; so for
    a cubic ``n = ceil(sqrt(3 M / (4 tolerance)))``. A straight, evenly parametrised curve
    (M = 0) needs one segment.

    Args:
        control: (4, 3) control points in [m].
        tolerance: Largest distance in [m] allowed between the chords and the curve, > 0.

    Returns:
        The number of segments, between 1 and ``MAX_SEGMENTS``.

    Raises:
        ProgramValueError: ``tolerance`` is not > 0.
    """
    if not tolerance > 0:
        raise ProgramValueError(f"chord tolerance must be > 0 m, got {tolerance}")
    P = np.asarray(control, dtype=float)
    M = max(float(np.linalg.norm(P[i] - 2 * P[i + 1] + P[i + 2])) for i in range(2))
    n = math.ceil(math.sqrt(0.75 * M / tolerance) - 1e-12)
    return min(max(n, 1), MAX_SEGMENTS)


def sample_bezier(control: np.ndarray, tolerance: float = DEFAULT_CHORD_TOLERANCE
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The curve flattened into chords within ``tolerance``.

    Args:
        control: (4, 3) control points in [m].
        tolerance: Chord tolerance in [m].

    Returns:
        ``(s, points)``: the n parameters ``k/n`` for k = 1..n (the start is left out: the
        robot is there) and the (n, 3) points at them; the last one is exactly P3.
    """
    n = segments_for_tolerance(control, tolerance)
    s = np.arange(1, n + 1) / n
    points = bezier_points(control, s)
    points[-1] = np.asarray(control, dtype=float)[3]
    return s, points
