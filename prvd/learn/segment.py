"""Cutting the smoothed path into sub-tasks from its velocity profile (the paper's Fig. 6).

The speed of the smoothed TCP has *high-speed nodes* (local maxima) and *low-speed nodes*
(local minima). The motion break points are:

- the ends of every stationary interval, where the speed stays below ``rest_speed`` (three
  times that while the fingers act, as the point between them creeps) for at least
  ``min_rest`` (start of motion, grasp, release, end of motion);
- every low-speed node between two motions that dips well below both neighbouring peaks:
  to at most ``node_depth`` of the lower peak and by at least ``min_dip`` [m/s] (the
  preshape → approach → pregrasp → fine-adjustment transitions).

Gripper events come from the aperture: an interval where it shrinks (CLOSE) or grows (OPEN)
faster than ``aperture_rate`` by more than ``min_aperture_change``. Segments between break
points are labelled around the events: before the grasp, *reach* up to the last break point
after the fastest motion and *approach* from there; the stationary interval holding the
CLOSE event is *grasp*; the first stationary interval after it holding an OPEN event is
*release*; what follows is *retreat*. Between grasp and release, a stationary interval is a
*hold* (the hand keeps the object still: while a cup pours, say), and the motions are
*transport*, except that those after the last hold are *transport* up to the fastest of them
and *place* after it. Other stationary intervals are *rest*.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import find_peaks

LABELS = ("rest", "reach", "approach", "grasp", "transport", "hold", "place", "release", "retreat")


@dataclass(frozen=True)
class Node:
    """A high- or low-speed node: ``kind`` "high" or "low", at ``time`` [s], ``speed`` [m/s]."""

    kind: str
    time: float
    speed: float


@dataclass(frozen=True)
class GripperEvent:
    """A gripper action.

    Attributes:
        kind: "close" or "open".
        t_start: When the aperture starts changing [s].
        t_end: When it stops [s].
        aperture_before: Aperture before the event [m].
        aperture_after: Aperture after it [m].
    """

    kind: str
    t_start: float
    t_end: float
    aperture_before: float
    aperture_after: float


@dataclass(frozen=True)
class Segment:
    """A sub-task: samples ``i0..i1`` (inclusive) of the path, times [t0, t1] in [s]."""

    label: str
    t0: float
    t1: float
    i0: int
    i1: int
    moving: bool
    mean_speed: float


@dataclass(frozen=True)
class Segmentation:
    """Everything read off the velocity profile."""

    time: np.ndarray
    speed: np.ndarray
    nodes: tuple[Node, ...]
    break_points: np.ndarray
    stationary: tuple[tuple[float, float], ...]
    events: tuple[GripperEvent, ...]
    segments: tuple[Segment, ...]

    def to_json(self) -> dict:
        return {
            "break_points_s": [float(t) for t in self.break_points],
            "nodes": [asdict(n) for n in self.nodes],
            "stationary_s": [list(iv) for iv in self.stationary],
            "gripper_events": [asdict(e) for e in self.events],
            "segments": [asdict(s) for s in self.segments],
        }


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) inclusive index runs where ``mask`` is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def segment_path(
    time: np.ndarray,
    position: np.ndarray,
    aperture: np.ndarray,
    *,
    rest_speed: float = 0.012,
    min_rest: float = 0.12,
    node_depth: float = 0.6,
    min_dip: float = 0.008,
    aperture_rate: float = 0.015,
    min_aperture_change: float = 0.006,
) -> Segmentation:
    """Segments a smoothed path sampled at ``time`` (S,) [s].

    Args:
        time: Sample times in [s], increasing.
        position: (S, 3) TCP positions [m].
        aperture: (S,) apertures [m].
        rest_speed: Below this speed [m/s] the hand is at rest.
        min_rest: Shortest stationary interval [s].
        node_depth: A low-speed node breaks the motion if its speed is at most this
            fraction of the lower neighbouring peak.
        min_dip: ... and at least this much [m/s] below it.
        aperture_rate: Aperture speed [m/s] above which the gripper is acting.
        min_aperture_change: Smallest aperture change [m] of a gripper event.
    """
    time = np.asarray(time, float)
    speed = np.linalg.norm(np.gradient(position, time, axis=0), axis=1)
    dt = float(np.median(np.diff(time)))

    rate = np.gradient(aperture, time)
    # While the fingers act, the TCP (between the fingertips) creeps as they close or open:
    # the hand still counts as at rest up to three times the rest speed.
    acting = np.abs(rate) > aperture_rate
    still = (speed < rest_speed) | (acting & (speed < 3.0 * rest_speed))
    rest = [(i, j) for i, j in _intervals(still) if time[j] - time[i] >= min_rest]
    at_rest = np.zeros(len(time), bool)
    for i, j in rest:
        at_rest[i : j + 1] = True

    highs, _ = find_peaks(speed)
    lows, _ = find_peaks(-speed)
    nodes = [Node("high", float(time[i]), float(speed[i])) for i in highs if not at_rest[i]]
    breaks = []
    for i, j in rest:
        if i > 0:
            breaks.append(time[i])
        if j < len(time) - 1:
            breaks.append(time[j])
    for i in lows:
        if at_rest[i]:
            continue
        left = highs[highs < i]
        right = highs[highs > i]
        if not len(left) or not len(right):
            continue
        lower_peak = min(speed[left[-1]], speed[right[0]])
        is_break = speed[i] <= node_depth * lower_peak and lower_peak - speed[i] >= min_dip
        nodes.append(Node("low", float(time[i]), float(speed[i])))
        if is_break:
            breaks.append(time[i])
    breaks = np.unique(np.round(np.array(breaks, float), 9))
    nodes.sort(key=lambda n: n.time)

    events = []
    for sign, kind in ((-1, "close"), (1, "open")):
        for i, j in _intervals(sign * rate > aperture_rate):
            before, after = float(aperture[max(i - 1, 0)]), float(aperture[min(j + 1, len(time) - 1)])
            if abs(after - before) >= min_aperture_change:
                events.append(GripperEvent(kind, float(time[i]), float(time[j]), before, after))
    events.sort(key=lambda e: e.t_start)

    segments = _label(time, speed, breaks, rest, events, dt)
    return Segmentation(time, speed, tuple(nodes), breaks, tuple((float(time[i]), float(time[j]))
                        for i, j in rest), tuple(events), tuple(segments))


def _label(time, speed, breaks, rest, events, dt) -> list[Segment]:
    cuts = np.concatenate([[time[0]], breaks, [time[-1]]])
    idx = [int(np.clip(np.searchsorted(time, t - 1e-9), 0, len(time) - 1)) for t in cuts]
    raw = []
    for a, b in zip(idx[:-1], idx[1:]):
        if b <= a:
            continue
        mid = 0.5 * (time[a] + time[b])
        moving = not any(time[i] - dt / 2 <= mid <= time[j] + dt / 2 for i, j in rest)
        raw.append([a, b, moving])

    def holds(seg, event) -> bool:
        a, b, moving = seg
        centre = 0.5 * (event.t_start + event.t_end)
        return not moving and time[a] - dt <= centre <= time[b] + dt

    close = next((e for e in events if e.kind == "close"), None)
    labels = ["rest" if not s[2] else "" for s in raw]
    grasp_k = next((k for k, s in enumerate(raw) if close and holds(s, close)), None)
    # The release: the first OPEN after the grasp that happens with the hand at rest (an
    # aperture that seems to open while the hand carries the object is the tracked fingers
    # wavering, not a release: the object would fall).
    release_k = next((k for e in events if e.kind == "open" and (close is None or e.t_start > close.t_end)
                      for k, s in enumerate(raw) if holds(s, e) and (grasp_k is None or k > grasp_k)), None)
    if grasp_k is not None:
        labels[grasp_k] = "grasp"
    if release_k is not None:
        labels[release_k] = "release"

    def split(k0: int, k1: int, first: str, second: str) -> None:
        """Labels the moving segments in [k0, k1): ``first`` up to and including the one
        with the fastest motion, ``second`` after it."""
        moving = [k for k in range(k0, k1) if raw[k][2]]
        if not moving:
            return
        peak = max(moving, key=lambda k: speed[raw[k][0] : raw[k][1] + 1].max())
        for k in moving:
            labels[k] = first if k <= peak else second

    n = len(raw)
    g = grasp_k if grasp_k is not None else n
    r = release_k if release_k is not None else n
    split(0, g, "reach", "approach")
    if grasp_k is not None:
        holding = [k for k in range(grasp_k + 1, r) if not raw[k][2]]
        for k in holding:
            labels[k] = "hold"
        last_hold = holding[-1] if holding else grasp_k
        for k in range(grasp_k + 1, last_hold):
            if raw[k][2]:
                labels[k] = "transport"
        split(last_hold + 1, r, "transport", "place")
    if release_k is not None:
        for k in range(release_k + 1, n):
            if raw[k][2]:
                labels[k] = "retreat"
    for k, lab in enumerate(labels):
        if not lab:
            labels[k] = "reach" if grasp_k is None else "retreat"
    return [Segment(lab, float(time[a]), float(time[b]), a, b, bool(moving),
                    float(speed[a : b + 1].mean())) for (a, b, moving), lab in zip(raw, labels)]
