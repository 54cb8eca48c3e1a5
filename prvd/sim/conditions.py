"""Imaging conditions of generated demonstrations: the knobs, their presets and their draws.

A :class:`Conditions` has four sections, each a frozen dataclass of knobs:

- ``lighting`` (:class:`LightingConditions`): the workcell's directional lights and headlight
  (number, directions, intensity, colour temperature, ambient), slow drift and mains
  flicker during a demo, and shadows cast by the hand;
- ``markers`` (:class:`MarkerConditions`): the marker materials (emission, specular,
  shininess), from flat self-lit discs to shaded spheres with highlights;
- ``camera`` (:class:`CameraConditions`): the camera model of :mod:`prvd.sim.sensor`
  (exposure, gain, shot and read noise, white balance, vignetting, motion blur, lens
  distortion, compression);
- ``scene`` (:class:`prvd.sim.dressing.SceneConditions`): dressing of the scene (textures,
  clutter, distractors, an occluder), see :mod:`prvd.sim.dressing`.

Every knob has a unit, a range and a default (``clean``); each field's ``metadata["knob"]``
says what it does, and the README's "Imaging conditions" section tabulates them with the
presets' values:

=================================  ====  =============  =======
knob                               unit  range          default
=================================  ====  =============  =======
``lighting.count``                 1     [1, 4]         2
``lighting.azimuth_deg``           deg   [-180, 180]    0
``lighting.jitter_deg``            deg   [0, 60]        0
``lighting.intensity``             1     [0, 4]         1
``lighting.specular``              1     [0, 1]         0.1
``lighting.colour_temperature_K``  K     [1667, 25000]  6500
``lighting.ambient``               1     [0, 1]         0.35
``lighting.headlight``             1     [0, 1]         0.35
``lighting.drift``                 1     [0, 0.5]       0
``lighting.drift_period_s``        s     [1, 600]       30
``lighting.flicker``               1     [0, 0.5]       0
``lighting.flicker_hz``            Hz    [1, 240]       100
``lighting.shadow_map_px``         px    [0, 8192]      0
``markers.emission``               1     [0, 1]         0.35
``markers.specular``               1     [0, 1]         0.2
``markers.shininess``              1     [0, 1]         0.5
``camera.exposure_ev``             EV    [-4, 4]        0
``camera.gain``                    1     [1, 64]        1
``camera.full_well_e``             e-    [0, 500000]    0
``camera.read_noise_e``            e-    [0, 100]       0
``camera.wb_red``                  1     [0.25, 4]      1
``camera.wb_blue``                 1     [0.25, 4]      1
``camera.vignetting``              1     [0, 0.9]       0
``camera.shutter_deg``             deg   [0, 360]       0
``camera.blur_samples``            1     [2, 32]        5
``camera.k1``                      1     [-1, 1]        0
``camera.k2``                      1     [-1, 1]        0
``camera.p1``                      1     [-0.1, 0.1]    0
``camera.p2``                      1     [-0.1, 0.1]    0
``camera.k3``                      1     [-1, 1]        0
``camera.jpeg_quality``            %     [0, 100]       0
``camera.mp4_quality``             %     [0, 100]       0
=================================  ====  =============  =======

A knob's value is a number or a ``[lo, hi]`` range; a range is drawn uniformly per demo
(integers inclusive) from a stream of the demo's seed keyed by the knob's name, so a knob's
draw does not change when other knobs are added or changed, and the draws never touch the
stream that scripts the demonstration.
``Conditions.draw(seed)`` returns the conditions with every range replaced by its draw; the
generator records them in ``meta.json`` under ``conditions``.

The defaults are the ``clean`` preset: the workcell's own lights (``scenes/workcell``), the
glove's own marker materials (``scenes/hand``) and an ideal camera, which is exactly what
prvd rendered before conditions existed (a test holds the frames to their hashes). ``lab``
is a realistic, well-lit lab and ``hard`` turns everything up.

Lighting follows the workcell: light 0 (``key``) is the key light, the others are fills.
Added lights (``count`` > the workcell's two) are fills at drawn directions. Colour
temperature is converted to RGB through the CIE 1931 chromaticity of the Planckian locus
(the cubic-spline approximation of Kim et al., "Design of advanced color temperature control
system for HDTV applications", J. Korean Phys. Soc. 41(6), 2002, valid from 1667 K to
25000 K), the XYZ to linear-sRGB matrix of IEC 61966-2-1, and a camera white-balanced for
6500 K (RGB relative to that of 6500 K, green kept at 1). MuJoCo shades display values, so
the light's colour is that linear ratio to the power 1/2.2.

Cost: parsing and drawing take microseconds; :class:`LightingRig` writes a handful of model
entries per frame.
"""

from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np

from ..errors import PrvdError
from ..schema import read_json
from .dressing import SCENE_PRESETS, SceneConditions

CONDITIONS_FORMAT = "prvd-conditions/1"
# Tags of the random streams drawn from a demo's seed (the script uses the seed itself).
_KNOB_STREAM = 0x6B6E6F62  # "knob": one stream per knob, keyed by its name's CRC-32
_DERIVED_STREAM = 0x64726177  # "draw": light directions and phases
_SCENE_STREAM = 0x7363656E  # "scen": the scene dressing's draws


class ConditionsError(PrvdError):
    """Imaging conditions that cannot be used: an unknown preset, section or knob, a value out
    of its range, or a conditions file that is not valid JSON."""


KnobValue = float | int | tuple[float, float]


@dataclass(frozen=True)
class Knob:
    """Description of one knob: its unit, its range and what it does.

    Attributes:
        unit: Unit of the value, as the README writes it ("1" for a plain number).
        lo: Smallest valid value.
        hi: Largest valid value.
        doc: What the knob does, in one sentence.
        integer: Whether the value is a whole number.
    """

    unit: str
    lo: float
    hi: float
    doc: str
    integer: bool = False

    def range_text(self) -> str:
        lo, hi = (int(self.lo), int(self.hi)) if self.integer else (self.lo, self.hi)
        kind = "an integer" if self.integer else "a number"
        return f"{kind} or a [lo, hi] range within [{lo:g}, {hi:g}] {self.unit}".rstrip()


def knob(default: float, unit: str, lo: float, hi: float, doc: str, integer: bool = False) -> Any:
    """A dataclass field that is a knob (see :class:`Knob`)."""
    return field(default=default, metadata={"knob": Knob(unit, lo, hi, doc, integer)})


def _stream(seed: int, tag: int, name: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), tag, zlib.crc32(name.encode())])


def scene_stream(seed: int) -> np.random.Generator:
    """The generator the scene dressing of the demo with ``seed`` draws from."""
    return np.random.default_rng([int(seed), _SCENE_STREAM])


class _Section:
    """Parsing, checking and drawing shared by the sections (frozen dataclasses of knobs)."""

    section: ClassVar[str]

    @classmethod
    def knobs(cls) -> dict[str, tuple[Knob, float]]:
        """Each knob's description and default, in the order of the fields."""
        return {f.name: (f.metadata["knob"], f.default) for f in fields(cls) if "knob" in f.metadata}

    def __post_init__(self) -> None:
        for name, (spec, _) in self.knobs().items():
            object.__setattr__(self, name, _checked(self.section, name, spec, getattr(self, name), ""))

    @classmethod
    def from_json(cls, doc: Any, where: str, base: _Section | None = None):
        """The section described by ``doc`` (a JSON object of knobs) on top of ``base``.

        Raises:
            ConditionsError: ``doc`` is not an object, names an unknown knob or gives a value
                that is not a number or range within the knob's range.
        """
        if not isinstance(doc, dict):
            raise ConditionsError(f"{where}: section {cls.section!r} must be a JSON object of knobs, "
                                  f"got {type(doc).__name__}")
        known = cls.knobs()
        unknown = sorted(set(doc) - set(known))
        if unknown:
            raise ConditionsError(f"{where}: unknown knob {cls.section}.{unknown[0]}; valid knobs of "
                                  f"{cls.section!r}: {', '.join(known)}")
        values = {name: _checked(cls.section, name, known[name][0], value, where)
                  for name, value in doc.items()}
        try:
            return replace(base if base is not None else cls(), **values)
        except ConditionsError as exc:
            raise ConditionsError(f"{where}: {exc}") from None

    def to_json(self) -> dict:
        return {name: list(v) if isinstance(v, tuple) else v
                for name in self.knobs() for v in [getattr(self, name)]}

    def draw(self, seed: int):
        """The section with every range drawn from the demo's ``seed``."""
        drawn = {}
        for name, (spec, _) in self.knobs().items():
            value = getattr(self, name)
            if isinstance(value, tuple):
                rng = _stream(seed, _KNOB_STREAM, f"{self.section}.{name}")
                lo, hi = value
                drawn[name] = int(rng.integers(lo, hi + 1)) if spec.integer else float(rng.uniform(lo, hi))
        return replace(self, **drawn)

    def is_default(self) -> bool:
        """Whether every knob has its default value (the section changes nothing)."""
        return all(getattr(self, n) == d for n, (_, d) in self.knobs().items())

    def extremes(self, name: str) -> tuple[float, float]:
        """(smallest, largest) value a knob can take: its range, or its number twice."""
        v = getattr(self, name)
        return (v[0], v[1]) if isinstance(v, tuple) else (v, v)


def _checked(section: str, name: str, spec: Knob, value: Any, where: str) -> KnobValue:
    """``value`` as a number or a (lo, hi) tuple, or ConditionsError naming knob and range."""
    place = f"{where}: " if where else ""

    def bad(why: str) -> ConditionsError:
        return ConditionsError(f"{place}{section}.{name} = {json.dumps(value, default=str)} {why}; "
                               f"valid: {spec.range_text()} ({spec.doc})")

    def number(v: Any) -> float | int:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise bad("is not a number")
        if not math.isfinite(float(v)):
            raise bad("is not finite")
        if spec.integer:
            if float(v) != int(v):
                raise bad("is not a whole number")
            v = int(v)
        else:
            v = float(v)
        if not spec.lo <= v <= spec.hi:
            raise bad("is out of range")
        return v

    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise bad("is not a [lo, hi] range")
        lo, hi = number(value[0]), number(value[1])
        if lo > hi:
            raise bad("has lo > hi")
        return (lo, hi) if lo < hi else lo
    return number(value)


@dataclass(frozen=True)
class LightingConditions(_Section):
    """The lights of the workcell and how they change during a demo.

    The light at time t is the drawn light times ``(1 + drift sin(2π t / drift_period_s + φd))
    (1 + flicker sin(2π flicker_hz t + φf))``, with phases φ drawn per demo.
    """

    section: ClassVar[str] = "lighting"
    count: int = knob(2, "", 1, 4, "directional lights: the workcell's key and fill, then added fills "
                      "at drawn directions; 1 keeps the key only", integer=True)
    azimuth_deg: float = knob(0.0, "deg", -180.0, 180.0, "turns every light about the vertical axis")
    jitter_deg: float = knob(0.0, "deg", 0.0, 60.0, "tilts each light from its direction by an angle "
                             "drawn up to this, towards a drawn side")
    intensity: float = knob(1.0, "", 0.0, 4.0, "scales the diffuse and specular light of every "
                            "directional light")
    specular: float = knob(0.1, "", 0.0, 1.0, "specular (highlight) intensity of the key light before "
                           "intensity; fills have none")
    colour_temperature_K: float = knob(6500.0, "K", 1667.0, 25000.0, "colour temperature of every "
                                       "light; the camera is balanced for 6500 K")
    ambient: float = knob(0.35, "", 0.0, 1.0, "ambient light (the headlight's ambient term)")
    headlight: float = knob(0.35, "", 0.0, 1.0, "diffuse light from the camera's position (MuJoCo's "
                            "headlight)")
    drift: float = knob(0.0, "", 0.0, 0.5, "relative amplitude of a slow sinusoidal drift of all light")
    drift_period_s: float = knob(30.0, "s", 1.0, 600.0, "period of the drift")
    flicker: float = knob(0.0, "", 0.0, 0.5, "relative amplitude of the lamps' flicker")
    flicker_hz: float = knob(100.0, "Hz", 1.0, 240.0, "flicker frequency (twice the mains frequency)")
    shadow_map_px: int = knob(0, "px", 0, 8192, "size of the key light's shadow map, in which the hand "
                              "casts shadows; 0 turns shadows off", integer=True)


@dataclass(frozen=True)
class MarkerConditions(_Section):
    """The materials of the glove's markers (MuJoCo's emission, specular and shininess).

    The glove's own materials emit 0.35 of their colour, which flattens each marker into a
    nearly uniform disc; low emission with specular highlights makes shaded spheres whose
    colour distribution is far from Gaussian.
    """

    section: ClassVar[str] = "markers"
    emission: float = knob(0.35, "", 0.0, 1.0, "light the markers emit, as a fraction of their colour")
    specular: float = knob(0.2, "", 0.0, 1.0, "specular reflectance of the markers")
    shininess: float = knob(0.5, "", 0.0, 1.0, "shininess of the markers (MuJoCo's 0-1 scale of the "
                            "Phong exponent): higher gives smaller, sharper highlights")


@dataclass(frozen=True)
class CameraConditions(_Section):
    """The camera between the rendered light and the written 8-bit image (:mod:`prvd.sim.sensor`).

    The defaults are an ideal camera: the rendered image is written unchanged.
    """

    section: ClassVar[str] = "camera"
    exposure_ev: float = knob(0.0, "EV", -4.0, 4.0, "exposure relative to the render, in stops: the "
                              "light on the sensor is multiplied by 2^EV")
    gain: float = knob(1.0, "", 1.0, 64.0, "analog gain at the same image brightness: the image is made "
                       "from gain times fewer electrons, so shot noise grows by sqrt(gain)")
    full_well_e: float = knob(0.0, "e-", 0.0, 500000.0, "electrons a pixel holds at saturation at "
                              "exposure 0 and gain 1; sets the shot noise; 0 is a noiseless sensor")
    read_noise_e: float = knob(0.0, "e-", 0.0, 100.0, "read noise, Gaussian (needs full_well_e > 0)")
    wb_red: float = knob(1.0, "", 0.25, 4.0, "white-balance error: gain of the red channel relative "
                         "to green")
    wb_blue: float = knob(1.0, "", 0.25, 4.0, "white-balance error: gain of the blue channel relative "
                          "to green")
    vignetting: float = knob(0.0, "", 0.0, 0.9, "fall-off of the light at the image corners: a corner "
                             "gets (1 - vignetting) of the centre's, cos^4-law shaped")
    shutter_deg: float = knob(0.0, "deg", 0.0, 360.0, "shutter angle: the exposure lasts shutter_deg / "
                              "360 / fps and blurs motion; 0 is an instantaneous exposure")
    blur_samples: int = knob(5, "", 2, 32, "renders averaged over the exposure when shutter_deg > 0",
                             integer=True)
    k1: float = knob(0.0, "", -1.0, 1.0, "radial lens distortion r^2 (OpenCV k1; rig.json's dist)")
    k2: float = knob(0.0, "", -1.0, 1.0, "radial lens distortion r^4 (OpenCV k2)")
    p1: float = knob(0.0, "", -0.1, 0.1, "tangential lens distortion (OpenCV p1)")
    p2: float = knob(0.0, "", -0.1, 0.1, "tangential lens distortion (OpenCV p2)")
    k3: float = knob(0.0, "", -1.0, 1.0, "radial lens distortion r^6 (OpenCV k3)")
    jpeg_quality: int = knob(0, "%", 0, 100, "JPEG compression of every frame at this quality before "
                             "it is written (any view format); 0 is none", integer=True)
    mp4_quality: int = knob(0, "%", 0, 100, "quality of mp4 views through OpenCV's "
                            "VIDEOWRITER_PROP_QUALITY where the backend supports it (meta.json "
                            "records whether it did); 0 is the backend's default", integer=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.extremes("read_noise_e")[1] > 0 and self.extremes("full_well_e")[0] <= 0:
            raise ConditionsError("camera.read_noise_e > 0 needs camera.full_well_e > 0 (the electrons "
                                  "of a full-scale signal, which convert read noise to pixel values); "
                                  f"got full_well_e = {json.dumps(self.to_json()['full_well_e'])}")

    @property
    def dist(self) -> np.ndarray:
        """(5,) OpenCV distortion coefficients (k1, k2, p1, p2, k3) of drawn conditions."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3], dtype=float)

    @property
    def has_distortion(self) -> bool:
        return any(self.extremes(n) != (0.0, 0.0) for n in ("k1", "k2", "p1", "p2", "k3"))

    @property
    def has_blur(self) -> bool:
        return self.extremes("shutter_deg")[1] > 0


SECTIONS: dict[str, type] = {
    "lighting": LightingConditions,
    "markers": MarkerConditions,
    "camera": CameraConditions,
    "scene": SceneConditions,
}


@dataclass(frozen=True)
class Conditions:
    """Imaging conditions of a demo set: four sections of knobs (see the module docstring).

    Attributes:
        name: Preset name or conditions file it came from, for ``meta.json``.
        lighting: Lights of the workcell.
        markers: Marker materials.
        camera: Camera model.
        scene: Scene dressing.
    """

    name: str = "clean"
    lighting: LightingConditions = field(default_factory=LightingConditions)
    markers: MarkerConditions = field(default_factory=MarkerConditions)
    camera: CameraConditions = field(default_factory=CameraConditions)
    scene: SceneConditions = field(default_factory=SceneConditions)

    def draw(self, seed: int) -> Conditions:
        """The conditions of one demo: every range of the lighting, marker and camera knobs
        drawn from the demo's ``seed`` (the scene's are drawn by :func:`dress_scene`, from the
        demo's stream ``scene_stream(seed)``, as it dresses the scene)."""
        return replace(self, **{s: getattr(self, s).draw(seed) for s in ("lighting", "markers", "camera")})

    def to_json(self) -> dict:
        return {"name": self.name, **{s: getattr(self, s).to_json() for s in SECTIONS}}

    @classmethod
    def from_json(cls, doc: Any, where: str, name: str | None = None) -> Conditions:
        """Conditions from a JSON document (the contents of a conditions file).

        The document is an object with optional ``format`` (``"prvd-conditions/1"``),
        ``preset`` (the preset to start from, default ``clean``) and one object of knobs per
        section; knobs not given keep the preset's value.

        Raises:
            ConditionsError: Anything that is not such a document.
        """
        if not isinstance(doc, dict):
            raise ConditionsError(f"{where}: conditions must be a JSON object with sections "
                                  f"{', '.join(SECTIONS)}, got {type(doc).__name__}")
        allowed = {"format", "preset", *SECTIONS}
        unknown = sorted(set(doc) - allowed)
        if unknown:
            raise ConditionsError(f"{where}: unknown section {unknown[0]!r}; valid keys: "
                                  f"{', '.join(sorted(allowed))}")
        if doc.get("format", CONDITIONS_FORMAT) != CONDITIONS_FORMAT:
            raise ConditionsError(f"{where}: format must be {CONDITIONS_FORMAT!r}, got {doc['format']!r}")
        preset = doc.get("preset", "clean")
        if preset not in PRESETS:
            raise ConditionsError(f"{where}: unknown preset {preset!r}; valid: {', '.join(PRESETS)}")
        base = PRESETS[preset]
        sections = {s: SECTIONS[s].from_json(doc[s], where, getattr(base, s))
                    for s in ("lighting", "markers", "camera") if s in doc}
        if "scene" in doc:
            given = SceneConditions.from_json(doc["scene"], f"{where}: scene")
            sections["scene"] = replace(base.scene, **{k: getattr(given, k) for k in doc["scene"]})
        return replace(base, name=name or where, **sections)


def _lab() -> Conditions:
    # A lab lit by ceiling LED panels and a window-side fill (5000-6500 K, near the camera's
    # white balance), markers of glossy painted plastic, a machine-vision camera (full well and
    # read noise of the order of Sony IMX-class global-shutter sensors' EMVA 1288 figures,
    # ~10-30 ke- and ~2-10 e-) and a slightly barrel-distorting lens. The light allows a
    # 1/1000 s exposure: the hand's fastest 1 m/s at 1 m moves half a pixel in it, so no blur
    # is rendered. Ceiling panels cast soft, faint shadows, which are left out: a shadow-casting
    # light costs 2.5-3.5 times the render on the software rasteriser (README, "Imaging
    # conditions").
    return Conditions(
        name="lab",
        lighting=LightingConditions(
            count=(2, 3), azimuth_deg=(-30.0, 30.0), jitter_deg=(0.0, 15.0), intensity=(1.1, 1.35),
            specular=0.35, colour_temperature_K=(5000.0, 6500.0), ambient=(0.22, 0.3),
            headlight=(0.08, 0.15), drift=0.03, drift_period_s=(20.0, 60.0), flicker=0.02,
        ),
        markers=MarkerConditions(emission=0.1, specular=0.5, shininess=0.6),
        scene=SCENE_PRESETS["lab"],
        camera=CameraConditions(
            exposure_ev=(-0.2, 0.2), gain=(1.0, 2.0), full_well_e=20000.0, read_noise_e=6.0,
            wb_red=(0.95, 1.05), wb_blue=(0.95, 1.05), vignetting=(0.1, 0.25),
            k1=(-0.06, -0.02), p1=(-0.0005, 0.0005), p2=(-0.0005, 0.0005),
        ),
    )


def _hard() -> Conditions:
    # Everything turned up: few or many lights from anywhere, warm to cold, drifting and
    # flickering, glossy markers, a noisy high-gain sensor that is badly balanced, strong
    # vignetting and barrel distortion, long exposures (1/2 to 3/4 of the frame interval)
    # and JPEG-grade compression, in a textured, cluttered scene with marker-coloured
    # distractors and an occluder.
    return Conditions(
        name="hard",
        lighting=LightingConditions(
            count=(1, 4), azimuth_deg=(-180.0, 180.0), jitter_deg=(0.0, 40.0), intensity=(0.6, 1.6),
            specular=0.6, colour_temperature_K=(2700.0, 9000.0), ambient=(0.08, 0.3),
            headlight=(0.0, 0.2), drift=0.15, drift_period_s=(4.0, 15.0), flicker=0.1,
            shadow_map_px=1024,
        ),
        markers=MarkerConditions(emission=(0.0, 0.05), specular=0.8, shininess=0.85),
        scene=SCENE_PRESETS["hard"],
        camera=CameraConditions(
            exposure_ev=(-1.0, 0.5), gain=(1.0, 4.0), full_well_e=6000.0, read_noise_e=12.0,
            wb_red=(0.8, 1.25), wb_blue=(0.8, 1.25), vignetting=(0.3, 0.5), shutter_deg=(180.0, 270.0),
            blur_samples=5, k1=(-0.25, -0.12), k2=(0.0, 0.05), p1=(-0.002, 0.002), p2=(-0.002, 0.002),
            jpeg_quality=(60, 85),
        ),
    )


PRESETS: dict[str, Conditions] = {"clean": Conditions(), "lab": _lab(), "hard": _hard()}


def load_conditions(spec: str | Path | Conditions | None) -> Conditions:
    """The conditions named by ``spec``: a preset name, a ``.json`` conditions file, or
    conditions already made (None is ``clean``).

    Raises:
        ConditionsError: An unknown preset, a missing or unreadable file, invalid JSON or
            invalid conditions (the message names the knob and its range).
    """
    if spec is None:
        return PRESETS["clean"]
    if isinstance(spec, Conditions):
        return spec
    text = str(spec)
    if text in PRESETS:
        return PRESETS[text]
    path = Path(text)
    if path.suffix.lower() != ".json" and not path.is_file():
        raise ConditionsError(f"unknown conditions {text!r}; valid: a preset ({', '.join(PRESETS)}) "
                              "or a .json conditions file")
    if not path.is_file():
        raise ConditionsError(f"{path}: no such conditions file")
    doc = read_json(path, ConditionsError)  # strict: UTF-8, no NaN, no key twice
    return Conditions.from_json(doc, str(path), name=str(path))


# Colour temperature.

def planckian_xy(temperature_K: float) -> tuple[float, float]:
    """CIE 1931 (x, y) chromaticity of a black body at ``temperature_K`` [K].

    The cubic-spline approximation of Kim et al. (2002), valid from 1667 K to 25000 K, where
    it stays within about 1e-3 of the exact locus.
    """
    T = float(temperature_K)
    if not 1667.0 <= T <= 25000.0:
        raise ConditionsError(f"colour temperature {T:g} K is outside [1667, 25000] K, the range of "
                              "the Planckian-locus approximation")
    if T <= 4000.0:
        x = -0.2661239e9 / T**3 - 0.2343589e6 / T**2 + 0.8776956e3 / T + 0.179910
    else:
        x = -3.0258469e9 / T**3 + 2.1070379e6 / T**2 + 0.2226347e3 / T + 0.240390
    if T <= 2222.0:
        y = -1.1063814 * x**3 - 1.34811020 * x**2 + 2.18555832 * x - 0.20219683
    elif T <= 4000.0:
        y = -0.9549476 * x**3 - 1.37418593 * x**2 + 2.09137015 * x - 0.16748867
    else:
        y = 3.0817580 * x**3 - 5.87338670 * x**2 + 3.75112997 * x - 0.37001483
    return x, y


# IEC 61966-2-1 (sRGB): CIE XYZ to linear sRGB.
XYZ_TO_LINEAR_SRGB = np.array([[3.2406, -1.5372, -0.4986],
                               [-0.9689, 1.8758, 0.0415],
                               [0.0557, -0.2040, 1.0570]])
WHITE_BALANCE_K = 6500.0  # [K] the light the simulated camera is balanced for


def _linear_rgb(temperature_K: float) -> np.ndarray:
    x, y = planckian_xy(temperature_K)
    return XYZ_TO_LINEAR_SRGB @ np.array([x / y, 1.0, (1.0 - x - y) / y])


def light_rgb(temperature_K: float) -> np.ndarray:
    """(3,) RGB factor of a light of ``temperature_K`` [K] as the camera balanced for 6500 K
    records it: its linear sRGB over that of 6500 K, scaled so that green is 1 (exactly
    (1, 1, 1) at 6500 K)."""
    ratio = _linear_rgb(temperature_K) / _linear_rgb(WHITE_BALANCE_K)
    return ratio / ratio[1]


# Applying lighting and markers to a compiled model.

DISPLAY_GAMMA = 2.2  # the sRGB transfer function's overall exponent (IEC 61966-2-1)
ADDED_LIGHT_ELEVATION_DEG = (35.0, 75.0)  # added fills come from above the table, not grazing it
LIGHT_DISTANCE = 2.0  # [m] from the workspace centre to a moved light (places its shadow frustum)
WORKSPACE_CENTRE = np.array([0.0, 0.0, 0.1])  # [m] see README "World frame"
# Half size of a directional light's shadow box, in units of the model's extent (0.8 m): at
# MuJoCo's default of 1 the floor beneath the table falls outside it and shows acne; at 1.5 a
# 1024 px map still gives the hand's shadow 2.3 mm texels.
SHADOW_CLIP = 1.5


def _rotate_z(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


class LightingRig:
    """The drawn lighting of one demo, written into a compiled model frame by frame.

    Args:
        model: Compiled demonstration scene; its first ``workcell_lights`` lights are the
            workcell's (key first), the rest were added for ``lighting.count``.
        lighting: Drawn lighting conditions (numbers, no ranges).
        seed: The demo's seed (directions of added and jittered lights, drift and flicker
            phases).
        workcell_lights: Number of the workcell's own lights.
    """

    def __init__(self, model: mujoco.MjModel, lighting: LightingConditions, seed: int,
                 workcell_lights: int):
        self.model, self.lighting, self.workcell_lights = model, lighting, workcell_lights
        self.identity = lighting.is_default()
        self.n = workcell_lights + max(0, lighting.count - workcell_lights)
        if model.nlight < self.n:
            raise ConditionsError(f"the scene has {model.nlight} lights, lighting.count needs {self.n}")
        rng = _stream(seed, _DERIVED_STREAM, "lighting")
        self.linear_rgb = light_rgb(lighting.colour_temperature_K)
        # MuJoCo lights and shades display (sRGB-encoded) values, where a linear ratio of light
        # r shows as about r^(1 / 2.2).
        rgb = self.linear_rgb ** (1.0 / DISPLAY_GAMMA)
        self.rgb = rgb
        fill_diffuse = model.light_diffuse[1].astype(float) if workcell_lights > 1 else np.full(3, 0.25)
        self.base_diffuse = np.zeros((self.n, 3))
        self.base_specular = np.zeros((self.n, 3))
        self.dirs = np.zeros((self.n, 3))
        self.active = np.zeros(self.n, bool)
        for i in range(self.n):
            if i < workcell_lights:
                d = model.light_dir[i].astype(float)
                diffuse = model.light_diffuse[i].astype(float)
            else:
                elevation = math.radians(rng.uniform(*ADDED_LIGHT_ELEVATION_DEG))
                azimuth = rng.uniform(-math.pi, math.pi)
                d = -np.array([math.cos(elevation) * math.cos(azimuth),
                               math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
                diffuse = fill_diffuse
            tilt, side = rng.uniform(0.0, math.radians(lighting.jitter_deg)), rng.uniform(0.0, 2 * math.pi)
            if tilt > 0.0:
                d = d / np.linalg.norm(d)
                u = np.cross(d, [0.0, 0.0, 1.0])
                u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-9 else np.array([1.0, 0.0, 0.0])
                w = math.cos(side) * u + math.sin(side) * np.cross(d, u)
                d = math.cos(tilt) * d + math.sin(tilt) * w
            if lighting.azimuth_deg != 0.0:
                d = _rotate_z(d, math.radians(lighting.azimuth_deg))
            self.dirs[i] = d
            self.base_diffuse[i] = diffuse * lighting.intensity * rgb
            if i == 0:
                specular = lighting.specular
            else:  # fills keep the workcell's (none there); added fills have none
                specular = float(model.light_specular[i, 0]) if i < workcell_lights else 0.0
            self.base_specular[i] = specular * lighting.intensity * rgb
            self.active[i] = i < lighting.count
        head = model.vis.headlight
        self.head_ambient = lighting.ambient * rgb
        self.head_diffuse = lighting.headlight * rgb
        self.head_specular = np.asarray(head.specular, float) * rgb
        self.drift_phase = float(rng.uniform(0.0, 2 * math.pi))
        self.flicker_phase = float(rng.uniform(0.0, 2 * math.pi))
        self.varies = lighting.drift > 0.0 or lighting.flicker > 0.0

    def setup(self) -> None:
        """Writes the drawn lights into the model (before the renderer is made: it sizes the
        shadow map) and places moved lights so that their shadow frustum covers the table."""
        if self.identity:
            return
        m, n = self.model, self.n
        moved = self.lighting.azimuth_deg != 0.0 or self.lighting.jitter_deg > 0.0
        for i in range(n):
            if moved or i >= self.workcell_lights:
                m.light_dir[i] = self.dirs[i] / np.linalg.norm(self.dirs[i])
            # A directional light's shadow map is centred on its position: put it on the
            # workspace's axis (the workcell's key light sits off it, which leaves acne).
            d = m.light_dir[i] / np.linalg.norm(m.light_dir[i])
            m.light_pos[i] = WORKSPACE_CENTRE - LIGHT_DISTANCE * d
            m.light_active[i] = self.active[i]
            m.light_castshadow[i] = i == 0 and self.lighting.shadow_map_px > 0
        for i in range(n, m.nlight):
            m.light_active[i] = 0
        m.vis.quality.shadowsize = self.lighting.shadow_map_px
        if self.lighting.shadow_map_px > 0:
            m.vis.map.shadowclip = SHADOW_CLIP
        self.apply(0.0)

    def modulation(self, t: float) -> float:
        """Factor of all light at time ``t`` [s]: drift times flicker (1 when neither is on)."""
        L = self.lighting
        return (1.0 + L.drift * math.sin(2 * math.pi * t / L.drift_period_s + self.drift_phase)) \
            * (1.0 + L.flicker * math.sin(2 * math.pi * L.flicker_hz * t + self.flicker_phase))

    def apply(self, t: float) -> None:
        """Writes the light at time ``t`` [s] into the model (read by ``mjv_updateScene``)."""
        if self.identity:
            return
        k = self.modulation(t)
        m = self.model
        m.light_diffuse[: self.n] = self.base_diffuse * k
        m.light_specular[: self.n] = self.base_specular * k
        m.vis.headlight.ambient = self.head_ambient * k
        m.vis.headlight.diffuse = self.head_diffuse * k
        m.vis.headlight.specular = self.head_specular * k

    def describe(self) -> dict:
        """JSON-able record of what was drawn beyond the knobs."""
        return {
            "light_rgb_linear": self.linear_rgb.tolist(),
            "light_rgb": self.rgb.tolist(),
            "lights": [{"dir": (d / np.linalg.norm(d)).tolist(), "diffuse": dif.tolist(),
                        "specular": spec.tolist(), "active": bool(a)}
                       for d, dif, spec, a in zip(self.dirs, self.base_diffuse, self.base_specular,
                                                  self.active)],
            "drift_phase_rad": self.drift_phase,
            "flicker_phase_rad": self.flicker_phase,
        }


def apply_marker_materials(model: mujoco.MjModel, markers: MarkerConditions,
                           marker_geom_ids: np.ndarray) -> None:
    """Writes the drawn marker materials into the compiled model's material arrays."""
    if markers.is_default():
        return
    for gid in marker_geom_ids:
        mat = int(model.geom_matid[gid])
        if mat < 0:
            raise ConditionsError(f"marker geom {model.geom(int(gid)).name!r} has no material to change")
        model.mat_emission[mat] = markers.emission
        model.mat_specular[mat] = markers.specular
        model.mat_shininess[mat] = markers.shininess
