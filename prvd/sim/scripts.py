"""Scripted human demonstrations of the world's tasks (:mod:`prvd.world.tasks`).

A task is a sequence of phases. Picking and placing goes through the ones the paper reads off
its Fig. 6 (:data:`PHASES`): start of motion, preshaping (low speed), approach (high speed),
pregrasp (low speed), fine adjustment (very low speed), grasp, transport, place, release,
retreat. Tasks that need the wrist have phases of their own (:data:`POUR_PHASES`,
:data:`INSERT_PHASES`); a script's :attr:`Script.phase_names` are the ones it goes through,
in order, and label its ``truth.npz``. Each phase moves the tool centre point
(TCP, midway between the thumb and index pads) along a cubic Bézier path with a minimum-jerk
time scaling, turns the wrist by slerp, and drives the grasp closure with a minimum-jerk
profile. The hand slows to a low-speed node at every phase boundary, and stops where the
fingers act (grasp, release) or the motion starts and ends.

Variability between demonstrations is seeded: via-points move by about a centimetre or two,
durations by about 8 %, the wrist yaw by a few degrees, and a physiological tremor (8–12 Hz,
about 0.2 mm) rides on every motion.

The scripts of ``pour`` and ``insert`` grip square objects with the line between the finger
pads normal to two of its faces, as a person does: squeezed at a slant, the object would turn
in the fingers until it was (:func:`pad_axis`, :func:`yaw_offset`). The pour tilts the cup
about that normal, so one side wall becomes its floor and the balls roll out over it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import UnknownNameError
from ..geometry import Bezier, quaternion_to_matrix, slerp
from ..world import TaskLayout, get_task
from ..world.insert import block_of
from ..world.pour import bowl_of
from .hand import GlovedHand, grip_pose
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

# Pour: after the grasp, carry the cup over the bowl, tilt it, hold it tilted while the balls
# run out, turn it back upright, carry it back to its place and put it down.
POUR_PHASES = (
    "start", "preshape", "approach", "pregrasp", "fine_adjust", "grasp",
    "transport", "tilt", "pour", "untilt", "return", "place", "release", "retreat",
)
# Insert: carry the peg over the hole turning it by 45°, line it up just above the mouth, push
# it in slowly.
INSERT_PHASES = (
    "start", "preshape", "approach", "pregrasp", "fine_adjust", "grasp",
    "transport", "align", "insert", "release", "retreat",
)

# Phases during which the TCP does not move.
STATIONARY = ("start", "grasp", "release", "pour")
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
        name: The phase's name (one of its script's :attr:`Script.phase_names`).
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
    def phase_names(self) -> tuple[str, ...]:
        """The names of the script's phases, in the order it goes through them (each once)."""
        return tuple(dict.fromkeys(p.name for p in self.phases))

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


# Pour: the TCP (between the pads) 20 mm below the cup's rim, where the robot's gripper still
# leaves the mouth open (its housing stands 42 mm behind the TCP); where the mouth goes while
# the balls run out.
POUR_GRASP_BELOW_RIM = 0.020  # [m]
# The tilt: well past 90°, so the cup's side wall slopes 40° down to the mouth and the beads
# roll out, as a person empties a cup. It also leaves a margin for learning from the cameras:
# while the cup is tilted the thumb and index markers are mostly hidden behind it, and the
# orientation learned from vision tracks comes out 20-30° short of the truth (5 demos, seed
# 201: 101-107° against 124-135°), still past the 90° the task asks for.
POUR_TILT = np.radians(130.0)  # [rad]
POUR_MOUTH_HEIGHT = 0.13  # [m] above the table, 85 mm above the bowl's rim
POUR_MOUTH_PAST_CENTRE = -0.01  # [m] the mouth this much short of the bowl's centre
# The pour's hand reaches forward and to the right, fingers about 40° from the world x axis:
# the cup then tilts about a line across the rig's view (the rig looks from -x, +y at about
# 127°), so neither the thumb nor the index marker, at the ends of that line, goes behind the
# cup, and the back of the hand with its markers turns towards the cameras.
POUR_HAND_YAW = np.radians(40.0)  # [rad]
# Insert: the TCP 15 mm below the peg's top, so the fingertips stay clear of the block when
# the peg is down; the peg's bottom ends this far above the table (the hole's bottom).
INSERT_GRASP_BELOW_TOP = 0.015  # [m]
INSERT_END_CLEARANCE = 0.001  # [m]
INSERT_ENTRY_CLEARANCE = 0.003  # [m] the peg's bottom above the block's top before it goes in


def pad_axis(hand: GlovedHand, closure: float, grip: str = "pinch") -> np.ndarray:
    """Unit direction (3,) in the wrist frame from the thumb pad to the index pad at ``closure``."""
    scratch = mujoco.MjData(hand.model)
    scratch.qpos[hand.free_qpos : hand.free_qpos + 7] = (0, 0, 0, 1, 0, 0, 0)
    scratch.qpos[hand.joint_qpos] = grip_pose(grip, closure)
    mujoco.mj_kinematics(hand.model, scratch)
    pads = scratch.site_xpos[[hand.thumb_tip, hand.index_tip]]
    return (pads[1] - pads[0]) / np.linalg.norm(pads[1] - pads[0])


def yaw_offset(hand: GlovedHand, closure: float, pitch: float = HAND_PITCH) -> float:
    """Yaw [rad] of the thumb pad → index pad direction at ``closure`` for a hand at yaw 0
    (:func:`hand_quat`): the hand at yaw ψ − offset closes along world yaw ψ."""
    v = quaternion_to_matrix(hand_quat(0.0, pitch)) @ pad_axis(hand, closure)
    return float(np.arctan2(v[1], v[0]))


def level_pitch(hand: GlovedHand, closure: float) -> float:
    """The hand's pitch [rad] (:func:`hand_quat`) that levels the line between the finger pads
    at ``closure``: squeezed along a level line, a pinched object hangs straight below it."""
    pad = pad_axis(hand, closure)
    return float(np.arctan2(pad[2], pad[0]))


def _square_yaw_near(yaw: float, near: float) -> float:
    """The face normal of a square turned ``yaw`` [rad] (normals every 90°) nearest ``near``."""
    return float(yaw + np.round((near - yaw) / (np.pi / 2)) * (np.pi / 2))


def _axis_angle_quat(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def _tremor(rng: np.random.Generator) -> np.ndarray:
    n_sines = 3
    return np.stack([
        rng.uniform(0.05e-3, 0.12e-3, (3, n_sines)),
        rng.uniform(8.0, 12.0, (3, n_sines)),
        rng.uniform(0.0, 2 * np.pi, (3, n_sines)),
    ])


@dataclass(frozen=True)
class _Pinch:
    """Closures of a pinch on an object ``width`` [m] wide."""

    contact: float
    open: float
    squeeze: float
    rest: float

    @classmethod
    def on(cls, hand: GlovedHand, width: float, rng: np.random.Generator) -> _Pinch:
        contact = hand.closure_for_gap(width)
        return cls(contact, hand.closure_for_gap(width + 0.028 + rng.normal(0, 0.002)),
                   min(1.0, contact + 0.15), min(1.0, contact + 0.05))


class _Variation:
    """A demonstration's seeded variability: jittered points and durations."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def jitter(self, scale: float) -> np.ndarray:
        return self.rng.normal(0.0, scale, 3)

    def dur(self, mean: float) -> float:
        return float(mean * np.clip(1.0 + self.rng.normal(0.0, 0.08), 0.8, 1.2))


def _reach_and_grasp(v: _Variation, grasp: np.ndarray, q_start: np.ndarray, q_grasp: np.ndarray,
                     pinch: _Pinch) -> list[Phase]:
    """Start, preshape, approach, pregrasp, fine adjustment and grasp of an object whose
    grasp point (TCP) is ``grasp`` [m]."""
    rng = v.rng
    start = np.array([0.02, -0.17, 0.10]) + v.jitter(0.012)
    preshaped = start + np.array([-0.02, 0.035, 0.03]) + v.jitter(0.006)
    above = grasp + [0.0, 0.0, 0.075 + rng.normal(0, 0.008)]
    pre = grasp + [0.0, 0.0, 0.022 + rng.normal(0, 0.002)]
    mid = 0.5 * (preshaped + above) + [0.0, 0.0, 0.04] + v.jitter(0.015)
    return [
        Phase("start", v.dur(0.3), Bezier.line(start, start), q_start, pinch.rest),
        Phase("preshape", v.dur(0.7), Bezier.line(start, preshaped), q_start, pinch.open),
        Phase("approach", v.dur(0.85), Bezier(np.stack([preshaped, mid, above + [0.0, 0.0, 0.03], above])),
              q_grasp, pinch.open),
        Phase("pregrasp", v.dur(0.6), Bezier.line(above, pre), q_grasp, pinch.open),
        Phase("fine_adjust", v.dur(0.6), Bezier.line(pre, grasp), q_grasp, pinch.open),
        Phase("grasp", v.dur(0.5), Bezier.line(grasp, grasp), q_grasp, pinch.squeeze),
    ]


def script_pour(layout: TaskLayout, hand: GlovedHand, rng: np.random.Generator) -> Script:
    """Pinch the cup below its rim, carry it over the bowl, tilt it by about 130° about the
    normal of the faces it holds so the balls roll out, hold it while they run, turn it back,
    carry it back and put it down where it stood."""
    v = _Variation(rng)
    cup = next(o for o in layout.objects if o.name == layout.manipulated)
    bowl = bowl_of(layout)
    size = np.asarray(layout.object_size, float)
    pinch = _Pinch.on(hand, size[1], rng)
    normal = _square_yaw_near(cup.yaw, POUR_HAND_YAW)  # of the faces the fingers close on
    yaw0 = normal - yaw_offset(hand, pinch.contact) + rng.normal(0.0, 0.03)
    q_start, q_grasp = hand_quat(yaw0 + 0.15), hand_quat(yaw0)

    bottom = np.array([cup.pos[0], cup.pos[1], cup.pos[2] - size[2] / 2])
    height = size[2] - POUR_GRASP_BELOW_RIM  # of the TCP above the cup's bottom
    grasp = bottom + [0.0, 0.0, height]
    grasp[:2] += rng.normal(0.0, 0.002, 2)

    # The tilt: about the horizontal normal of the faces the fingers hold, so one side wall of
    # the cup becomes its floor and the balls roll out over it (tilted about a slanting axis
    # they would wedge in a corner), the way that brings the mouth towards the bowl.
    axis = np.array([np.cos(normal), np.sin(normal), 0.0])
    tilt = POUR_TILT + rng.normal(0.0, np.radians(3.0))
    towards = np.asarray(bowl.pos[:2], float) - bottom[:2]
    sign = max((1.0, -1.0), key=lambda s: float(
        (quaternion_to_matrix(_axis_angle_quat(axis, s * tilt)) @ [0.0, 0.0, 1.0])[:2] @ towards))
    turn = _axis_angle_quat(axis, sign * tilt)
    q_tilt = _quat_mul(turn, q_grasp)
    # Where the TCP must be for the mouth (the rim's centre, on the cup's axis 20 mm above the
    # TCP) to come over the bowl.
    cup_axis = quaternion_to_matrix(turn) @ [0.0, 0.0, 1.0]
    lateral = cup_axis[:2] / np.linalg.norm(cup_axis[:2])
    mouth = np.array([*(np.asarray(bowl.pos[:2]) + POUR_MOUTH_PAST_CENTRE * lateral), POUR_MOUTH_HEIGHT])
    pour = mouth - POUR_GRASP_BELOW_RIM * cup_axis + v.jitter(0.004)

    place = np.asarray(layout.goal, float) + [0.0, 0.0, height + PLACE_CLEARANCE]
    place[:2] += rng.normal(0.0, 0.002, 2)
    lift = 0.08 + rng.normal(0.0, 0.01)
    over = place + [0.0, 0.0, 0.05 + rng.normal(0, 0.006)]
    away = place + np.array([-0.03, -0.08, 0.10]) + v.jitter(0.012)

    phases = _reach_and_grasp(v, grasp, q_start, q_grasp, pinch) + [
        Phase("transport", v.dur(1.3),
              Bezier(np.stack([grasp, grasp + [0.0, 0.0, lift], pour + [0.0, 0.0, 0.04], pour])),
              q_grasp, pinch.squeeze),
        Phase("tilt", v.dur(1.1), Bezier.line(pour, pour), q_tilt, pinch.squeeze),
        Phase("pour", v.dur(0.9), Bezier.line(pour, pour), q_tilt, pinch.squeeze),
        Phase("untilt", v.dur(0.9), Bezier.line(pour, pour), q_grasp, pinch.squeeze),
        Phase("return", v.dur(1.2),
              Bezier(np.stack([pour, pour + [0.0, 0.0, 0.03], over + [0.0, 0.0, 0.03], over])),
              q_grasp, pinch.squeeze),
        Phase("place", v.dur(0.7), Bezier.line(over, place), q_grasp, pinch.squeeze),
        Phase("release", v.dur(0.4), Bezier.line(place, place), q_grasp, pinch.open),
        Phase("retreat", v.dur(0.7),
              Bezier(np.stack([place, place + [0.0, 0.0, 0.05], away + [0.0, 0.0, -0.02], away])),
              q_grasp, pinch.rest),
    ]
    return Script(phases=phases, start_quat=q_start, start_closure=pinch.rest,
                  tcp_in_wrist=hand.tcp_in_wrist(pinch.contact), tremor=_tremor(rng))


def script_insert(layout: TaskLayout, hand: GlovedHand, rng: np.random.Generator) -> Script:
    """Pinch the peg near its top, carry it over the hole turning the wrist to the hole's yaw
    (by at most 45°), line it up just above the mouth, and push it in slowly."""
    v = _Variation(rng)
    peg = next(o for o in layout.objects if o.name == layout.manipulated)
    block = block_of(layout)
    size = np.asarray(layout.object_size, float)
    pinch = _Pinch.on(hand, size[1], rng)
    # A thin peg closes the pinch nearly shut, where the line between the pads slants: the
    # hand is pitched to level it, or the squeeze would roll the peg in the fingers.
    pitch = level_pitch(hand, pinch.contact)
    normal = _square_yaw_near(peg.yaw, np.pi / 2)  # of the faces the fingers close on
    yaw0 = normal - yaw_offset(hand, pinch.contact, pitch) + rng.normal(0.0, 0.03)
    # The smallest turn that lines the peg's faces up with the hole's: within ±45°.
    turn = float((block.yaw - peg.yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4)
    q_start, q_grasp = hand_quat(yaw0 + 0.15, pitch), hand_quat(yaw0, pitch)
    q_insert = hand_quat(yaw0 + turn, pitch)

    bottom = np.array([peg.pos[0], peg.pos[1], peg.pos[2] - size[2] / 2])
    height = size[2] - INSERT_GRASP_BELOW_TOP
    offset = rng.normal(0.0, 0.002, 2)  # where along the peg's faces the fingers land
    grasp = bottom + [offset[0], offset[1], height]
    # The person lines the peg (not the fingers) up with the hole, to about half a millimetre:
    # the grasp offset turns with the wrist.
    c, s = np.cos(turn), np.sin(turn)
    hole = np.asarray(block.pos[:2], float) + [c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]]
    hole += rng.normal(0.0, 0.0005, 2)
    top = block.pos[2] * 2.0  # the block stands on the table, its frame at its centre
    place = np.array([*hole, height + INSERT_END_CLEARANCE])
    entry = np.array([*hole, top + height + INSERT_ENTRY_CLEARANCE])
    over = entry + [0.0, 0.0, 0.04 + rng.normal(0.0, 0.004)]
    lift = 0.07 + rng.normal(0.0, 0.008)
    away = place + np.array([-0.03, -0.08, 0.10]) + v.jitter(0.012)

    phases = _reach_and_grasp(v, grasp, q_start, q_grasp, pinch) + [
        Phase("transport", v.dur(1.2),
              Bezier(np.stack([grasp, grasp + [0.0, 0.0, lift], over + [0.0, 0.0, 0.03], over])),
              q_insert, pinch.squeeze),
        Phase("align", v.dur(0.7), Bezier.line(over, entry), q_insert, pinch.squeeze),
        Phase("insert", v.dur(1.0), Bezier.line(entry, place), q_insert, pinch.squeeze),
        Phase("release", v.dur(0.4), Bezier.line(place, place), q_insert, pinch.open),
        Phase("retreat", v.dur(0.8),
              Bezier(np.stack([place, place + [0.0, 0.0, 0.06], away + [0.0, 0.0, -0.02], away])),
              q_insert, pinch.rest),
    ]
    return Script(phases=phases, start_quat=q_start, start_closure=pinch.rest,
                  tcp_in_wrist=hand.tcp_in_wrist(pinch.contact), tremor=_tremor(rng))


# A task's script: one demonstration drawn from the seeded generator.
ScriptFn = Callable[[TaskLayout, GlovedHand, np.random.Generator], Script]

# The demonstrator's script of each task of :data:`prvd.world.TASKS`.
SCRIPTS: dict[str, ScriptFn] = {
    "pick_place": script_transfer,
    "stack": script_transfer,
    "pour": script_pour,
    "insert": script_insert,
}


def script_for(task: str) -> ScriptFn:
    """The script of ``task``; raises :class:`UnknownNameError` listing the scripted tasks."""
    get_task(task)
    try:
        return SCRIPTS[task]
    except KeyError:
        raise UnknownNameError("scripted task", task, SCRIPTS) from None
