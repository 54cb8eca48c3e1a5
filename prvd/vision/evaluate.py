"""Scoring tracks against ground truth: 3-D error, the oracle floor of the truth masks, and the
truth report (coverage, false two-view measurements) of the tracking benchmark."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..demo import DemoReader
from ..tracks import MEASURED_BOTH, MEASURED_ONE, Tracks
from .triangulation import triangulate


@dataclass(frozen=True)
class TrackError:
    """3-D error of estimates against truth.

    Attributes:
        rms_mm: RMS error in [mm] over the scored samples.
        max_mm: Largest error in [mm].
        n: Number of scored (frame, marker) samples.
        per_marker_rms_mm: RMS error per marker in [mm] (NaN where none scored).
    """

    rms_mm: float
    max_mm: float
    n: int
    per_marker_rms_mm: np.ndarray


def _score(estimate: np.ndarray, truth: np.ndarray, ok: np.ndarray) -> TrackError:
    err = np.linalg.norm(estimate - truth, axis=-1)
    err = np.where(ok, err, np.nan)
    scored = err[ok]
    per_marker = np.array([
        np.sqrt(np.nanmean(err[:, m] ** 2)) if ok[:, m].any() else np.nan for m in range(err.shape[1])
    ])
    if scored.size == 0:
        return TrackError(np.nan, np.nan, 0, per_marker)
    return TrackError(1e3 * float(np.sqrt(np.mean(scored**2))), 1e3 * float(scored.max()),
                      int(scored.size), 1e3 * per_marker)


def track_error(tracks: Tracks, truth: dict, measured_only: bool = True) -> TrackError:
    """Error of the tracks against ``truth.npz`` markers.

    Args:
        tracks: Tracks of the demo.
        truth: The demo's truth arrays.
        measured_only: Score only frames where a marker was measured (status 0 or 1); else
            every frame with an estimate (predictions through occlusions included).
    """
    ok = tracks.status <= MEASURED_ONE if measured_only else np.isfinite(tracks.position[..., 0])
    return _score(tracks.position, truth["markers"][: len(tracks.time)], ok)


def oracle_floor(demo: DemoReader) -> TrackError:
    """Error of triangulating the centroids of the truth masks: the best any detector could
    do with those pixels. Scored where a marker is visible in both views of the stereo pair."""
    truth = demo.truth()
    cams = [demo.rig.camera(n) for n in demo.cameras[:2]]
    F, M = truth["markers"].shape[:2]
    estimate = np.full((F, M, 3), np.nan)
    for k in range(F):
        masks = [demo.mask(c.name, k) for c in cams]
        for m in range(M):
            pix = []
            for mask in masks:
                ys, xs = np.nonzero(mask == m + 1)
                if len(xs) == 0:
                    break
                pix.append((xs.mean(), ys.mean()))
            if len(pix) == 2:
                estimate[k, m] = triangulate(cams, np.array(pix))
    ok = np.isfinite(estimate[..., 0])
    return _score(estimate, truth["markers"], ok)


# A marker counts as in view for coverage when both views show at least this fraction of its
# image (the definition: a half-hidden marker can be measured, a mostly hidden one
# need not be).
COVERAGE_FRACTION = 0.5


@dataclass(frozen=True)
class TruthReport:
    """How tracks compare with a synthetic demo's truth.

    Attributes:
        error: 3-D error over the measured samples (status 0 or 1).
        oracle: The oracle floor (:func:`oracle_floor`).
        coverage: Fraction of the samples where both views show at least half of the
            marker (``truth.npz``'s ``visible_fraction``) that were measured in both views.
        in_view: Number of such samples.
        false_two_view: Samples reported measured in both views (status 0) where the truth
            says a view does not show the marker at all (``visible`` false).
        per_marker: Per marker name: (coverage, false two-view, RMS [mm], max [mm]).
    """

    error: TrackError
    oracle: TrackError
    coverage: float
    in_view: int
    false_two_view: int
    per_marker: dict[str, tuple[float, int, float, float]]

    @property
    def oracle_ratio(self) -> float:
        """3-D RMS error over the oracle floor's."""
        return self.error.rms_mm / self.oracle.rms_mm if self.oracle.rms_mm > 0 else float("nan")

    def to_json(self) -> dict:
        return {
            "rms_mm": self.error.rms_mm, "max_mm": self.error.max_mm, "measured_samples": self.error.n,
            "oracle_rms_mm": self.oracle.rms_mm, "oracle_ratio": self.oracle_ratio,
            "coverage": self.coverage, "in_view_samples": self.in_view,
            "false_two_view": self.false_two_view,
            "per_marker": {name: {"coverage": c, "false_two_view": f, "rms_mm": r, "max_mm": x}
                           for name, (c, f, r, x) in self.per_marker.items()},
        }

    def format(self) -> str:
        """The report as a table a person reads."""
        lines = [f"  {'marker':8s} {'coverage':>8s} {'false 2-view':>12s} {'RMS mm':>7s} {'max mm':>7s}"]
        for name, (c, f, r, x) in self.per_marker.items():
            lines.append(f"  {name:8s} {c:8.3f} {f:12d} {r:7.2f} {x:7.2f}")
        lines.append(f"  {'all':8s} {self.coverage:8.3f} {self.false_two_view:12d} {self.error.rms_mm:7.2f} "
                     f"{self.error.max_mm:7.2f}   (oracle floor RMS {self.oracle.rms_mm:.2f} mm, "
                     f"ratio {self.oracle_ratio:.2f})")
        return "\n".join(lines)


def truth_report(tracks: Tracks, demo: DemoReader, cameras: tuple[int, int] = (0, 1)) -> TruthReport:
    """Scores tracks of a synthetic demo against its truth (see :class:`TruthReport`).

    Args:
        tracks: Tracks of the demo.
        demo: The demo (with ``truth.npz`` and masks).
        cameras: Indices into the demo's cameras of the stereo pair the tracks came from.
    """
    truth = demo.truth()
    F = len(tracks.time)
    pair = list(cameras)
    visible = truth["visible"][:F][:, pair]  # (F, 2, M)
    fraction = truth.get("visible_fraction", visible.astype(float))[:F][:, pair]
    in_view = (fraction >= COVERAGE_FRACTION).all(axis=1)  # (F, M)
    both = tracks.status == MEASURED_BOTH
    false = both & ~visible.all(axis=1)
    err = track_error(tracks, truth)
    per_marker = {}
    measured = tracks.status <= MEASURED_ONE
    dist = 1e3 * np.linalg.norm(tracks.position - truth["markers"][:F], axis=-1)
    for m, name in enumerate(tracks.marker_names):
        d = dist[measured[:, m], m]
        per_marker[str(name)] = (
            float(both[in_view[:, m], m].mean()) if in_view[:, m].any() else float("nan"),
            int(false[:, m].sum()),
            float(np.sqrt(np.mean(d**2))) if d.size else float("nan"),
            float(d.max()) if d.size else float("nan"),
        )
    coverage = float(both[in_view].mean()) if in_view.any() else float("nan")
    return TruthReport(err, oracle_floor(demo), coverage, int(in_view.sum()), int(false.sum()), per_marker)
