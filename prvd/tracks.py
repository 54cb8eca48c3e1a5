"""Marker tracks, the ``tracks.npz`` / ``tracks.csv`` contract between vision and learning.

:meth:`Tracks.load` checks a file against :data:`TRACKS_ARRAYS` (shapes with F frames and M
markers, kinds), status codes 0-3, finite and increasing times, and positions that are finite
wherever a marker has an estimate (status below 3) and within
:data:`prvd.schema.MAX_COORDINATE` of the origin.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DatasetError
from .schema import MAX_COORDINATE, bad_position, check_arrays, check_times, read_npz

# Status codes of a marker at a frame.
MEASURED_BOTH = 0  # measured in both views
MEASURED_ONE = 1  # measured in one view
PREDICTED = 2  # not seen: predicted through an occlusion
LOST = 3  # no estimate
STATUS_NAMES = ("both", "one", "predicted", "lost")
# The arrays of tracks.npz (DESIGN.md): shape with F frames and M markers, and kind.
TRACKS_ARRAYS = {
    "time": (("F",), "number"),
    "marker_names": (("M",), "string"),
    "position": (("F", "M", 3), "number"),
    "status": (("F", "M"), "integer"),
    "covariance": (("F", "M", 3, 3), "number"),
}


@dataclass
class Tracks:
    """3-D trajectories of the markers of one demonstration.

    Attributes:
        time: (F,) frame times in [s].
        marker_names: (M,) marker names.
        position: (F, M, 3) world positions in [m]; NaN where lost.
        status: (F, M) uint8 status codes (0 both views, 1 one view, 2 predicted, 3 lost).
        covariance: (F, M, 3, 3) position covariance in [m²]; NaN where lost.
    """

    time: np.ndarray
    marker_names: np.ndarray
    position: np.ndarray
    status: np.ndarray
    covariance: np.ndarray

    def save(self, path: str | Path, csv: bool = True) -> None:
        """Writes ``path`` (npz) and, with ``csv``, the CSV next to it; each atomically."""
        path = Path(path)
        _atomic(path, lambda f: np.savez_compressed(f, time=self.time, marker_names=self.marker_names,
                                                     position=self.position, status=self.status,
                                                     covariance=self.covariance))
        if csv:
            _atomic(path.with_suffix(".csv"), lambda f: f.write(self.to_csv().encode()))

    def to_csv(self) -> str:
        lines = ["frame,time,marker,x,y,z,status"]
        for k, t in enumerate(self.time):
            for m, name in enumerate(self.marker_names):
                x, y, z = self.position[k, m]
                lines.append(f"{k},{t:.6f},{name},{x:.6f},{y:.6f},{z:.6f},{int(self.status[k, m])}")
        return "\n".join(lines) + "\n"

    @classmethod
    def load(cls, path: str | Path) -> Tracks:
        """Reads a ``tracks.npz`` file.

        Raises:
            DatasetError: The file is missing, corrupt or truncated, lacks an array, or breaks
                the contract (shapes, status codes 0-3, finite times, positions finite where
                estimated and within :data:`MAX_COORDINATE`); the message names the array.
        """
        path = Path(path)
        if not path.is_file():
            raise DatasetError(f"{path}: no such tracks file")
        arrays = read_npz(path, DatasetError)
        if not set(TRACKS_ARRAYS) & set(arrays):
            raise DatasetError(f"{path}: not a tracks file (none of the arrays {', '.join(TRACKS_ARRAYS)})")
        check_arrays(arrays, TRACKS_ARRAYS, str(path), DatasetError)
        status, position = arrays["status"], arrays["position"]
        bad = (status < MEASURED_BOTH) | (status > LOST)
        if np.any(bad):
            k, m = np.argwhere(bad)[0]
            raise DatasetError(f"{path}: status[{k}, {m}]: {status[k, m]} is not a status code; expected "
                               f"0 (both views), 1 (one view), 2 (predicted) or 3 (lost)")
        check_times(arrays["time"], str(path), DatasetError)
        bad = bad_position(position, status < LOST)
        if bad is not None:
            k, m = bad
            raise DatasetError(f"{path}: position[{k}, {m}]: {position[k, m].tolist()} with status "
                               f"{status[k, m]}; expected finite coordinates within {MAX_COORDINATE:g} m "
                               "where a marker has an estimate (NaN only with status 3, lost)")
        return cls(time=arrays["time"], marker_names=arrays["marker_names"], position=position,
                   status=status.astype(np.uint8), covariance=arrays["covariance"])

    def check_demo(self, marker_names, n_frames: int, where: str, fps: float | None = None) -> None:
        """Checks that these tracks are of a demo whose ``markers.json`` names ``marker_names``
        and whose ``meta.json`` counts ``n_frames`` frames at ``fps``.

        Args:
            marker_names: The demo's marker names, in markers.json's order.
            n_frames: The demo's frame count.
            where: The tracks file, for the message.
            fps: The demo's frame rate in [Hz]; frame k's time must then be ``time[0] + k / fps``
                within half a frame (times in ms, or of another rate, are refused).

        Raises:
            DatasetError: The marker names, the frame count or the frame times differ; the
                message gives both.
        """
        ours, theirs = [str(n) for n in self.marker_names], [str(n) for n in marker_names]
        if ours != theirs:
            raise DatasetError(f"{where}: marker_names: {', '.join(ours)}; expected the demo's markers.json "
                               f"names in its order, {', '.join(theirs)} (tracks of another demo or glove?)")
        if len(self.time) != n_frames:
            raise DatasetError(f"{where}: time: holds {len(self.time)} frames; expected the demo's "
                               f"{n_frames} (meta.json's frames): tracks of another demo, or cut short?")
        if fps is not None and n_frames:
            expected = self.time[0] + np.arange(n_frames) / fps
            off = np.abs(self.time - expected) > 0.5 / fps
            if np.any(off):
                k = int(np.argmax(off))
                raise DatasetError(f"{where}: time[{k}]: {self.time[k]:g} s; expected {expected[k]:g} s, "
                                   f"frame {k} at the demo's {fps:g} Hz (meta.json's fps) within half a "
                                   "frame (times in [s])")


def _atomic(path: Path, write) -> None:
    """Writes ``path`` through a hidden temporary file beside it and a rename. ``open`` creates
    it with the usual permissions (0666 less the umask; ``mkstemp`` would make it 0600)."""
    tmp = path.with_name(f".{path.name}.partial")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
