"""The marker set of a glove and its file, ``prvd-markers/1`` (``markers.json``).

Besides the markers, the file may describe the glove's *grip*: the two markers a
two-finger gripper's jaws stand for (thumb and index) and their ``standoff``, how much
farther apart the two marker centres are than the finger pads they sit on when the pads
face each other [m]. Learning turns marker distances into gaps between the gripper's pads
with it, so a program's OPEN and CLOSE apertures are pad gaps and nothing downstream knows
the glove:

```json
{"format": "prvd-markers/1",
 "markers": [{"name": "thumb", "rgb": [220, 30, 30], "radius": 0.010}, ...],
 "grip": {"markers": ["thumb", "index"], "standoff": 0.0402}}
```

Without ``grip`` the markers are taken to sit on the pads (standoff 0). The file follows the
published schema ``prvd/schemas/markers.schema.json``, checked with :mod:`prvd.schema` on every
load; unique names and a grip of two of the file's markers are checked here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DatasetError, UnknownNameError
from .schema import load_json, validate, write_json

MARKERS_FORMAT = "prvd-markers/1"


@dataclass(frozen=True)
class Marker:
    """One spherical marker.

    Attributes:
        name: Feature the marker sits on ("thumb", "wrist", ...).
        rgb: Nominal sRGB colour, each channel in [0, 255].
        radius: Sphere radius in [m].
    """

    name: str
    rgb: tuple[int, int, int]
    radius: float

    def to_json(self) -> dict:
        return {"name": self.name, "rgb": list(self.rgb), "radius": self.radius}


@dataclass(frozen=True)
class Grip:
    """The glove's pinch, as a two-finger gripper sees it.

    Attributes:
        markers: The two markers on the gripping fingers (thumb, index).
        standoff: Marker-centre distance minus the gap between the finger pads [m], with the
            pads facing each other.
    """

    markers: tuple[str, str] = ("thumb", "index")
    standoff: float = 0.0

    def pad_gap(self, marker_distance):
        """The gap between the pads [m] (never below 0) for marker distances [m]."""
        return np.maximum(np.asarray(marker_distance, dtype=float) - self.standoff, 0.0)

    def to_json(self) -> dict:
        return {"markers": list(self.markers), "standoff": self.standoff}


@dataclass(frozen=True)
class MarkerSet:
    """The markers of a glove, in label order: label i (1-based) in a mask is ``markers[i-1]``.

    Attributes:
        markers: The markers.
        grip: The glove's grip (see the module docstring); None if the file gives none.
    """

    markers: tuple[Marker, ...]
    grip: Grip | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "markers", tuple(self.markers))
        names = self.names
        if not names:
            raise DatasetError("a marker set needs at least one marker")
        if len(set(names)) != len(names):
            raise DatasetError(f"markers: names must be unique, got {names}")
        if self.grip is not None:
            unknown = [m for m in self.grip.markers if m not in names]
            if len(self.grip.markers) != 2 or len(set(self.grip.markers)) != 2 or unknown:
                raise DatasetError(f"grip.markers: must be two distinct markers of {names}, "
                                   f"got {list(self.grip.markers)}")
            if not (math.isfinite(self.grip.standoff) and self.grip.standoff >= 0):
                raise DatasetError(f"grip.standoff: must be a finite distance >= 0 in [m], "
                                   f"got {self.grip.standoff}")

    @property
    def names(self) -> list[str]:
        return [m.name for m in self.markers]

    def index(self, name: str) -> int:
        """0-based index of the marker called ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError("marker", name, self.names) from None

    def __len__(self) -> int:
        return len(self.markers)

    def __iter__(self):
        return iter(self.markers)

    def to_json(self) -> dict:
        doc = {"format": MARKERS_FORMAT, "markers": [m.to_json() for m in self.markers]}
        if self.grip is not None:
            doc["grip"] = self.grip.to_json()
        return doc

    @classmethod
    def from_json(cls, doc: dict, where: str = "markers.json") -> MarkerSet:
        validate(doc, "markers", where, DatasetError)
        out = []
        for i, entry in enumerate(doc.get("markers", [])):
            try:
                rgb = tuple(int(c) for c in entry["rgb"])
                if len(rgb) != 3 or not all(0 <= c <= 255 for c in rgb):
                    raise ValueError(f"rgb must be three integers in [0, 255], got {entry['rgb']}")
                radius = float(entry["radius"])
                if not radius > 0:
                    raise ValueError(f"radius must be positive, got {radius}")
                out.append(Marker(str(entry["name"]), rgb, radius))
            except (KeyError, TypeError, ValueError) as exc:
                raise DatasetError(f"{where}: marker {i}: {exc}") from exc
        grip = None
        if "grip" in doc:
            entry = doc["grip"]
            try:
                if not isinstance(entry, dict):
                    raise TypeError(f"must be an object with markers and standoff, got {entry!r}")
                pair = entry.get("markers", ["thumb", "index"])
                if not isinstance(pair, list) or not all(isinstance(n, str) for n in pair):
                    raise TypeError(f"markers must be a list of two marker names, got {pair!r}")
                standoff = entry.get("standoff", 0.0)
                if isinstance(standoff, bool) or not isinstance(standoff, (int, float)):
                    raise TypeError(f"standoff must be a number in [m], got {standoff!r}")
                grip = Grip(tuple(pair), float(standoff))
            except TypeError as exc:
                raise DatasetError(f"{where}: grip: {exc}") from exc
        try:
            return cls(tuple(out), grip)
        except DatasetError as exc:
            raise DatasetError(f"{where}: {exc}") from exc


def save_markers(markers: MarkerSet, path: str | Path) -> None:
    """Writes ``markers`` as a ``prvd-markers/1`` JSON file (checked against its schema)."""
    write_json(path, markers.to_json(), "markers")


def load_markers(path: str | Path) -> MarkerSet:
    """Reads a ``prvd-markers/1`` file.

    Raises:
        DatasetError: The file is missing, not JSON, or not a valid marker set.
    """
    path = Path(path)
    if path.is_dir():
        raise DatasetError(f"{path}: is a folder; a prvd-markers/1 markers.json file is required here")
    if not path.is_file():
        raise DatasetError(f"{path}: no such marker file (a prvd-markers/1 markers.json is required)")
    doc = load_json(path, "markers", DatasetError)
    return MarkerSet.from_json(doc, where=str(path))
