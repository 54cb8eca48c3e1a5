"""Human-like motion profiles: minimum-jerk time scaling (along the paths of
:class:`prvd.geometry.Bezier`).

A point-to-point human reach follows the minimum-jerk profile (Flash & Hogan, "The
coordination of arm movements", J. Neurosci. 5(7), 1985): s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ from rest
to rest. Between via-points the hand slows down but need not stop; the quintic with zero
boundary accelerations and given boundary rates is then the minimum-jerk time scaling.
"""

from __future__ import annotations

import numpy as np


def quintic_scaling(tau: np.ndarray, rate0: float = 0.0, rate1: float = 0.0) -> np.ndarray:
    """Minimum-jerk time scaling s(τ) on τ ∈ [0, 1].

    Boundary conditions: s(0) = 0, s(1) = 1, s'(0) = rate0, s'(1) = rate1, s''(0) = s''(1) = 0.
    With both rates 0 this is the rest-to-rest profile 10τ³ − 15τ⁴ + 6τ⁵.

    Args:
        tau: Normalised time in [0, 1].
        rate0: ds/dτ at τ = 0 (path fraction per segment duration).
        rate1: ds/dτ at τ = 1.
    """
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    t3, t4, t5 = t**3, t**4, t**5
    h01 = 10 * t3 - 15 * t4 + 6 * t5  # position basis: 0 -> 1
    h10 = t - 6 * t3 + 8 * t4 - 3 * t5  # start-rate basis
    h11 = -4 * t3 + 7 * t4 - 3 * t5  # end-rate basis
    return h01 + rate0 * h10 + rate1 * h11


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Rest-to-rest minimum-jerk scaling 10τ³ − 15τ⁴ + 6τ⁵."""
    return quintic_scaling(tau)
