"""Demo dirs in the ``prvd-demo/1`` format: metadata, streamed frames, masks and truth.

A demo dir holds ``meta.json``, ``rig.json``, ``markers.json`` and one view per camera,
either a folder of PNG frames (``left/000000.png``, ...) or a video (``left.mp4``).
Synthetic demos add ``truth.npz`` and label masks (``masks/left/000000.png``). Readers
stream frames one at a time, so a demo of any length fits in memory.

``meta.json`` follows the published schema ``prvd/schemas/meta.schema.json``, checked with
:mod:`prvd.schema` when a demo dir is opened. Opening also checks that the cameras it names are
the rig's. A view must hold ``frames`` frames: a PNG folder's are counted before its first frame
streams, a video's as they stream (a count other than ``frames`` is an error where it shows).
``truth.npz`` is checked against :data:`TRUTH_ARRAYS` when it is read.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

try:  # Intel ISA-L's inflate, bit-exact with zlib's and 2-3x faster: PNG decoding is mostly inflate
    from isal import isal_zlib as _inflate
except ImportError:  # pragma: no cover - without it OpenCV decodes every PNG
    _inflate = None

from .errors import DatasetError, UnknownNameError
from .markers import MarkerSet, load_markers
from .rig import StereoRig, load_rig
from .schema import MAX_COORDINATE, bad_position, check_arrays, check_times, load_json, read_npz
from .schema import write_json as _write_json

DEMO_FORMAT = "prvd-demo/1"
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov")
# Largest |norm - 1| of a truth quaternion: MuJoCo normalises its quaternions to ~1e-10, and
# 1e-3 leaves room for a float32 copy.
QUATERNION_TOLERANCE = 1e-3
# The arrays of truth.npz (DESIGN.md): shape with F frames, C cameras, M markers, K objects,
# P phases; and kind.
TRUTH_ARRAYS = {
    "time": (("F",), "number"),
    "marker_names": (("M",), "string"),
    "markers": (("F", "M", 3), "number"),
    "pixels": (("F", "C", "M", 2), "number"),
    "visible": (("F", "C", "M"), "bool"),
    "phase": (("F",), "integer"),
    "phase_names": (("P",), "string"),
    "aperture": (("F",), "number"),
    "wrist": (("F", 7), "number"),
    "objects": (("F", "K", 7), "number"),
    "object_names": (("K",), "string"),
}


def frame_name(index: int) -> str:
    return f"{index:06d}.png"


def write_json(path: Path, doc: dict) -> None:
    """Writes a JSON file of a demo dir; a ``meta.json`` is checked against its schema first.

    Raises:
        ContractError: ``doc`` holds NaN or Infinity, or a ``meta.json`` breaks its schema.
    """
    _write_json(path, doc, "meta" if Path(path).name == "meta.json" else None)


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _decode_rgb8(data: bytes) -> np.ndarray | None:
    """An 8-bit RGB, non-interlaced PNG whose rows are filtered with None or Sub (what prvd's
    generator writes), decoded with ISA-L's inflate and the Sub filter undone by a running sum
    a row; None for any other PNG, which OpenCV decodes. Cost for a 640x480 frame: ~2.8 ms
    for a noisy one (0.9 MB inflated), against ~6.6 ms through OpenCV's libpng and zlib."""
    if _inflate is None or not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
        return None
    width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", data[16:29])
    if depth != 8 or colour != 2 or interlace != 0:
        return None
    chunks, pos = [], 8
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        if kind == b"IDAT":
            chunks.append(data[pos + 8 : pos + 8 + length])
        elif kind == b"IEND":
            break
        pos += 12 + length
    try:
        raw = _inflate.decompress(b"".join(chunks))
    except _inflate.error:
        return None
    stride = 3 * width + 1
    if len(raw) != stride * height:
        return None
    rows = np.frombuffer(raw, np.uint8).reshape(height, stride)
    filters = rows[:, 0]
    if filters.max() > 1:
        return None  # Up, Average or Paeth rows: OpenCV's decoder
    pixels = rows[:, 1:].reshape(height, width, 3)
    if not filters.any():
        return pixels.copy()
    # Sub: each byte adds the byte one pixel to its left, modulo 256 (PNG spec, sec. 9.2).
    out = np.cumsum(pixels, axis=1, dtype=np.uint8)
    plain = filters == 0
    if plain.any():
        out[plain] = pixels[plain]
    return out


def read_png_rgb(path: Path) -> np.ndarray:
    """The RGB image (H, W, 3) uint8 of a PNG file, bit-exact with OpenCV's decoding.

    Raises:
        DatasetError: The file is missing or no image OpenCV can read.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: unreadable image ({exc.strerror})") from exc
    rgb = _decode_rgb8(data)
    if rgb is not None:
        return rgb
    if data.startswith(_PNG_SIGNATURE) and data[12:16] == b"IHDR" and len(data) > 25 and data[25] in (0, 4):
        # PNG colour types 0 and 4 are grey (with alpha): OpenCV would copy the grey into all
        # three channels, and the markers' colours would silently vanish from this frame.
        raise DatasetError(f"{path}: a greyscale PNG; the views are colour (RGB) images, as the "
                           "other frames are")
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"{path}: unreadable image")
    return bgr[:, :, ::-1]


class DemoReader:
    """Reads one demo dir.

    Args:
        path: The demo dir.

    Raises:
        DatasetError: ``meta.json``, ``markers.json`` or a view is missing or malformed.
        CalibrationError: ``rig.json`` is missing or malformed.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise DatasetError(f"{self.path}: no such demo dir")
        meta_path = self.path / "meta.json"
        if not meta_path.is_file():
            raise DatasetError(f"{self.path}: not a demo dir (no meta.json)")
        self.meta = load_json(meta_path, "meta", DatasetError)
        self.rig: StereoRig = load_rig(self.path / "rig.json")
        self.markers: MarkerSet = load_markers(self.path / "markers.json")
        self.cameras: list[str] = list(self.meta.get("cameras", self.rig.names))
        for i, name in enumerate(self.cameras):
            if name not in self.rig.names:
                raise DatasetError(f"{meta_path}: cameras[{i}]: {name!r} is not a camera of rig.json; "
                                   f"expected one of {', '.join(self.rig.names)}")

    @property
    def fps(self) -> float:
        return float(self.meta["fps"])

    @property
    def n_frames(self) -> int:
        return int(self.meta["frames"])

    def view_source(self, camera: str) -> Path:
        """The PNG folder or the video file of ``camera``."""
        if camera not in self.cameras:
            raise UnknownNameError("camera", camera, self.cameras)
        folder = self.path / camera
        if folder.is_dir():
            return folder
        for suffix in VIDEO_SUFFIXES:
            video = self.path / f"{camera}{suffix}"
            if video.is_file():
                return video
        raise DatasetError(f"{self.path}: no view for camera {camera!r} (no {camera}/ or {camera}.mp4)")

    def frames(self, camera: str) -> Iterator[np.ndarray]:
        """Streams the RGB frames (H, W, 3) uint8 of ``camera``."""
        source = self.view_source(camera)
        if source.is_dir():
            files = sorted(source.glob("*.png"))
            if len(files) != self.n_frames:
                self._frame_count_error(camera, len(files))
            for f in files:
                yield read_png_rgb(f)
            return
        cap = cv2.VideoCapture(str(source))
        if not cap.isOpened():
            raise DatasetError(f"{source}: unreadable video")
        count = 0
        try:
            while True:
                ok, bgr = cap.read()
                if not ok:
                    break
                count += 1
                if count > self.n_frames:
                    break
                yield bgr[:, :, ::-1]
        finally:
            cap.release()
        if count != self.n_frames:
            held = f"more than {self.n_frames}" if count > self.n_frames else str(count)
            raise DatasetError(f"{self.path / 'meta.json'}: frames: {self.n_frames}, but the video "
                               f"{source} holds {held} frames; expected the frame count of the views")

    def _frame_count_error(self, camera: str, count: int) -> None:
        """Raises the error of a PNG view of ``count`` frames where meta.json says otherwise."""
        counts = {c: sum(1 for _ in (self.path / c).glob("*.png")) for c in self.cameras
                  if (self.path / c).is_dir()}
        if len(set(counts.values())) > 1:
            listed = ", ".join(f"{c} {n}" for c, n in counts.items())
            raise DatasetError(f"{self.path}: views have different frame counts ({listed} PNG frames); "
                               f"expected {self.n_frames} each, as meta.json's frames says")
        raise DatasetError(f"{self.path / 'meta.json'}: frames: {self.n_frames}, but the view {camera}/ "
                           f"holds {count} PNG frames; expected the views' frame count")

    def mask(self, camera: str, index: int) -> np.ndarray:
        """Label mask (H, W) uint8 of frame ``index``: 0 background, i the i-th marker."""
        f = self.path / "masks" / camera / frame_name(index)
        mask = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if mask is None:
            raise DatasetError(f"{f}: no mask (masks exist for synthetic demos only)")
        return mask

    @property
    def has_truth(self) -> bool:
        return (self.path / "truth.npz").is_file()

    def truth(self) -> dict[str, np.ndarray]:
        """The arrays of ``truth.npz``, checked against :data:`TRUTH_ARRAYS`, ``meta.json``'s
        frame count and cameras, and ``markers.json``'s markers.

        Raises:
            DatasetError: There is no truth.npz, or it is corrupt, truncated, lacks an array,
                or has an array of the wrong shape or kind, times that are not finite and
                increasing, positions that are not finite or beyond 1000 m, quaternions that are
                not unit, or a phase that is not an index of ``phase_names``.
        """
        f = self.path / "truth.npz"
        if not f.is_file():
            raise DatasetError(f"{self.path}: no truth.npz (only synthetic demos have one)")
        arrays = read_npz(f, DatasetError)
        check_arrays(arrays, TRUTH_ARRAYS, str(f), DatasetError,
                     sizes={"F": self.n_frames, "M": len(self.markers), "C": len(self.cameras)})
        names = [str(n) for n in arrays["marker_names"]]
        if names != self.markers.names:
            raise DatasetError(f"{f}: marker_names: {names}; expected the markers of markers.json in its "
                               f"order, {self.markers.names}")
        check_times(arrays["time"], str(f), DatasetError)
        for key, values in (("markers", arrays["markers"]), ("wrist", arrays["wrist"][..., :3]),
                            ("objects", arrays["objects"][..., :3])):
            bad = bad_position(values)
            if bad is not None:
                at = ", ".join(map(str, bad))
                raise DatasetError(f"{f}: {key}[{at}]: {values[bad].tolist()}; expected finite coordinates "
                                   f"in [m] within {MAX_COORDINATE:g} m")
        for key in ("wrist", "objects"):  # (w, x, y, z) of norm 1, as MuJoCo keeps them
            norm = np.linalg.norm(arrays[key][..., 3:], axis=-1)
            wrong = ~(np.abs(norm - 1.0) <= QUATERNION_TOLERANCE)
            if np.any(wrong):
                bad = tuple(int(i) for i in np.argwhere(wrong)[0])
                at = ", ".join(map(str, bad))
                raise DatasetError(f"{f}: {key}[{at}]: quaternion {arrays[key][bad][3:].tolist()} has norm "
                                   f"{norm[bad]:.3g}; expected a unit quaternion (w, x, y, z)")
        if not np.all(np.isfinite(arrays["aperture"])):
            raise DatasetError(f"{f}: aperture: holds NaN or Infinity; expected finite gaps in [m]")
        phase, names = arrays["phase"], arrays["phase_names"]
        if np.any((phase < 0) | (phase >= len(names))):
            k = int(np.argmax((phase < 0) | (phase >= len(names))))
            raise DatasetError(f"{f}: phase[{k}]: {phase[k]} is not an index of phase_names; expected 0 to "
                               f"{len(names) - 1}")
        return arrays


def demo_dirs(set_dir: str | Path) -> list[Path]:
    """The demo dirs of a demo set, sorted by name."""
    set_dir = Path(set_dir)
    if (set_dir / "meta.json").is_file():
        return [set_dir]
    dirs = sorted(p for p in set_dir.iterdir() if (p / "meta.json").is_file()) if set_dir.is_dir() else []
    if not dirs:
        raise DatasetError(f"{set_dir}: no demo dirs (folders with a meta.json) found")
    return dirs
