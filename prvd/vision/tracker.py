"""Simultaneous detection and tracking of the glove markers in stereo (the paper's Steps I–X).

Initialisation (Steps I–III): the first stereo pair is segmented whole with the fitted
colour model; each marker's blobs are paired across the views by colour (the marker's own
cluster) and placement (the pair must triangulate consistently, in front of both cameras and
near the hand), and both blobs must be whole images of the marker sphere at the depth the
pair gives (:mod:`prvd.vision.measurement`) or show at least a third of its outline. An iterated EKF
per marker starts at the triangulated point.

Tracking (Steps IV–IX): each filter predicts the marker's 3-D position; a window is cropped
in both views around the predicted image of the marker, sized from the predicted pixel
covariance and the marker's predicted image radius; only the windows are segmented. Each
blob is measured against the predicted image of the sphere: a whole blob by its centroid, a
partly hidden one by the circle fitted to its visible outline, with a covariance that says
how well that arc fixes the centre; a blob too small, too large or not round is no
measurement. Measurements are gated by their Mahalanobis distance to the prediction (the
blob's covariance included), a stereo pair jointly as well; several candidates are resolved
by path coherence (Sethi & Jain's deviation, in 3-D); the chosen pixels update the IEKF
through the rig's full projection model with their covariances. A view whose window lies
outside the image measures nothing, so a marker outside an image is at most measured in the
other view, and one outside both is predicted or lost, never measured. No measurement means
an occlusion: the prediction is kept (status 2) until the position uncertainty grows past a
bound, then the marker is lost (status 3) and searched for in the whole frame.

The hand (:class:`prvd.vision.coherence.HandShape`): the range of each pair of markers'
distance is learned from the frames where both are measured in both views. A lost marker is
searched for only while other markers are measured in both views, and a candidate must fit
their ranges; when every marker is lost, tracks restart only from at least
``MIN_START_MARKERS`` candidates that fit the hand together. A restarted track is reported
lost until ``CONFIRM_FRAMES`` more frames have measured it in both views on the hand; one
that the hand's shape does not know yet must also be seen to move with the markers measured
when it was found, once they have travelled ``COMOTION_TRAVEL``. A
track whose distances to most of the other markers leave their ranges (it took an object of
its colour, and the hand moved on) is dropped: a doubtful marker is lost, not measured.
The glove's rigid pairs (a distance that the tracks show barely changes, e.g. middle
fingertip to index fingertip or to the wrist) hold the depth of a marker measured in one view,
or showing less than ``HOLD_ARC_DEG`` of its outline, or predicted: one soft distance
constraint per rigid partner measured in both views (:meth:`StereoTracker._hold_shape`). A
marker measured in one view whose position std still exceeds ``ONE_VIEW_SIGMA`` is reported
predicted: its depth is a guess.

Colours: a marker whose colour the first frames do not show (the marker is out of view, or
markers.json names a colour no marker on the glove has) is *absent* from the colour model
(:mod:`prvd.vision.colour_model`) and is not searched for; every ``probe_interval`` frames
the tracker looks for pixels of its colour and fits the colour model again once they
appear (at most ``MAX_REFITS`` times a demo). A marker whose colour no fit of the demo found
is refused at the end
(:class:`UnknownMarkerColour`): tracks of a marker that was never there would be silence
dressed as data.

Each marker also learns its own colour as the cameras show it: the mean and covariance of the
core of its confirmed whole images in both views, a running average that follows exposure
and light drift. In a window, pixels of that colour within 2 px of the pixels the colour
model gives the marker are the marker's too: the shaded rim of a dark sphere that the colour
model, fitted once on the first frames, gives to the background.

Step X (each demonstration) is :func:`track_demo` called per demo dir.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from ..demo import DemoReader
from ..errors import DatasetError
from ..rig import Camera
from ..tracks import LOST, MEASURED_BOTH, MEASURED_ONE, PREDICTED, Tracks
from .blobs import Blob, Window, find_blobs
from .coherence import RIGID_GATE, HandShape, deviation
from .colour_model import NEAR_NOMINAL, MarkerColourModel
from .frame_report import FrameReport, MarkerView, nothing_seen
from .iekf import StereoIEKF
from .measurement import BlobMeasurement, blob_fill, measure_blob
from .sphere_image import SphereImage, sphere_image
from .triangulation import triangulate

# chi² quantiles at 99.9 %: gates of one view's blob (2 dof) and of a stereo pair (4 dof)
# against the prediction, and of a stereo pair's own consistency (4 pixels - 3 coordinates).
GATE_2DOF = 13.8
GATE_4DOF = 18.5
GATE_PAIR = 10.8
# Unmodelled error of a stereo pair's consistency check [px]: calibration, motion blur and
# the views' different rasterisation; added to each view's measurement covariance there.
PAIR_SIGMA = 1.0
# Predicted position std [m] under which the joint 4-dof gate alone checks a pair: it holds
# both pixels to one 3-D point within a few millimetres, a pixel or so at the rig's depth.
PAIR_CHECK_SIGMA = 0.005
# A marker's fill ratio κ (segmented over predicted area of a whole marker) stays in this
# range; shading can darken a sphere's rim out of its cluster (κ ≈ 0.87 in the lab
# conditions, measured), but no marker loses half.
KAPPA_RANGE = (0.5, 1.3)
KAPPA_RATE = 0.1  # weight of a new whole blob's fill in the running κ
WHOLE_ARC_DEG = 330.0  # a blob showing this much of its outline [deg] shows the whole marker
# Fewest pixels of an absent marker's colour (at the probe's 1-in-16 sampling) that make the
# tracker fit its colour model again: ~64 pixels, well under a marker's image.
PROBE_PIXELS = 4
MAX_PROBE_BACKOFF = 16  # a refit that finds nothing doubles the probe interval, up to this
# Most refits of the colour model a demo gets for absent markers: in noise or among objects
# of a marker's colour the look finds pixels of it every time, and a fit costs 0.1-1 s.
MAX_REFITS = 3
# Smallest blob [px] a full-frame search considers: a marker 1.5 m from the default rig is a
# ~30 px disc; noise and texture leave blobs of a few pixels by the thousand.
SEARCH_MIN_AREA = 12
SEARCH_BLOBS = 6  # largest blobs a view offers a full-frame search
# A track starts (or restarts) only from blobs showing at least a third of their outline [deg].
START_ARC_DEG = 120.0
# The marker's own colour, learned from the inner part of its confirmed whole images: pixels
# within this fraction of the predicted radius of the measured centre (the rim is shaded and
# mixed with the background), the weight of a new frame in the running statistics, the floor
# of the colour covariance [RGB units²] (8-bit quantisation and compression), and the gate:
# χ² with 3 degrees of freedom at 99 %.
COLOUR_CORE = 0.7
COLOUR_RATE = 0.2
COLOUR_EVERY = 4  # frames between updates: exposure and light drift over seconds
COLOUR_FLOOR = 9.0
COLOUR_GATE = 11.3
_GROW = np.ones((5, 5), np.uint8)  # the marker's colour is taken within 2 px of its pixels
# Fewest markers that start the tracks when none is tracked: one blob of a marker's colour,
# alone, is no more the hand than any marker-coloured object in the scene.
MIN_START_MARKERS = 2
# A start candidate farther than this many marker radii from the chosen one is another object
# (two blobs of one marker, split by a highlight, lie within a radius of each other).
RIVAL_GAP = 3.0
# Frames measured in both views, after the one that found it, before a marker found again by
# a search is reported: an object of its colour near the hand passes one frame's checks more
# easily than three frames' gates in a row.
CONFIRM_FRAMES = 2
# A marker found by a search before the hand's shape knows it (no learned distance to the
# markers measured) must share the hand's motion: once those markers have travelled
# COMOTION_TRAVEL [m] since it was found, it must have followed them to within
# COMOTION_NOISE [m] (tracked positions under noise) plus half their travel. A fingertip
# moves with the hand; an object of its colour left on the table does not. Until then it
# is not reported.
COMOTION_TRAVEL = 0.03
COMOTION_NOISE = 0.01
# A marker measured in one view only is reported measured while its position std stays under
# this [m], twice the ~10 mm a two-view track keeps along its depth at this rig (0.5 px per
# view, ~26 mm of depth per pixel of disparity); beyond it the depth is a guess, so predicted.
ONE_VIEW_SIGMA = 0.02
# A marker showing less of its outline than this [deg] in a view is held by its rigid pairs:
# the arc fit of a marker hidden by a finger is off by a few tenths of a pixel for frames on
# end (several millimetres of depth), while a nearly whole outline fixes the depth better
# than a pair that flexes a few millimetres in a grasp (thumb to wrist, 5 mm).
HOLD_ARC_DEG = 270.0
# Unmodelled error [m] of a rigid pair's distance constraint: the partner's estimate beyond its
# filter covariance (a tracked marker's RMS error is 1.5-2 mm).
SHAPE_HOLD_NOISE = 0.002


class UnknownMarkerColour(DatasetError):
    """A marker of markers.json whose colour no frame of the demo shows."""


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of the tracker.

    Attributes:
        method: Colour clustering ("hos", "mahalanobis", "euclidean").
        n_background: Background clusters besides one cluster per marker.
        order: Order m of the HOS expansion.
        model: Motion model of the IEKF: "cv" (constant velocity) or "ca" (acceleration).
        accel_sigma: Process noise of the motion model: white acceleration in [m/s²].
        pixel_sigma: Measurement noise of a whole blob's centroid in [px].
        iterations: Most IEKF iterations per update.
        tol: IEKF convergence: the iterations stop once a step moves the state less [m].
        window_sigmas: Window half-size in predicted pixel standard deviations.
        min_window: Smallest window half-size in [px] (besides the marker's own radius).
        max_window: Largest window half-size in [px].
        max_position_sigma: An unseen marker whose position std exceeds this [m] is lost,
            unless other markers carry it; one seen in a single view, at 2.5 times this.
        max_occluded: Frames a marker carried by the others may stay unseen before it is lost.
        max_reprojection: Largest reprojection error [px] of a stereo pair found by search.
        hand_radius: Markers found by a full-frame search must lie this close [m] to the
            other markers' centre (placement on the hand).
        neighbour_radius: ... and this close [m] to the nearest tracked marker.
        min_area: Smallest blob in [px].
        probe_interval: Frames between looks for the colour of a marker absent from the
            colour model.
        full_frame: Segment the whole frame every frame instead of windows (for comparison).
    """

    method: str = "hos"
    n_background: int = 6
    order: int = 4
    model: str = "cv"
    accel_sigma: float = 4.0
    pixel_sigma: float = 0.5
    iterations: int = 5
    tol: float = 1e-6
    window_sigmas: float = 4.0
    min_window: float = 6.0
    max_window: float = 90.0
    max_position_sigma: float = 0.04
    max_occluded: int = 60
    max_reprojection: float = 3.0
    hand_radius: float = 0.3
    # The glove's wrist marker lies up to 0.17 m from its nearest fingertip marker (measured
    # on the generator's scripted demonstrations, every task).
    neighbour_radius: float = 0.2
    min_area: int = 3
    probe_interval: int = 5
    full_frame: bool = False


def _stereo_frames(demo: DemoReader, cams: list[str]) -> Iterator[list[np.ndarray]]:
    """Both views frame by frame; raises if one view ends before the other."""
    streams = [demo.frames(c) for c in cams]
    for k in itertools.count():
        frames = [next(s, None) for s in streams]
        if all(f is None for f in frames):
            return
        if any(f is None for f in frames):
            short = [c for c, f in zip(cams, frames) if f is None]
            raise DatasetError(
                f"{demo.path}: views have different frame counts: {', '.join(short)} "
                f"ended after {k} frames while the other view goes on"
            )
        yield frames


class _MarkerTrack:
    """Per-marker state: its filter, its recent estimates, misses."""

    def __init__(self, n_views: int):
        self.filter: StereoIEKF | None = None
        self.history: list[np.ndarray] = []
        self.just_started = False
        self.unseen = 0  # consecutive frames without a measurement
        self.tentative = 0  # frames still to confirm a track a search restarted
        self.age = 0  # frames since the track started
        # Where a search found it and where the markers measured then were, while it must
        # still show that it moves with them (COMOTION_TRAVEL).
        self.anchor: tuple[np.ndarray, dict[int, np.ndarray]] | None = None
        self.colour: tuple[np.ndarray, np.ndarray] | None = None  # (mean, second moment) [RGB]
        self.colour_inverse: np.ndarray | None = None
        self.partial = False  # this frame's measurement missed a view or showed little outline
        self.carried = False
        self.kappa = np.ones(n_views)  # fill ratio κ of a whole blob, per view

    def recent(self) -> list[np.ndarray]:
        return self.history[-2:]


@dataclass(frozen=True)
class _Candidate:
    """A measurement of one view: projected-centre pixel, covariance, and what made it."""

    pixel: np.ndarray
    covariance: np.ndarray
    measurement: BlobMeasurement


class StereoTracker:
    """Tracks every marker of a marker set through a stereo sequence.

    Args:
        cameras: The stereo pair.
        markers: Marker set (names, colours, radii).
        fps: Frame rate in [Hz].
        config: Tracker settings.
        record: Keep a :class:`FrameReport` of every step in ``report`` (for overlays).

    Attributes:
        report: The last step's :class:`FrameReport` (when ``record``).
        colour_found: (M,) whether each marker's colour was present in a colour model fit.
    """

    def __init__(self, cameras: list[Camera], markers, fps: float, config: TrackerConfig | None = None,
                 record: bool = False):
        self.cameras = cameras
        self.markers = markers
        self.dt = 1.0 / fps
        self.config = config or TrackerConfig()
        self.record = record
        self.report: FrameReport | None = None
        self.model: MarkerColourModel | None = None
        self.tracks = [_MarkerTrack(len(cameras)) for _ in markers]
        self.shape = HandShape(len(markers), self.dt)
        self.colour_found = np.zeros(len(markers), bool)
        self.first_fit: MarkerColourModel | None = None
        self._image_size = (cameras[0].width, cameras[0].height)
        self._frame_labels: list[np.ndarray] | None = None
        self._next_probe = 0
        self._probe_backoff = 1
        self._refits = 0
        self._started = False  # whether tracks were ever started (a later start is a restart)
        self._views: list[list[MarkerView]] = []

    # Helpers.
    def _radius(self, m: int) -> float:
        return float(self.markers.markers[m].radius)

    def _images(self, m: int, p: np.ndarray) -> list[SphereImage | None]:
        return [sphere_image(cam, p, self._radius(m)) for cam in self.cameras]

    def _fit_colours(self, frames: list[np.ndarray]) -> None:
        c = self.config
        extra = {"order": c.order} if c.method == "hos" else {}
        self.model = MarkerColourModel.fit(frames, self.markers, method=c.method,
                                           n_background=c.n_background, **extra)
        self.first_fit = self.first_fit or self.model
        self.colour_found |= self.model.present

    def _probe(self, k: int, frames: list[np.ndarray]) -> None:
        """Fits the colour model again once an absent marker's colour shows up."""
        if self.model.present.all() or k < self._next_probe or self._refits >= MAX_REFITS:
            return
        absent = ~self.model.present
        seen = any((self.model.candidates(f)[absent] >= PROBE_PIXELS).any() for f in frames)
        if seen:
            before = self.model.present.copy()
            self._fit_colours(frames)
            self._refits += 1
            gained = (self.model.present & ~before).any()
            self._probe_backoff = 1 if gained else min(2 * self._probe_backoff, MAX_PROBE_BACKOFF)
        self._next_probe = k + self.config.probe_interval * self._probe_backoff

    def _blobs(self, frames, m: int, windows: list[Window], min_area: int | None = None) -> list[list[Blob]]:
        out = []
        for v, (frame, window) in enumerate(zip(frames, windows)):
            if window is None or window.empty:
                out.append([])
                continue
            crop = window.crop(frame)
            if self._frame_labels is not None:  # the whole frame is segmented once a frame
                labels = window.crop(self._frame_labels[v])
            else:
                labels = self.model.marker_labels(crop)
            mask = labels == m + 1
            track = self.tracks[m]
            if self._frame_labels is None and track.colour is not None and mask.any():
                # The pixels of the marker's own colour as its confirmed images showed it.
                ring = cv2.dilate(mask.view(np.uint8), _GROW).astype(bool) & ~mask
                d = crop[ring].astype(float) - track.colour[0]
                mask[ring] = np.einsum("ij,jk,ik->i", d, track.colour_inverse, d) <= COLOUR_GATE
            # Scattered neighbours of a broad cluster (shaded objects, compression bleed) are
            # no round blob of the marker's size: the measurement rejects them.
            out.append(find_blobs(mask, window, min_area or self.config.min_area))
        return out

    def _pair_consistent(self, pixels: np.ndarray, covariances: np.ndarray,
                         start: np.ndarray) -> np.ndarray | None:
        """The 3-D point of a stereo pair of measurements if they agree, else None.

        The point minimising the weighted reprojection error, by Gauss–Newton from ``start``
        (the prediction) with the cameras' scalar projection; the pair agrees when the χ² of
        its residuals against their covariances (plus ``PAIR_SIGMA``) is within ``GATE_PAIR``.
        """
        weights = [np.linalg.inv(cov + np.eye(2) * PAIR_SIGMA**2) for cov in covariances]
        p = np.asarray(start, dtype=float).copy()
        chi2 = math.inf
        for _ in range(3):  # from the prediction, a pixel or two off: converged in two steps
            JtWJ, JtWr, chi2 = np.zeros((3, 3)), np.zeros(3), 0.0
            for cam, z, W in zip(self.cameras, pixels, weights):
                hit = cam.project_point(p)
                if hit is None:
                    return None
                uv, J = hit
                r = z - uv
                JtW = J.T @ W
                JtWJ += JtW @ J
                JtWr += JtW @ r
                chi2 += float(r @ W @ r)
            step = np.linalg.solve(JtWJ, JtWr)
            if float(np.max(np.abs(step))) < 1e-5:
                break  # chi2 is that of p itself
            p += step
        if chi2 > GATE_PAIR or any(cam.to_camera(p)[2] <= 0.05 for cam in self.cameras):
            return None
        return p

    def _start(self, m: int, p: np.ndarray, kappa: np.ndarray) -> None:
        c = self.config
        f = StereoIEKF(self.cameras, self.dt, model=c.model, accel_sigma=c.accel_sigma,
                       pixel_sigma=c.pixel_sigma, iterations=c.iterations, tol=c.tol)
        f.initialize(p)
        track = self.tracks[m]
        track.filter = f
        track.history = [p]
        track.age = 0
        track.kappa = kappa.copy()  # kept through losses: it belongs to the marker

    def _candidates(self, frames, m: int,
                    hand: tuple[np.ndarray, np.ndarray] | None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Full-frame search (Steps I–II): (3-D point, fill ratios κ) of the stereo pairs of
        marker ``m``'s blobs that are whole images of the marker at the depth they
        triangulate to, placed on the hand (``hand``: the indices and (n, 3) positions [m]
        of the markers tracked now, None for none); best first (largest, then best
        reprojection)."""
        h, w = frames[0].shape[:2]
        blobs = self._blobs(frames, m, [Window.full(w, h) for _ in frames], SEARCH_MIN_AREA)
        blobs = [view[:SEARCH_BLOBS] for view in blobs]
        # Each blob's viewing ray, once: (optical centre, direction) in the world.
        rays = []
        for cam, view in zip(self.cameras, blobs):
            xy = cam.undistort_pixels(np.array([b.centroid for b in view]).reshape(-1, 2))
            dirs = np.concatenate([xy, np.ones((len(view), 1))], axis=1) @ cam.R
            rays.append((cam.position, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)))
        found = []
        for (i, a), (j, b) in itertools.product(enumerate(blobs[0]), enumerate(blobs[1])):
            pix = np.stack([a.centroid, b.centroid])
            p = _closest_point(rays[0][0], rays[0][1][i], rays[1][0], rays[1][1][j])
            if p is None or any(cam.to_camera(p)[2] <= 0.05 for cam in self.cameras):
                continue
            hits = [cam.project_point(p) for cam in self.cameras]
            if any(hit is None for hit in hits):
                continue
            reproj = max(float(np.linalg.norm(hit[0] - px)) for hit, px in zip(hits, pix))
            if reproj > self.config.max_reprojection:
                continue
            if hand is not None and len(hand[0]):
                others, placed = hand
                gaps = np.linalg.norm(placed - p, axis=1)
                if (np.linalg.norm(p - np.median(placed, axis=0)) > self.config.hand_radius
                        or gaps.min() > self.config.neighbour_radius
                        or not self.shape.coherent(m, p, others, placed)):
                    continue
            images = self._images(m, p)
            if any(im is None for im in images):
                continue
            # Whole markers at this depth (their fill is the marker's κ in the view), or blobs
            # showing a third of the marker's outline.
            meas, kappa = [], self.tracks[m].kappa.copy()
            for v, (bl, im) in enumerate(zip((a, b), images)):
                fill = blob_fill(bl, im)
                mm = None
                if KAPPA_RANGE[0] <= fill <= KAPPA_RANGE[1]:
                    mm = measure_blob(bl, im, self._image_size, kappa=fill,
                                      pixel_sigma=self.config.pixel_sigma)
                if mm is not None and mm.kind == "whole":
                    kappa[v] = fill
                else:
                    mm = measure_blob(bl, im, self._image_size, kappa=float(kappa[v]),
                                      pixel_sigma=self.config.pixel_sigma)
                meas.append(mm)
            if any(mm is None or mm.arc_deg < START_ARC_DEG for mm in meas):
                continue
            centres = np.stack([mm.centre - im.offset for mm, im in zip(meas, images)])
            refined = triangulate(self.cameras, centres)
            found.append(((-min(a.area, b.area), reproj), refined, kappa))
        found.sort(key=lambda item: item[0])
        return [(p, kappa) for _, p, kappa in found]

    def _initial_points(self, frames) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Marker placement when nothing is tracked yet: of the combinations of the markers'
        candidates (a marker may be left out) that fit the hand's shape learned so far and lie
        within ``hand_radius`` of their median, the one with the most markers, then the one
        whose points lie closest together; none with fewer than ``MIN_START_MARKERS``."""
        options = {m: self._candidates(frames, m, None)[:3] for m in range(len(self.markers))
                   if self.model.present[m]}
        options = {m: c for m, c in options.items() if c}
        fewest = min(MIN_START_MARKERS, int(self.model.present.sum()))
        if len(options) < fewest:
            return {}
        keys = list(options)
        best, best_key = None, (0, np.inf)
        for combo in itertools.product(*([None, *options[m]] for m in keys)):
            picked = [(m, pk) for m, pk in zip(keys, combo) if pk is not None]
            if not picked or len(picked) < max(fewest, best_key[0]):  # no marker present: no start
                continue
            idx = np.array([m for m, _ in picked])
            pts = np.array([pk[0] for _, pk in picked])
            centre = np.median(pts, axis=0)
            if np.any(np.linalg.norm(pts - centre, axis=1) > self.config.hand_radius):
                continue
            spread = float(np.linalg.norm(pts - centre, axis=1).sum())
            key = (len(picked), spread)
            if key[0] < best_key[0] or (key[0] == best_key[0] and spread >= best_key[1]):
                continue
            if all(self.shape.coherent(m, p, idx[idx != m], pts[idx != m]) for m, p in zip(idx, pts)):
                best, best_key = dict(picked), key
        if not best:
            return {}
        # A marker with a rival candidate, another object of its colour that the hand could
        # hold in its place, is left out of the start: it is searched for again once the hand
        # moves, and the search takes only a candidate seen to move with the hand.
        ambiguous = [m for m in best if self._has_rival(m, best, options[m])]
        if len(best) - len(ambiguous) >= fewest:
            for m in ambiguous:
                del best[m]
        return best

    def _has_rival(self, m: int, chosen: dict, candidates: list) -> bool:
        """Whether marker ``m`` has a candidate other than its chosen one, farther than
        ``RIVAL_GAP`` marker radii from it [m], that fits the hand of the other chosen
        markers as well (within ``hand_radius`` of their median and their learned ranges)."""
        others = np.array([o for o in chosen if o != m], int)
        placed = np.array([chosen[o][0] for o in others]).reshape(-1, 3)
        if not len(others):
            return False
        centre = np.median(placed, axis=0)
        mine = chosen[m][0]
        for p, _ in candidates:
            if np.linalg.norm(p - mine) <= RIVAL_GAP * self._radius(m):
                continue
            if (np.linalg.norm(p - centre) <= self.config.hand_radius
                    and self.shape.coherent(m, p, others, placed)):
                return True
        return False

    def _hand(self, exclude: int, status: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Indices and (n, 3) positions [m] of the other markers on confirmed tracks measured in
        both views this frame (``status``), or None: a predicted marker may have drifted."""
        idx = [i for i, t in enumerate(self.tracks)
               if i != exclude and t.filter and not t.tentative and status[i] == MEASURED_BOTH]
        return (np.array(idx), np.array([self.tracks[i].filter.position for i in idx])) if idx else None

    def _windows(self, images: list[SphereImage | None], pred_cov: np.ndarray) -> list[Window | None]:
        c = self.config
        out: list[Window | None] = []
        for cam, im, cov in zip(self.cameras, images, pred_cov):
            if c.full_frame:
                out.append(Window.full(cam.width, cam.height))
                continue
            if im is None or not np.all(np.isfinite(cov)):
                out.append(None)
                continue
            half = c.window_sigmas * np.sqrt(np.maximum(np.diag(cov), 0.0)) + im.extent() + c.min_window
            half = np.minimum(half, c.max_window + im.extent())
            window = Window.around(im.centre, half[0], half[1], cam.width, cam.height)
            out.append(None if window.empty else window)
        return out

    def _measure(self, m: int, blobs: list[list[Blob]], windows, images,
                 frames: list[np.ndarray] | None = None) -> list[list[_Candidate]]:
        """The blobs that measure the marker, view by view, as projected-centre candidates
        (placed on the frames' true edges where ``frames`` are given)."""
        track = self.tracks[m]
        out = []
        for v, (bl, window, im) in enumerate(zip(blobs, windows, images)):
            found = []
            for b in bl[:6]:
                # A blob cut by the window (away from the image border) is part of something
                # larger of a similar colour.
                if im is None or b.touches(window, self._image_size):
                    continue
                mm = measure_blob(b, im, self._image_size, kappa=float(track.kappa[v]),
                                  pixel_sigma=self.config.pixel_sigma,
                                  image=frames[v] if frames is not None else None)
                if mm is not None:
                    found.append(_Candidate(mm.centre - im.offset, mm.covariance, mm))
            out.append(found)
        return out

    def _choose(self, m: int, candidates: list[list[_Candidate]],
                predicted: tuple[np.ndarray, np.ndarray] | None = None) -> list[_Candidate | None]:
        """The candidate each view updates with (None where none is acceptable); ``predicted``
        is the filter's ``predicted_pixels()`` if the caller has it."""
        track = self.tracks[m]
        f = track.filter
        pred_px, pred_cov = predicted if predicted is not None else f.predicted_pixels()
        C = len(self.cameras)
        sigma = None  # [m] the position's largest standard deviation, once a pair needs it
        gated: list[list[_Candidate | None]] = []
        for cands, px, cov in zip(candidates, pred_px, pred_cov):
            ok = []
            for cand in cands:
                d = cand.pixel - px
                S = cov + cand.covariance
                if np.all(np.isfinite(d)) and float(d @ np.linalg.solve(S, d)) <= GATE_2DOF:
                    ok.append(cand)
            gated.append(ok[:4] or [None])

        def stack(choice) -> tuple[np.ndarray, np.ndarray]:
            pix = np.full((C, 2), np.nan)
            cov = np.stack([np.eye(2) * self.config.pixel_sigma**2] * C)
            for v, cand in enumerate(choice):
                if cand is not None:
                    pix[v], cov[v] = cand.pixel, cand.covariance
            return pix, cov

        single = all(len(g) == 1 for g in gated)
        options = []
        for choice in itertools.product(*gated):
            n = sum(c is not None for c in choice)
            if n == 0:
                continue
            pix, cov = stack(choice)
            if f.innovation_distance(pix, cov) ** 2 > (GATE_4DOF if n >= 2 else GATE_2DOF):
                continue
            p = None
            if n >= 2:
                # With one candidate a view and a prediction known to within PAIR_CHECK_SIGMA,
                # the joint gate pins the pair to one point already; otherwise the pair's own
                # consistency decides (and gives the point for the path coherence).
                if single and sigma is None:
                    sigma = float(np.sqrt(np.max(np.linalg.eigvalsh(f.position_covariance))))
                p = (f.position if single and sigma < PAIR_CHECK_SIGMA
                     else self._pair_consistent(pix, cov, f.position))
                if p is None:
                    continue
            options.append((choice, p))
        if not options:
            return [None] * C
        both = [o for o in options if o[1] is not None]
        if both:
            options = both
        if len(options) == 1:
            return list(options[0][0])
        # Several blobs: the path coherence of the candidate step decides (Step VII).
        recent = track.recent()
        prediction = f.position

        def score(option) -> float:
            choice, p = option
            if p is None:
                return float(f.innovation_distance(*stack(choice)))
            if len(recent) == 2:
                return deviation(recent[0], recent[1], p) + float(np.linalg.norm(p - prediction))
            return float(np.linalg.norm(p - prediction))

        return list(min(options, key=score)[0])

    def _learn_colour(self, m: int, frames, chosen: list[_Candidate | None], images) -> None:
        """Updates the marker's colour statistics from the core of its whole images."""
        track = self.tracks[m]
        if any(c is None or c.measurement.kind != "whole" for c in chosen):
            return
        pixels = []
        for frame, cand, im in zip(frames, chosen, images):
            r = COLOUR_CORE * im.radius
            u, v = cand.measurement.centre
            h, w = frame.shape[:2]
            x0, x1 = max(int(u - r), 0), min(int(u + r) + 2, w)
            y0, y1 = max(int(v - r), 0), min(int(v + r) + 2, h)
            ys, xs = np.mgrid[y0:y1, x0:x1]
            inside = (xs - u) ** 2 + (ys - v) ** 2 <= r * r
            pixels.append(frame[y0:y1, x0:x1][inside])
        px = np.concatenate(pixels).astype(float)
        if len(px) < 6:
            return
        mean, moment = px.mean(axis=0), px.T @ px / len(px)
        if track.colour is not None:
            mean = track.colour[0] + COLOUR_RATE * (mean - track.colour[0])
            moment = track.colour[1] + COLOUR_RATE * (moment - track.colour[1])
        track.colour = (mean, moment)
        cov = moment - np.outer(mean, mean) + np.eye(3) * COLOUR_FLOOR
        track.colour_inverse = np.linalg.inv(cov)

    def _learn_fill(self, m: int, chosen: list[_Candidate | None]) -> None:
        """Updates the marker's fill ratio κ from blobs that show the whole outline (the
        running mean of their fill)."""
        track = self.tracks[m]
        for v, cand in enumerate(chosen):
            if cand is not None and cand.measurement.arc_deg >= WHOLE_ARC_DEG:
                fill = cand.measurement.fill
                track.kappa[v] = float(np.clip(track.kappa[v] + KAPPA_RATE * (fill - track.kappa[v]),
                                               *KAPPA_RANGE))

    # The sequence.
    def step(self, k: int, frames: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Processes stereo frame ``k``: (positions (M, 3), status (M,), covariances (M, 3, 3))."""
        M, C = len(self.markers), len(self.cameras)
        if self.model is None:
            self._fit_colours(frames)
            self._next_probe = self.config.probe_interval
        else:
            self._probe(k, frames)
        # Full-frame mode (and any frame needing a search) segments each view whole, once.
        needs_search = any(t.filter is None and self.model.present[m] for m, t in enumerate(self.tracks))
        self._frame_labels = ([self.model.marker_labels(f) for f in frames]
                              if self.config.full_frame or needs_search else None)
        position = np.full((M, 3), np.nan)
        status = np.full(M, LOST, np.uint8)
        covariance = np.full((M, 3, 3), np.nan)
        self._views = [[nothing_seen() for _ in range(C)] for _ in range(M)]
        if all(t.filter is None for t in self.tracks):
            restart = self._started
            for m, (p, kappa) in self._initial_points(frames).items():
                self._start(m, p, kappa)
                self.tracks[m].just_started = True
                self.tracks[m].tentative = CONFIRM_FRAMES if restart else 0
                self._started = True
        # Confirmed tracks first, then tentative ones (checked against the hand measured now),
        # then searches.
        order = sorted(range(M), key=lambda i: (self.tracks[i].filter is None, self.tracks[i].tentative > 0))
        for m in order:
            track = self.tracks[m]
            if track.just_started:
                track.just_started = False
                status[m] = MEASURED_BOTH
                self._record_search(m)
            elif track.filter is None:
                if not self.model.present[m]:
                    continue
                hand = self._hand(m, status)
                if hand is None:
                    continue  # no hand to place it on this frame
                found = self._candidates(frames, m, hand)
                if not found:
                    continue
                self._start(m, *found[0])
                track.tentative = CONFIRM_FRAMES
                track.anchor = (None if self.shape.known(m, hand[0]).any() else
                                (found[0][0].copy(), {int(n): q.copy() for n, q in zip(*hand)}))
                status[m] = MEASURED_BOTH
                self._record_search(m)
            else:
                f = track.filter
                f.predict()
                pred_px, pred_cov = f.predicted_pixels()
                images = self._images(m, f.position)
                windows = self._windows(images, pred_cov)
                blobs = self._blobs(frames, m, windows)
                chosen = self._choose(m, self._measure(m, blobs, windows, images, frames),
                                      (pred_px, pred_cov))
                n_views = sum(c is not None for c in chosen)
                track.partial = n_views < C or any(c.measurement.arc_deg < HOLD_ARC_DEG for c in chosen)
                measured = np.full((C, 2), np.nan)
                if n_views:
                    pix = np.stack([c.pixel if c is not None else np.full(2, np.nan) for c in chosen])
                    cov = np.stack([c.covariance if c is not None else np.eye(2) for c in chosen])
                    f.update(pix, cov)
                    measured = pix
                    status[m] = MEASURED_BOTH if n_views >= 2 else MEASURED_ONE
                    track.unseen = 0
                    self._learn_fill(m, chosen)
                    if not track.tentative and n_views == C and (track.colour is None
                                                                 or track.age % COLOUR_EVERY == 0):
                        self._learn_colour(m, frames, chosen, images)
                else:
                    status[m] = PREDICTED
                    track.unseen += 1
                if track.tentative:
                    # A restarted track is confirmed by consecutive frames measured in both
                    # views, on the hand, or dropped.
                    hand = self._hand(m, status)
                    moves = self._moves_with_hand(track, status)
                    if (n_views < 2 or moves is False
                            or (hand is not None and not self.shape.coherent(m, f.position, *hand))):
                        track.filter, track.history, track.unseen, track.tentative = None, [], 0, 0
                        status[m] = LOST
                        continue
                    if moves is True:
                        track.anchor = None
                    if track.anchor is None or track.tentative > 1:
                        track.tentative -= 1
                if self.record:
                    self._views[m] = [
                        MarkerView(windows[v], pred_px[v], measured[v],
                                   chosen[v].measurement.kind if chosen[v] is not None else "",
                                   np.full(2, np.nan),
                                   images[v].radius if images[v] is not None else float("nan"))
                        for v in range(C)]
            track.history.append(track.filter.position.copy())
            track.history = track.history[-3:]
            track.age += 1
        self._drop_incoherent(status)
        self._carry_unseen(status)
        self._hold_shape(status)
        for m, track in enumerate(self.tracks):
            if track.filter is None:
                continue
            sigma = float(np.sqrt(np.max(np.linalg.eigvalsh(track.filter.position_covariance))))
            # Unseen and not carried by the hand: lost once too uncertain. Seen in one view: two
            # of three directions are measured; only a runaway depth loses it.
            limit = self.config.max_position_sigma
            lost = ((status[m] == PREDICTED and not track.carried and sigma > limit)
                    or (status[m] == MEASURED_ONE and sigma > 2.5 * limit)
                    or track.unseen > self.config.max_occluded)
            if lost:
                track.filter, track.history, track.unseen, track.tentative = None, [], 0, 0
                status[m] = LOST
                continue
            if track.tentative:
                status[m] = LOST  # not reported before it is confirmed
                continue
            if status[m] == MEASURED_ONE and sigma > ONE_VIEW_SIGMA:
                status[m] = PREDICTED  # one view fixed two directions; the depth is a guess
            position[m] = track.filter.position
            covariance[m] = track.filter.position_covariance
        self.shape.learn(position, status == MEASURED_BOTH)
        if self.record:
            for m in range(M):
                if np.isfinite(position[m, 0]):
                    self._views[m] = [view._replace(estimate=cam.project(position[m]))
                                      for view, cam in zip(self._views[m], self.cameras)]
            self.report = FrameReport(k, k * self.dt, status.copy(), self._views)
        return position, status, covariance

    def _record_search(self, m: int) -> None:
        if not self.record:
            return
        p = self.tracks[m].filter.position
        images = self._images(m, p)
        self._views[m] = [MarkerView(None, np.full(2, np.nan), cam.project(p), "search", np.full(2, np.nan),
                                     im.radius if im is not None else float("nan"))
                          for cam, im in zip(self.cameras, images)]

    def _moves_with_hand(self, track: _MarkerTrack, status: np.ndarray) -> bool | None:
        """Whether a track found before the hand's shape knew it shares the hand's motion
        (``COMOTION_TRAVEL``): decided once the hand has travelled that far, None before (or
        while none of its markers is measured); True for a track without an anchor."""
        if track.anchor is None:
            return True
        p0, hand0 = track.anchor
        common = [n for n in hand0 if status[n] == MEASURED_BOTH and self.tracks[n].filter is not None
                  and not self.tracks[n].tentative]
        if not common:
            return None
        moved = np.mean([self.tracks[n].filter.position - hand0[n] for n in common], axis=0)
        travel = float(np.linalg.norm(moved))
        apart = float(np.linalg.norm(track.filter.position - p0 - moved))
        if travel < COMOTION_TRAVEL:
            return None
        return apart <= COMOTION_NOISE + 0.5 * travel

    def _drop_incoherent(self, status: np.ndarray) -> None:
        """Drops the tracks that left the hand's shape (:class:`HandShape`): a marker measured
        in both views whose distances to most of the other markers measured so are out of
        their learned ranges; of two that disagree only with each other, the younger track.
        Such a track has most likely taken an object of the marker's colour near the hand."""
        both = [m for m, t in enumerate(self.tracks)
                if status[m] == MEASURED_BOTH and t.filter is not None and not t.tentative]
        for m in sorted(both, key=lambda i: self.tracks[i].age):
            others = np.array([n for n in both if n != m], int)
            if not len(others):
                continue
            placed = np.array([self.tracks[n].filter.position for n in others])
            bad, known = self.shape.violations(m, self.tracks[m].filter.position, others, placed)
            if known and 2 * bad > known:
                track = self.tracks[m]
                track.filter, track.history, track.unseen, track.tentative = None, [], 0, 0
                status[m] = LOST
                both.remove(m)


    def _hold_shape(self, status: np.ndarray) -> None:
        """Holds each poorly measured marker (one view, a small arc, or none) to its rigid pairs
        (:meth:`HandShape.rigid`) with the markers measured in both views: one soft distance
        constraint per pair on its filter. One view's pixels, or two partly hidden outlines at
        this rig's disparity (~26 mm of depth a pixel), fix a marker's depth poorly; the glove's
        rigid pairs fix it along the lines to their partners. A pair out of its gate
        (``RIGID_GATE``) flexes now, or its partner is off, and is skipped."""
        confident = [n for n, t in enumerate(self.tracks)
                     if status[n] == MEASURED_BOTH and t.filter is not None and not t.tentative]
        if not confident:
            return
        anchors = {n: (self.tracks[n].filter.position, self.tracks[n].filter.position_covariance)
                   for n in confident}
        for m, track in enumerate(self.tracks):
            # A marker whose views are whole fixes its own depth as well as the pair would.
            if track.filter is None or track.tentative or status[m] == LOST or not track.partial:
                continue
            partners, means, stds = self.shape.rigid(m, np.array([n for n in confident if n != m], int))
            for n, mean, std in zip(partners, means, stds):
                q, Q = anchors[int(n)]
                line = track.filter.position - q
                line = line / max(float(np.linalg.norm(line)), 1e-9)
                sigma = math.sqrt(std**2 + float(line @ Q @ line) + SHAPE_HOLD_NOISE**2)
                S = math.sqrt(float(line @ track.filter.position_covariance @ line) + sigma**2)
                if abs(float(np.linalg.norm(track.filter.position - q)) - mean) <= RIGID_GATE * S:
                    track.filter.update_distance(q, mean, sigma)
            if len(partners) and track.history:
                track.history[-1] = track.filter.position.copy()

    def _carry_unseen(self, status: np.ndarray) -> None:
        """Moves each unseen marker with the mean motion of the markers measured in both
        views (the glove is one hand): its last position plus their mean displacement."""
        seen = [t for m, t in enumerate(self.tracks)
                if status[m] == MEASURED_BOTH and t.filter is not None and not t.tentative
                and len(t.history) >= 2]
        for m, track in enumerate(self.tracks):
            track.carried = False
            if status[m] != PREDICTED or not seen or len(track.history) < 2:
                continue
            delta = np.mean([t.history[-1] - t.history[-2] for t in seen], axis=0)
            velocity = np.mean([t.filter.velocity for t in seen], axis=0)
            carried = track.history[-2] + delta
            track.filter.carry(carried, velocity)
            track.history[-1] = carried
            track.carried = True

    def check_colours(self, where: str = "markers.json") -> None:
        """Refuses markers whose colour no frame showed (the module docstring).

        Raises:
            UnknownMarkerColour: Naming each such marker, its colour and what its cluster
                settled on in the first fit.
        """
        missing = np.flatnonzero(~self.colour_found)
        if not len(missing):
            return
        parts = []
        for m in missing:
            marker = self.markers.markers[m]
            settled = np.asarray(self.first_fit.marker_centre(m))
            text = (f"marker {marker.name!r} has rgb {list(marker.rgb)}, a colour no frame of "
                    f"{' or '.join(c.name for c in self.cameras)} shows (its colour cluster settled on "
                    f"{settled.round().astype(int).tolist()}")
            others = [o for o in self.markers.markers if o.name != marker.name
                      and np.linalg.norm(np.array(o.rgb) - settled) <= NEAR_NOMINAL]
            parts.append(text + (f", the colour of marker {others[0].name!r})" if others else ")"))
        raise UnknownMarkerColour(
            f"{where}: " + "; ".join(parts) + ". Give each marker the colour the glove's marker has "
            "(a marker the footage never shows cannot be tracked either)")


def _closest_point(c0: np.ndarray, d0: np.ndarray, c1: np.ndarray, d1: np.ndarray) -> np.ndarray | None:
    """Midpoint [m] of the closest approach of two rays c + s d (unit d), s > 0; None if the
    rays are parallel or meet behind a camera. A quick stand-in for triangulation while
    pairing blobs; the pairs kept are triangulated properly."""
    w = c0 - c1
    b = float(d0 @ d1)
    denom = 1.0 - b * b
    if denom < 1e-12:
        return None
    d, e = float(d0 @ w), float(d1 @ w)
    s0 = (b * e - d) / denom
    s1 = (e - b * d) / denom
    if s0 <= 0 or s1 <= 0:
        return None
    return 0.5 * ((c0 + s0 * d0) + (c1 + s1 * d1))


def track_demo(
    demo: DemoReader | str,
    config: TrackerConfig | None = None,
    cameras: tuple[str, str] | None = None,
    on_frame: Callable[[int, int], None] | None = None,
    on_report: Callable[[FrameReport, list[np.ndarray]], None] | None = None,
) -> Tracks:
    """Tracks the markers of one demo dir.

    Args:
        demo: A demo dir or its reader.
        config: Tracker settings.
        cameras: The stereo pair by name; the rig's first two cameras when None.
        on_frame: Called as ``on_frame(k, n_frames)`` after each frame.
        on_report: Called as ``on_report(report, frames)`` after each frame with the
            tracker's :class:`FrameReport` and the stereo frames (for overlays).

    Raises:
        DatasetError: Views with different frame counts, unreadable frames or video.
        UnknownMarkerColour: A marker whose colour no frame shows.
        CalibrationError: A bad ``rig.json``.
    """
    demo = demo if isinstance(demo, DemoReader) else DemoReader(demo)
    names = list(cameras) if cameras else demo.cameras[:2]
    if len(names) < 2:
        raise DatasetError(f"{demo.path}: tracking needs two cameras, the demo has {names}")
    rig_cams = [demo.rig.camera(n) for n in names]
    tracker = StereoTracker(rig_cams, demo.markers, demo.fps, config, record=on_report is not None)
    n = demo.n_frames
    positions, statuses, covariances = [], [], []
    for k, frames in enumerate(_stereo_frames(demo, names)):
        for cam, frame in zip(rig_cams, frames):
            if frame.shape[:2] != (cam.height, cam.width):
                raise DatasetError(
                    f"{demo.path}: frame {k} of {cam.name} is {frame.shape[1]}x{frame.shape[0]}, "
                    f"rig.json says {cam.width}x{cam.height}"
                )
        p, s, c = tracker.step(k, frames)
        positions.append(p)
        statuses.append(s)
        covariances.append(c)
        if on_report:
            on_report(tracker.report, frames)
        if on_frame:
            on_frame(k, n)
    if not positions:
        raise DatasetError(f"{demo.path}: the views hold no frames")
    tracker.check_colours(str(demo.path / "markers.json"))
    F = len(positions)
    return Tracks(
        time=np.arange(F) / demo.fps,
        marker_names=np.array(demo.markers.names),
        position=np.array(positions),
        status=np.array(statuses, dtype=np.uint8),
        covariance=np.array(covariances),
    )
