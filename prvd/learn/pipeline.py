"""From the demonstrations of a task to one optimal smooth path, its sub-tasks and a program.

1. Each demonstration's gripper trajectory comes from its markers (``truth.npz`` or a
   ``tracks.npz``; tracking a demo is the pipeline's job, :mod:`prvd.pipeline`).
2. The demonstrations are aligned: time-normalised, then dynamic time warping against a
   reference demonstration, so corresponding moments line up. The warped features are the
   TCP velocity and the TCP position about the demonstration's mean (scaled by
   ``ALIGN_POSITION_WEIGHT``): velocity lines up rests, peaks and nodes whatever the
   offsets between demonstrations, position keeps the warp from sliding along the path.
3. The trajectory bundle of the TCP (and of the thumb and index, as in the paper's Figs. 7–8)
   is built from all demonstrations.
4. Position, aperture and orientation are smoothed across all demonstrations with the vector
   smoothing spline of eq. 1 in its general form, over the reference's normalised time (λ by
   GCV). Orientation is smoothed as quaternion components, sign-aligned to one hemisphere,
   and renormalised.
5. The smoothed path is segmented from its velocity profile and turned into a program.

Where the demonstrations have truth, :func:`orientation_error` measures how well the learned
orientation follows the demonstrated hand (the truth palm pose), at corresponding moments
and with the glove's constant offset removed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..demo import DemoReader
from ..errors import PrvdError
from ..markers import Grip
from ..schema import MAX_COORDINATE, bad_position, check_arrays, read_npz
from ..tracks import Tracks
from .align import Alignment, LearnError, align_demonstrations
from .bundle import TrajectoryBundle
from .effector import EffectorTrajectory, chordal_mean, effector_from_tracks, effector_from_truth
from .segment import Segmentation, segment_path
from .spline import SmoothingSpline, fit_smoothing_spline

PATH_RATE = 60.0  # [Hz] sampling of the learned path
ALIGN_POSITION_WEIGHT = 3.0  # [1/s] weight of position against velocity in the warp
# Frames a demonstration needs: velocities by finite differences need two, and the cubic
# smoothing spline of eq. 1 has a curvature to weigh only from four; the gap filler needs as many.
MIN_FRAMES = 4


@dataclass(frozen=True)
class LearnedPath:
    """The optimal path: ``time`` (S,) [s], ``position`` (S, 3) [m], ``quat`` (S, 4) (w, x, y, z),
    ``aperture`` (S,) gap between the gripper's pads [m]."""

    time: np.ndarray
    position: np.ndarray
    quat: np.ndarray
    aperture: np.ndarray

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, time=self.time, position=self.position, quat=self.quat,
                            aperture=self.aperture)

    @classmethod
    def load(cls, path: str | Path) -> LearnedPath:
        """Reads a ``path.npz`` that ``prvd learn`` wrote.

        Raises:
            LearnError: The file is missing, no npz, another prvd file (a ``tracks.npz``, a
                ``bundle.npz``), or holds arrays of the wrong shape or non-finite values.
        """
        path = Path(path)
        if not path.is_file():
            raise LearnError(f"{path}: no such learned path (a path.npz that prvd learn writes)")
        arrays = read_npz(path, LearnError)
        if "time" not in arrays or "position" not in arrays or "quat" not in arrays:
            if {"status", "marker_names"} & set(arrays):
                kind = "a truth file (truth.npz)" if "wrist" in arrays else "a tracks file (marker tracks)"
                raise LearnError(f"{path}: {kind}, not a learned path; give the "
                                 "path.npz that prvd learn writes beside program.prvd")
        check_arrays(arrays, _PATH_ARRAYS, f"{path} (a learned path)", LearnError)
        for key in _PATH_ARRAYS:
            if not np.all(np.isfinite(arrays[key])):
                raise LearnError(f"{path}: {key}: holds NaN or Infinity; a learned path is finite")
        if arrays["time"].size < 2 or np.any(np.diff(arrays["time"]) <= 0):
            raise LearnError(f"{path}: time: {arrays['time'].size} samples; expected at least two samples "
                             "at increasing times in [s] (a path to score against)")
        far = bad_position(arrays["position"])
        if far is not None:
            raise LearnError(f"{path}: position[{far[0]}]: {arrays['position'][far].tolist()}; expected "
                             f"world coordinates within {MAX_COORDINATE:g} m")
        norm = np.linalg.norm(arrays["quat"], axis=1)
        off = np.abs(norm - 1.0) > QUAT_TOLERANCE
        if np.any(off):
            k = int(np.argmax(off))
            raise LearnError(f"{path}: quat[{k}]: {arrays['quat'][k].tolist()} has norm {norm[k]:.6g}; "
                             f"expected unit quaternions (w, x, y, z), norm 1 within {QUAT_TOLERANCE:g}")
        if np.any(arrays["aperture"] < 0):
            k = int(np.argmax(arrays["aperture"] < 0))
            raise LearnError(f"{path}: aperture[{k}]: {arrays['aperture'][k]:g} m; expected a gap between "
                             "the gripper's pads of at least 0 m")
        return cls(arrays["time"], arrays["position"], arrays["quat"], arrays["aperture"])


# [1] How far from 1 a path.npz quaternion's norm may be: learn writes them normalised in
# float64 (error ~1e-16); 1e-6 allows any float32 round trip and refuses a zero or scaled one.
QUAT_TOLERANCE = 1e-6
# The arrays of path.npz: (shape, kind), S samples (prvd.schema.check_arrays).
_PATH_ARRAYS = {"time": (("S",), "number"), "position": (("S", 3), "number"), "quat": (("S", 4), "number"),
                "aperture": (("S",), "number")}


@dataclass
class Learned:
    """Everything ``learn`` computes."""

    demos: list[EffectorTrajectory]
    features: dict[str, list[np.ndarray]]
    alignment: Alignment
    bundle: TrajectoryBundle
    feature_bundles: dict[str, TrajectoryBundle]
    splines: dict[str, SmoothingSpline]
    path: LearnedPath
    segmentation: Segmentation
    reference_duration: float
    position_data: list[tuple[np.ndarray, np.ndarray]] = dataclasses.field(default_factory=list)

    def refit_position(self, distance_constraints=(), point_constraints=()) -> LearnedPath:
        """The path with its position refitted by eq. 1 under constraints, λ as before.

        Args:
            distance_constraints: ``(s, centre, radius)``: the path at normalised time s
                within ``radius`` [m] of ``centre``.
            point_constraints: ``(s, point)``: the path through ``point`` at time s.
        """
        spline = fit_smoothing_spline(self.position_data, lam=self.splines["position"].lam,
                                      domain=(0.0, 1.0), distance_constraints=distance_constraints,
                                      point_constraints=point_constraints)
        s = self.path.time / self.reference_duration
        return LearnedPath(self.path.time, spline(s), self.path.quat, self.path.aperture)


def _fill_gaps(e: EffectorTrajectory) -> EffectorTrajectory:
    """Linear interpolation of invalid frames (lost markers) from the valid ones."""
    if e.valid.all():
        return e
    if e.valid.sum() < MIN_FRAMES:
        raise PrvdError(f"a demonstration has fewer than {MIN_FRAMES} frames with thumb, index and wrist "
                        "markers")
    t, v = e.time, e.valid
    fill = lambda a: np.stack([np.interp(t, t[v], a[v, k]) for k in range(a.shape[1])], axis=1)  # noqa: E731
    q = fill(e.quat)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return EffectorTrajectory(t, fill(e.position), q, np.interp(t, t[v], e.aperture[v]), np.ones_like(v))


def effector_from_demo(
    demo: DemoReader, tracks: Tracks | None = None
) -> tuple[EffectorTrajectory, dict[str, np.ndarray]]:
    """One demonstration's gripper trajectory (gaps filled), and its grip markers' paths.

    Args:
        demo: The demo dir; its ``markers.json`` gives the grip (markers and standoff).
        tracks: Marker trajectories of the demo (``tracks.npz``); its ``truth.npz`` when None.

    Returns:
        The trajectory, and per grip marker name the (N, 3) positions [m] of the frames where
        it was seen.
    """
    grip = demo.markers.grip or Grip()
    if tracks is None:
        truth = demo.truth()
        e = effector_from_truth(truth, where=str(demo.path), grip=grip)
        names, pos = list(truth["marker_names"]), truth["markers"]
    else:
        e = effector_from_tracks(tracks, where=str(demo.path), grip=grip)
        names, pos = list(tracks.marker_names), tracks.position
    if len(e.time) < MIN_FRAMES:
        source = "truth.npz" if tracks is None else "its tracks"
        raise LearnError(f"{demo.path}: {len(e.time)} frame{'s' if len(e.time) != 1 else ''} ({source}); "
                         f"learning needs at least {MIN_FRAMES} frames per demonstration")
    features = {}
    for f in grip.markers:
        p = pos[:, names.index(f)]
        features[f] = p[np.isfinite(p).all(axis=1)]
    return _fill_gaps(e), features


def learn(
    effectors: Sequence[EffectorTrajectory],
    features: dict[str, list[np.ndarray]] | None = None,
    lam: float | None = None,
) -> Learned:
    """Aligns, bundles, smooths and segments the demonstrations' gripper trajectories.

    Args:
        effectors: One gripper trajectory per demonstration (no invalid frames).
        features: Per feature name, one (N_j, 3) path per demonstration, for feature bundles.
        lam: Smoothing parameter λ of eq. 1 for the position; chosen by GCV when None.
    """
    if len(effectors) < 1:
        raise PrvdError("learning needs at least one demonstration")
    for i, e in enumerate(effectors):
        if len(e.time) < MIN_FRAMES:
            raise LearnError(f"demonstration {i}: {len(e.time)} frames; learning needs at least "
                             f"{MIN_FRAMES} frames per demonstration")
    features_dtw = [
        np.hstack([np.gradient(e.position, e.time, axis=0),
                   ALIGN_POSITION_WEIGHT * (e.position - e.position.mean(axis=0))])
        for e in effectors
    ]
    alignment = align_demonstrations(features_dtw, [e.time for e in effectors])

    def matched(paths: Sequence[np.ndarray]) -> np.ndarray:
        """(K, J, 3) positions of each demonstration at the aligned moments."""
        return np.stack([
            np.stack([np.interp(alignment.s_demo[j], (e.time - e.time[0]) / (e.time[-1] - e.time[0]),
                                p[:, k]) for k in range(3)], axis=1)
            for j, (e, p) in enumerate(zip(effectors, paths))
        ], axis=1)

    # The bundle's tube is made of the TCP positions at the aligned moments.
    alignment = dataclasses.replace(alignment, points=matched([e.position for e in effectors]))
    ref = effectors[alignment.reference]
    duration = float(ref.time[-1] - ref.time[0])

    # Every sample of every demonstration, placed on the reference's normalised time.
    on_ref = []
    for j, e in enumerate(effectors):
        s_own = (e.time - e.time[0]) / (e.time[-1] - e.time[0])
        on_ref.append(np.interp(s_own, alignment.s_demo[j], alignment.s_ref))
    q_ref = ref.quat[len(ref.quat) // 2]
    quats = [np.where((e.quat @ q_ref)[:, None] < 0, -e.quat, e.quat) for e in effectors]

    def fit(values, lam=None) -> SmoothingSpline:
        return fit_smoothing_spline(list(zip(on_ref, values)), lam=lam, domain=(0.0, 1.0))

    splines = {
        "position": fit([e.position for e in effectors], lam),
        "aperture": fit([e.aperture[:, None] for e in effectors]),
        "quat": fit(quats),
    }
    n = max(int(round(duration * PATH_RATE)) + 1, 8)
    s = np.linspace(0.0, 1.0, n)
    quat = splines["quat"](s)
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    path = LearnedPath(time=s * duration, position=splines["position"](s), quat=quat,
                       aperture=splines["aperture"](s)[:, 0])
    segmentation = segment_path(path.time, path.position, path.aperture)
    bundle = TrajectoryBundle.from_demos([e.position for e in effectors], alignment)
    feature_bundles = {}
    for name, paths in (features or {}).items():
        # A feature seen in every frame lines up with the TCP's alignment; else hull only.
        same = all(len(p) == len(e.time) for p, e in zip(paths, effectors))
        feature_alignment = dataclasses.replace(alignment, points=matched(paths)) if same else None
        feature_bundles[name] = TrajectoryBundle.from_demos(paths, feature_alignment)
    return Learned(list(effectors), dict(features or {}), alignment, bundle, feature_bundles, splines, path,
                   segmentation, duration, list(zip(on_ref, [e.position for e in effectors])))


class OrientationError(NamedTuple):
    """The learned path's orientation against the demonstrated hand's.

    Attributes:
        rms_deg: RMS angle [deg] between the learned orientation and the demonstrated hand's,
            glove offset removed, over the reference's aligned moments.
        max_deg: The largest such angle [deg].
        offset_deg: Angle [deg] of the constant rotation between the learned frame and the
            hand's (the glove's offset, removed above).
        demo_spread_deg: RMS angle [deg] of the demonstrations' hand orientations about their
            mean at each moment: how much the demonstrator varied, which no learned path can
            follow in every demonstration.
        demos: Demonstrations with truth that were compared.
        samples: Aligned moments compared.
    """

    rms_deg: float
    max_deg: float
    offset_deg: float
    demo_spread_deg: float
    demos: int
    samples: int

    def to_json(self) -> dict:
        return {"rms_error_deg": self.rms_deg, "max_error_deg": self.max_deg,
                "glove_offset_deg": self.offset_deg, "demo_spread_rms_deg": self.demo_spread_deg,
                "demos": self.demos, "samples": self.samples}


def _rotations(quat_wxyz: np.ndarray) -> Rotation:
    q = np.asarray(quat_wxyz, dtype=float)
    return Rotation.from_quat(np.concatenate([q[:, 1:], q[:, :1]], axis=1))


def orientation_error(
    learned: Learned, hand: Sequence[tuple[np.ndarray, np.ndarray] | None]
) -> OrientationError | None:
    """How far the learned orientation is from the demonstrated hand's, at aligned moments.

    At every reference sample k of the alignment, each demonstration j is at its own
    normalised time ``s_demo[j, k]``; its hand orientation there is slerped from its truth,
    and the demonstrated orientation at k is the chordal mean (:func:`chordal_mean`) over the
    demonstrations. The learned path is read at the reference's normalised time ``s_ref[k]``.
    The glove's constant offset C, between the frame the markers give and the palm's, is the
    chordal mean of ``R_hand(k)^T R_learned(k)``; the errors are the angles of
    ``(R_hand(k) C)^T R_learned(k)``.

    Args:
        learned: The result of :func:`learn`.
        hand: Per demonstration, in the order of ``learned.demos``: the truth hand pose's
            times (F,) [s] (the demonstration's clock) and quaternions (F, 4) (w, x, y, z),
            e.g. ``truth.npz``'s ``time`` and ``wrist[:, 3:]``; None where there is no truth.

    Returns:
        The errors, or None when no demonstration has truth.

    Raises:
        PrvdError: ``hand`` does not give one entry per demonstration.
    """
    if len(hand) != len(learned.demos):
        raise PrvdError(f"orientation error: {len(hand)} hand trajectories for {len(learned.demos)} "
                        "demonstrations; give one per demonstration (None where there is no truth)")
    alignment = learned.alignment
    per_demo = []
    for j, (e, h) in enumerate(zip(learned.demos, hand)):
        if h is None:
            continue
        t_hand, q_hand = (np.asarray(a, dtype=float) for a in h)
        t = e.time[0] + alignment.s_demo[j] * (e.time[-1] - e.time[0])
        per_demo.append(Slerp(t_hand, _rotations(q_hand))(np.clip(t, t_hand[0], t_hand[-1])).as_matrix())
    if not per_demo:
        return None
    R_demos = np.stack(per_demo)  # (J', K, 3, 3)
    R_hand = np.stack([chordal_mean(R_demos[:, k]) for k in range(R_demos.shape[1])])
    path_s = learned.path.time / learned.reference_duration
    R_learned = Slerp(path_s, _rotations(learned.path.quat))(np.clip(alignment.s_ref, 0.0, 1.0)).as_matrix()
    relative = np.einsum("kji,kjl->kil", R_hand, R_learned)
    offset = chordal_mean(relative)
    residual = Rotation.from_matrix(np.einsum("ji,kjl->kil", offset, relative)).magnitude()
    spread = Rotation.from_matrix(np.einsum("dkji,kjl->dkil", R_demos, R_hand).reshape(-1, 3, 3)).magnitude()
    return OrientationError(
        rms_deg=float(np.degrees(np.sqrt(np.mean(residual**2)))),
        max_deg=float(np.degrees(residual.max())),
        offset_deg=float(np.degrees(Rotation.from_matrix(offset).magnitude())),
        demo_spread_deg=float(np.degrees(np.sqrt(np.mean(spread**2)))),
        demos=len(per_demo), samples=len(residual))
