"""Scripted human demonstrations of the world's tasks (:mod:`prvd.world.tasks`).

A task is a sequence of phases, the ones the paper reads off its Fig. 6: start of motion,
preshaping (low speed), approach (high speed), pregrasp (low speed), fine adjustment (very
low speed), grasp, transport, place, release, retreat. Each phase moves the tool centre point
(TCP, midway between the thumb and index pads) along a cubic Bézier path with a minimum-jerk
time scaling, turns the wrist by slerp, and drives the grasp closure with a minimum-jerk
profile. The hand slows to a low-speed node at every phase boundary, and stops where the
fingers act (grasp, release) or the motion starts and ends.

Variability between demonstrations is seeded: via-points move by about a centimetre or two,
durations by about 8 %, the wrist yaw by a few degrees, and a physiological tremor (8–12 Hz,
about 0.2 mm) rides on every motion.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import UnknownNameError
from ..geometry import Bezier, quaternion_to_matrix, slerp
from ..world import TaskLayout, get_task
from .hand import GlovedHand
from .profiles import minimum_jerk, quintic_scaling

PHASES = (
    "start",
    "preshape",
    "approach",
    "pregrasp",
    "fine_adjust",
    "grasp",
    "transport",
    "place",
    "release",
    "retreat",
)

# Phases during which the TCP does not move.
STATIONARY = ("start", "grasp", "release")
# Fraction of the slower neighbour's mean speed kept at a moving-to-moving boundary.
NODE_SPEED_FRACTION = 0.3
# Pitch of the hand about its own y axis [rad]: it levels the thumb–index pinch axis.
HAND_PITCH = 0.40
# Grasp height of the TCP above the bottom of the object [m] and clearance when placing [m].
GRASP_HEIGHT = 0.022
PLACE_CLEARANCE = 0.003


def hand_quat(yaw: float, pitch: float = HAND_PITCH) -> np.ndarray:
    """Wrist orientation (w, x, y, z): fingers along world yaw ``yaw``, pitched down by ``pitch``."""
    q_yaw = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    q_pitch = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, q_yaw, q_pitch)
    return out


@dataclass(frozen=True)
class Phase:
    """One phase of a scripted demonstration.

    Attributes:
        name: One of :data:`PHASES`.
        duration: Length of the phase in [s].
        path: TCP path in the world in [m].
        quat: Wrist orientation at the end of the phase (w, x, y, z).
        closure: Grasp closure at the end of the phase, in [0, 1].
    """

    name: str
    duration: float
    path: Bezier
    quat: np.ndarray
    closure: float


@dataclass
class Script:
    """A demonstration as functions of time: TCP path, wrist orientation, closure, phase.

    Attributes:
        phases: The phases in order.
        start_quat: Wrist orientation at t = 0.
        start_closure: Closure at t = 0.
        tcp_in_wrist: TCP in the wrist frame [m], fixed for the whole demonstration.
        tremor: (3, n, 3) amplitude [m], frequency [Hz] and phase [rad] of tremor sinusoids
            per axis.
        grip: Synergy of the hand used throughout.
    """

    phases: list[Phase]
    start_quat: np.ndarray
    start_closure: float
    tcp_in_wrist: np.ndarray
    tremor: np.ndarray
    grip: str = "pinch"
    _starts: np.ndarray = field(init=False, repr=False)
    _rates: list[tuple[float, float]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        durations = np.array([p.duration for p in self.phases])
        self._starts = np.concatenate([[0.0], np.cumsum(durations)])
        self._rates = self._boundary_rates()

    @property
    def duration(self) -> float:
        """Total length of the demonstration in [s]."""
        return float(self._starts[-1])

    @property
    def boundaries(self) -> np.ndarray:
        """Start times of phases 1..n-1 in [s]."""
        return self._starts[1:-1].copy()

    def _boundary_rates(self) -> list[tuple[float, float]]:
        # Speed at each boundary: zero where the hand stops, else a fraction of the slower
        # neighbour's mean speed; converted to ds/dτ rates of each phase's Bézier.
        n = len(self.phases)
        mean = [p.path.length() / p.duration for p in self.phases]
        node = np.zeros(n + 1)
        for k in range(1, n):
            a, b = self.phases[k - 1], self.phases[k]
            if a.name not in STATIONARY and b.name not in STATIONARY:
                node[k] = NODE_SPEED_FRACTION * min(mean[k - 1], mean[k])
        rates = []
        for k, p in enumerate(self.phases):
            d0 = np.linalg.norm(p.path.derivative(0.0))
            d1 = np.linalg.norm(p.path.derivative(1.0))
            r0 = node[k] * p.duration / d0 if d0 > 1e-9 else 0.0
            r1 = node[k + 1] * p.duration / d1 if d1 > 1e-9 else 0.0
            rates.append((r0, r1))
        return rates

    def phase_index(self, t: float | np.ndarray) -> int | np.ndarray:
        """Index of the phase active at time(s) ``t`` [s]."""
        k = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self.phases) - 1)
        return int(k) if np.ndim(k) == 0 else k

    def sample(self, times: np.ndarray, with_tremor: bool = True) -> tuple[np.ndarray, ...]:
        """The script at many instants at once.

        Args:
            times: (N,) times in [s].
            with_tremor: Add the physiological tremor to the TCP.

        Returns:
            tcp (N, 3) [m], wrist quaternion (N, 4), closure (N,), wrist position (N, 3) [m]
            that puts the TCP on its path.
        """
        times = np.atleast_1d(np.asarray(times, dtype=float))
        k = self.phase_index(times)
        tcp = np.empty((len(times), 3))
        quat = np.empty((len(times), 4))
        closure = np.empty(len(times))
        for j, p in enumerate(self.phases):
            sel = k == j
            if not sel.any():
                continue
            tau = (times[sel] - self._starts[j]) / p.duration
            tcp[sel] = p.path(quintic_scaling(tau, *self._rates[j]))
            s = minimum_jerk(tau)
            q0 = self.start_quat if j == 0 else self.phases[j - 1].quat
            quat[sel] = slerp(q0, p.quat, s)
            c0 = self.start_closure if j == 0 else self.phases[j - 1].closure
            closure[sel] = c0 + (p.closure - c0) * s
        if with_tremor:
            amp, freq, phase = self.tremor
            tcp += (amp * np.sin(2 * np.pi * freq * times[:, None, None] + phase)).sum(axis=2)
        wrist = tcp - quaternion_to_matrix(quat) @ self.tcp_in_wrist
        return tcp, quat, closure, wrist

    def tcp(self, t: float, with_tremor: bool = True) -> np.ndarray:
        """Scripted TCP position (3,) in [m] at time ``t`` [s]."""
        return self.sample([t], with_tremor)[0][0]

    def quat(self, t: float) -> np.ndarray:
        """Scripted wrist orientation (w, x, y, z) at time ``t`` [s]."""
        return self.sample([t])[1][0]

    def closure(self, t: float) -> float:
        """Scripted grasp closure at time ``t`` [s]."""
        return float(self.sample([t])[2][0])

    def wrist(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Wrist target position [m] and orientation at ``t`` [s] that put the TCP on its path."""
        _, quat, _, wrist = self.sample([t])
        return wrist[0], quat[0]


def script_transfer(layout: TaskLayout, hand: GlovedHand, rng: np.random.Generator) -> Script:
    """Reach, pinch, carry and put down the manipulated object: the script of both tasks."""
    obj = next(o for o in layout.objects if o.name == layout.manipulated)
    width = layout.object_size[1]
    closure_contact = hand.closure_for_gap(width)
    closure_open = hand.closure_for_gap(width + 0.028 + rng.normal(0, 0.002))
    closure_squeeze = min(1.0, closure_contact + 0.15)
    closure_rest = min(1.0, closure_contact + 0.05)

    def jitter(scale: float) -> np.ndarray:
        return rng.normal(0.0, scale, 3)

    def dur(mean: float) -> float:
        return float(mean * np.clip(1.0 + rng.normal(0.0, 0.08), 0.8, 1.2))

    yaw0 = np.pi / 2 + rng.normal(0.0, 0.04)
    turn = 0.3 + rng.normal(0.0, 0.04)
    q_start, q_grasp = hand_quat(yaw0 + 0.15), hand_quat(yaw0)
    q_place = hand_quat(yaw0 + turn)

    grasp = np.array([obj.pos[0], obj.pos[1], obj.pos[2] - layout.object_size[2] / 2 + GRASP_HEIGHT])
    grasp[:2] += rng.normal(0.0, 0.002, 2)
    place = np.asarray(layout.goal, float) + [0.0, 0.0, GRASP_HEIGHT + PLACE_CLEARANCE]
    place[:2] += rng.normal(0.0, 0.002, 2)

    start = np.array([0.02, -0.17, 0.10]) + jitter(0.012)
    preshaped = start + np.array([-0.02, 0.035, 0.03]) + jitter(0.006)
    above = grasp + [0.0, 0.0, 0.075 + rng.normal(0, 0.008)]
    pre = grasp + [0.0, 0.0, 0.022 + rng.normal(0, 0.002)]
    lift = 0.07 + rng.normal(0.0, 0.01)
    over = place + [0.0, 0.0, 0.05 + rng.normal(0, 0.006)]
    away = place + np.array([-0.03, -0.08, 0.10]) + jitter(0.012)

    mid = 0.5 * (preshaped + above) + [0.0, 0.0, 0.04] + jitter(0.015)
    phases = [
        Phase("start", dur(0.3), Bezier.line(start, start), q_start, closure_rest),
        Phase("preshape", dur(0.7), Bezier.line(start, preshaped), q_start, closure_open),
        Phase(
            "approach", dur(0.85),
            Bezier(np.stack([preshaped, mid, above + [0.0, 0.0, 0.03], above])),
            q_grasp, closure_open,
        ),
        Phase("pregrasp", dur(0.6), Bezier.line(above, pre), q_grasp, closure_open),
        Phase("fine_adjust", dur(0.6), Bezier.line(pre, grasp), q_grasp, closure_open),
        Phase("grasp", dur(0.5), Bezier.line(grasp, grasp), q_grasp, closure_squeeze),
        Phase(
            "transport", dur(1.1),
            Bezier(np.stack([grasp, grasp + [0.0, 0.0, lift], over + [0.0, 0.0, 0.03], over])),
            q_place, closure_squeeze,
        ),
        Phase("place", dur(0.7), Bezier.line(over, place), q_place, closure_squeeze),
        Phase("release", dur(0.4), Bezier.line(place, place), q_place, closure_open),
        Phase(
            "retreat", dur(0.7),
            Bezier(np.stack([place, place + [0.0, 0.0, 0.05], away + [0.0, 0.0, -0.02], away])),
            q_place, closure_rest,
        ),
    ]
    n_sines = 3
    tremor = np.stack([
        rng.uniform(0.05e-3, 0.12e-3, (3, n_sines)),
        rng.uniform(8.0, 12.0, (3, n_sines)),
        rng.uniform(0.0, 2 * np.pi, (3, n_sines)),
    ])
    return Script(
        phases=phases,
        start_quat=q_start,
        start_closure=closure_rest,
        tcp_in_wrist=hand.tcp_in_wrist(closure_contact),
        tremor=tremor,
    )


# A task's script: one demonstration drawn from the seeded generator.
ScriptFn = Callable[[TaskLayout, GlovedHand, np.random.Generator], Script]

# The demonstrator's script of each task of :data:`prvd.world.TASKS`.
SCRIPTS: dict[str, ScriptFn] = {
    "pick_place": script_transfer,
    "stack": script_transfer,
}


def script_for(task: str) -> ScriptFn:
    """The script of ``task``; raises :class:`UnknownNameError` listing the scripted tasks."""
    get_task(task)
    try:
        return SCRIPTS[task]
    except KeyError:
        raise UnknownNameError("scripted task", task, SCRIPTS) from None
