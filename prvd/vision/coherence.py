"""Coherence of a candidate measurement with its own path and with the hand.

Path coherence is Sethi & Jain's deviation measure (the paper's [18]).

For three successive positions p0, p1, p2 of a feature, with displacements d1 = p1 − p0 and
d2 = p2 − p1, the deviation is

    φ = w1 (1 − cos θ) + w2 (1 − 2 √(|d1| |d2|) / (|d1| + |d2|))

where θ is the angle between d1 and d2: the first term penalises a change of direction, the
second a change of speed. Sethi & Jain ("Finding trajectories of feature points in a
monocular image sequence", IEEE PAMI 9(1), 1987) use w1 = 0.1, w2 = 0.9.

Coherence with the hand (:class:`HandShape`): the glove's markers sit on one hand, so the
distance between two of them keeps to a range (fixed on the back of the hand, a few
centimetres of play between fingertips). The ranges are learned from the tracks themselves,
frames where both markers are measured in both views, so nothing about a particular glove is
built in. It also keeps each pair's running mean and std of distance: a pair whose distance
spreads by less than ``RIGID_SIGMA`` is rigid on the glove (:meth:`HandShape.rigid`), and the
tracker holds a poorly measured marker's depth with it. Cost: microseconds a call.
"""

from __future__ import annotations

import numpy as np

W_DIRECTION = 0.1
W_SPEED = 0.9


def deviation(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray,
              w1: float = W_DIRECTION, w2: float = W_SPEED, eps: float = 1e-9) -> float:
    """Sethi & Jain's path deviation of the step p1 -> p2 after p0 -> p1 (any dimension).

    Returns a value in [0, w1·2 + w2]; 0 for a straight path at constant speed. A feature at
    rest (both displacements below ``eps``) has deviation 0.
    """
    d1 = np.asarray(p1, float) - np.asarray(p0, float)
    d2 = np.asarray(p2, float) - np.asarray(p1, float)
    n1, n2 = float(np.linalg.norm(d1)), float(np.linalg.norm(d2))
    if n1 < eps and n2 < eps:
        return 0.0
    if n1 < eps or n2 < eps:
        return w1 + w2  # starting or stopping: no direction to compare, speed ratio 0
    cos_theta = float(d1 @ d2) / (n1 * n2)
    return w1 * (1.0 - cos_theta) + w2 * (1.0 - 2.0 * np.sqrt(n1 * n2) / (n1 + n2))


# A distance between two of the glove's markers may leave the range seen so far by this much
# [m]: fingers flexing in a grasp move a fingertip marker 30-35 mm against the thumb's
# (thumb to index 56-88 mm in the generator's insert demo), and a tracked estimate under
# noise is a few millimetres off.
SHAPE_TOLERANCE = 0.04
# Frames of a pair measured together before its range constrains anything: one frame's
# distance is one sample of a range that the hand's articulation widens.
SHAPE_MIN_SAMPLES = 5
# Fastest change of a distance between two of the glove's markers [m/s]: 0.13-0.15 in the
# generator's demos (fingers closing in a grasp), against hand speeds of 0.3-0.6 m/s in
# transport. A learned range widens no faster, so a marker-coloured object that a track took
# for a marker drifts out of its ranges once the hand moves on.
SHAPE_RATE = 0.15
# Smallest span [m] assumed for a pair not learned yet, whatever the pairs learned so far
# span: a glove's wrist marker lies up to 0.17 m from its fingertip markers (measured on the
# generator's scripted demonstrations), while the fingertips alone span 0.03-0.1 m.
MIN_SPAN = 0.2


# A pair whose learned distance spreads by less than this std [m] is rigid on the glove and
# holds a marker's depth: middle to index fingertip 0.4-2.4 mm, middle to wrist 2-4.5 mm over
# the generator's demos (truth), against 28-31 mm for thumb to middle.
RIGID_SIGMA = 0.004
# Frames of a pair (1 s at 30 fps) before its mean distance holds anything: its spread must
# be known first.
RIGID_MIN_SAMPLES = 30
# A constraint whose normalised innovation exceeds this is not applied: the pair flexes now
# (a grasp), or the partner's estimate is off.
RIGID_GATE = 4.0


class HandShape:
    """The glove's geometry as the tracks show it: the range of each pair of markers'
    distance, learned from frames where both are measured in both views.

    A candidate for a marker is coherent with the hand when its distance to every other
    marker tracked now lies in that pair's range widened by ``tolerance``; a pair seen in
    fewer than ``min_samples`` frames only has to lie within the hand's span (the largest
    learned distance, at least ``min_span``) widened by ``tolerance``. A marker-coloured object on the table a
    hand's length away fails the pairs it has.

    Once a pair has ``min_samples`` frames, its range widens by at most ``rate`` times the
    frame interval a frame: the glove's articulation is slower than the hand's travel.

    Args:
        n_markers: Markers on the glove.
        dt: Frame interval in [s].
        tolerance: Widening of each learned range in [m].
        min_samples: Frames of a pair before its range is used.
        rate: Fastest change of a pair's distance in [m/s].
        min_span: Smallest span of the hand in [m] for pairs not learned yet.
    """

    def __init__(self, n_markers: int, dt: float, tolerance: float = SHAPE_TOLERANCE,
                 min_samples: int = SHAPE_MIN_SAMPLES, rate: float = SHAPE_RATE,
                 min_span: float = MIN_SPAN):
        self.lo = np.full((n_markers, n_markers), np.inf)
        self.hi = np.full((n_markers, n_markers), -np.inf)
        self.samples = np.zeros((n_markers, n_markers), int)
        self.tolerance = tolerance
        self.min_samples = min_samples
        self.step = rate * dt
        self.min_span = min_span
        # Running mean and second moment of each pair's distance [m], [m²] (rigid pairs).
        self.count = np.zeros((n_markers, n_markers), int)
        self.mean = np.zeros((n_markers, n_markers))
        self.m2 = np.zeros((n_markers, n_markers))

    def learn(self, positions: np.ndarray, confident: np.ndarray) -> None:
        """Widens the ranges with one frame.

        Args:
            positions: (M, 3) marker positions in [m].
            confident: (M,) bool: markers measured in both views on a confirmed track.
        """
        idx = np.flatnonzero(confident & np.isfinite(positions[:, 0]))
        if len(idx) < 2:
            return
        p = positions[idx]
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        block = np.ix_(idx, idx)
        lo, hi = self.lo[block], self.hi[block]
        young = self.samples[block] < self.min_samples
        self.lo[block] = np.where(young, np.minimum(lo, d), np.minimum(lo, np.maximum(d, lo - self.step)))
        self.hi[block] = np.where(young, np.maximum(hi, d), np.maximum(hi, np.minimum(d, hi + self.step)))
        self.samples[block] += 1
        self._learn_moments(idx, d)

    def _learn_moments(self, idx: np.ndarray, d: np.ndarray) -> None:
        """Welford's running mean and variance of the distances ``d`` [m] of markers ``idx``:
        every confident frame counts, so a pair that flexes later stops being rigid."""
        block = np.ix_(idx, idx)
        n1 = self.count[block] + 1
        mean = self.mean[block]
        mean1 = mean + (d - mean) / n1
        self.m2[block] = self.m2[block] + (d - mean) * (d - mean1)
        self.count[block], self.mean[block] = n1, mean1

    def rigid(self, m: int, others: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rigid pairs of marker ``m`` among marker indices ``others``: (their indices,
        mean distances [m], distance stds [m]), pairs spreading less than ``RIGID_SIGMA``."""
        others = np.asarray(others, int)
        n = self.count[m, others]
        std = np.sqrt(self.m2[m, others] / np.maximum(n - 1, 1))
        use = (n >= RIGID_MIN_SAMPLES) & (std < RIGID_SIGMA)
        return others[use], self.mean[m, others[use]], std[use]

    def violations(self, m: int, p: np.ndarray, others: np.ndarray, positions: np.ndarray) -> tuple[int, int]:
        """(pairs out of range, pairs with a learned range) of marker ``m`` at ``p`` [m] with
        the markers ``others`` (indices) at ``positions`` ((n, 3) [m])."""
        others = np.asarray(others, int)
        use = self.known(m, others)
        if not use.any():
            return 0, 0
        d = np.linalg.norm(np.asarray(positions).reshape(-1, 3)[use] - p, axis=1)
        o = others[use]
        out = (d < self.lo[m, o] - self.tolerance) | (d > self.hi[m, o] + self.tolerance)
        return int(out.sum()), int(use.sum())

    def known(self, m: int, others: np.ndarray) -> np.ndarray:
        """(n,) bool: which of marker indices ``others`` have a learned range with ``m``."""
        return self.samples[m, others] >= self.min_samples

    def coherent(self, m: int, p: np.ndarray, others: np.ndarray, positions: np.ndarray) -> bool:
        """Whether marker ``m`` at ``p`` [m] fits the hand: its distance to each marker of
        ``others`` (indices) at ``positions`` ((n, 3) [m]) within the learned ranges."""
        if not len(others):
            return True
        others = np.asarray(others, int)
        d = np.linalg.norm(np.asarray(positions).reshape(-1, 3) - p, axis=1)
        # A pair not learned yet is still on the hand: no farther apart than its span so far.
        learned = self.samples >= self.min_samples
        if learned.any() and np.any(d > max(self.hi[learned].max(), self.min_span) + self.tolerance):
            return False
        use = self.known(m, others)
        o, d = others[use], d[use]
        return bool(np.all((d >= self.lo[m, o] - self.tolerance) & (d <= self.hi[m, o] + self.tolerance)))
