"""Scene dressing: textures, clutter, distractors and an occluder that make a demonstration's
images harder than a clean table.

:func:`dress_scene` adds to a composed demonstration scene (:func:`prvd.sim.scene.compose_demo_scene`),
before it is compiled, what the ``scene`` section of the imaging conditions
(:class:`SceneConditions`) asks for, and returns a :class:`Dressing`: the values it drew (for
``meta.json``) and ``update(model, data, t)``, to call before every physics step, which
moves the occluder. Everything it adds is named ``dress_*``.

Knobs; each is a number or a range ``[lo, hi]`` drawn uniformly per demo (counts as integers):

============================  ============  ======================================================
knob                          valid         meaning
============================  ============  ======================================================
``table_texture``             [0, 1]        contrast of the table top's procedural texture; 0 plain
``background_texture``        [0, 1]        contrast of the floor's texture and the sky; 0 plain
``clutter``                   0 … 12        inert objects on the table (boxes, mugs, books)
``distractors``               0 … 4         objects in each glove marker colour
``distractor_size``           [0.005, 0.03] radius (half width) of a distractor in [m]
``occluder``                  0 … 1         passes of an occluding card between hand and one camera
``occluder_size``             [0.02, 0.12]  edge of the square card in [m]
``occluder_duration``         [0.2, 3.0]    time in [s] the card spends across the hand's markers
============================  ============  ======================================================

Textures are made here: periodic 1/f noise (white noise shaped in the Fourier domain, so it
tiles) as speckled laminate, wood grain or floor tiles, PNG-encoded in memory and handed to
MuJoCo as mjcf assets. Their colours keep ``TEXTURE_MARKER_DISTANCE`` sRGB levels from every
marker colour: marker colours in the scene come from the distractors only.

Clutter and distractors are static, colliding geoms resting on the table. Each is placed by
rejection sampling where

- both cameras see its centre, ``VIEW_MARGIN`` of the image inside the frame;
- the hand cannot touch it: horizontally at least ``HAND_CLEARANCE`` beyond its footprint from
  every TCP sample lower than its top plus ``HAND_DROP`` (no part of the hand is lower than
  ``HAND_DROP`` under the TCP, and every part lower than 6 cm above the TCP is within 85 mm
  of it horizontally, measured on ``scenes/hand/hand.xml`` over the scripted demonstrations);
- it keeps ``OBJECT_CLEARANCE`` from the task's objects and target pads and does not overlap
  the other dressing;
- it does not stand in the line of sight from either camera to the task's objects, to the
  distractors, or to the TCP along its path: occlusion of the markers is the occluder's job,
  planned, not chance.

The occluder is a thin square card on a mocap body, collision off, that crosses one camera's
line of sight to the TCP (a drawn camera, at a drawn time in the middle of the demo). It
moves at constant speed along that camera's image-vertical direction ``m`` (perpendicular to
the line of sight ``a`` and to the baseline ``b``), through the point a fraction ``f`` of the
way from the TCP to the camera, so at the crossing it covers the markers round the TCP in
that camera. Moving across the baseline keeps it out of the other camera's lines of sight:
``f`` is the least in [0.5, 0.9] for which, at every sample of the path, the four planes
through the other camera and the card's edges separate the card's shadow from the sphere of
``MARKER_REACH`` + ``OCCLUDER_MARGIN`` about the TCP, which holds every marker (if none does,
the card is narrowed). Its speed takes it across the markers' cone in ``occluder_duration``;
far from the crossing it is parked out of view.

Cost: a call takes 0.1-0.15 s for ``hard`` (two 256² textures, one compile of the undressed
scene to find the task's objects, rejection sampling, the occluder's plan). Rendering a dressed
frame costs more than a clean one, mostly for texture sampling in the software rasteriser: a
640x480 stereo frame with full-frame labels took 1.5x (``lab``) and 1.7x (``hard``) the clean
frame's time, interleaved frame by frame in one run on 2 shared cores. The renderer samples
these textures bilinearly without mipmaps (:class:`prvd.sim.render.StereoRenderer`), which
took a lab stereo frame from 25.5 to 20.7 ms of CPU.
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import cv2
import mujoco
import numpy as np
from dm_control import mjcf

from ..errors import SceneError
from ..rig import intrinsics_from_fovy
from ..world.tasks import draw_colour
from ..world.workcell import tabletop
from .hand import glove_markers
from .scene import HAND_PREFIX
from .stereo import StereoRigSpec

PREFIX = "dress_"
OCCLUDER = f"{PREFIX}occluder"

# Hand clearance, measured on scenes/hand/hand.xml over the scripted pick_place and stack
# demonstrations: no hand geom reaches lower than 27 mm under the TCP, and every part lower than
# 60 mm above the TCP stays within 85 mm of it horizontally. Dressing is at most 60 mm tall and
# the TCP never goes under the table top, so a 15 mm margin on both makes it unreachable.
HAND_DROP = 0.03  # [m]
HAND_CLEARANCE = 0.10  # [m]
MAX_DRESSING_HEIGHT = 0.06  # [m] tallest clutter object or distractor
OBJECT_CLEARANCE = 0.04  # [m] horizontal gap kept from the task's objects and target pads
DRESSING_GAP = 0.01  # [m] horizontal gap between two dressing objects
TABLE_MARGIN = 0.02  # [m] from the table's edge
VIEW_MARGIN = 0.06  # fraction of the image width/height kept between a centre and the frame
PLACEMENT_TRIES = 4000
SIGHT_SAMPLES = 60  # TCP samples whose lines of sight to the cameras the dressing keeps free
# The glove markers' emission in scenes/hand/hand.xml: distractors look as bright as markers.
DISTRACTOR_EMISSION = 0.35
# Texture colours keep this many sRGB levels (0-255, Euclidean) from every marker colour.
TEXTURE_MARKER_DISTANCE = 60.0
TEXTURE_SIZE = 256  # [px] edge of a procedural texture
TABLE_TEXTURE_PERIOD = 0.30  # [m] one texture tile on the table top
FLOOR_TEXTURE_PERIOD = 1.0  # [m] one texture tile on the floor
# Every marker centre is within 0.14 m of the TCP over the pinch synergy (scenes/hand/hand.xml),
# plus the 12 mm wrist marker's radius.
MARKER_REACH = 0.15  # [m]
OCCLUDER_MARGIN = 0.01  # [m] the card keeps from the other camera's marker rays
# Where the card may cross, as a fraction of the way from the TCP to the camera: at least half
# way (so it hides a large part of the hand), at most 0.9 (so it stays a card, not the view).
OCCLUDER_MIN_FRACTION = 0.5
OCCLUDER_MAX_FRACTION = 0.9
OCCLUDER_MIN_SIZE = 0.01  # [m] narrowest card the planner shrinks to before it gives up
OCCLUDER_THICKNESS = 0.004  # [m]
OCCLUDER_PARK = 0.6  # [m] off the line of sight, where the card waits out of view
OCCLUDER_WINDOW = (0.3, 0.7)  # fractions of the demonstration the crossing time is drawn in


class SceneConditionsError(SceneError):
    """A scene knob of the imaging conditions that is unknown or out of its range."""


@dataclass(frozen=True)
class _Knob:
    low: float
    high: float
    integer: bool
    unit: str


KNOBS: dict[str, _Knob] = {
    "table_texture": _Knob(0.0, 1.0, False, "contrast"),
    "background_texture": _Knob(0.0, 1.0, False, "contrast"),
    "clutter": _Knob(0, 12, True, "objects"),
    "distractors": _Knob(0, 4, True, "objects per marker colour"),
    "distractor_size": _Knob(0.005, 0.03, False, "m"),
    "occluder": _Knob(0, 1, True, "passes"),
    "occluder_size": _Knob(0.02, 0.12, False, "m"),
    "occluder_duration": _Knob(0.2, 3.0, False, "s"),
}

Value = float | tuple[float, float]


@dataclass(frozen=True)
class SceneConditions:
    """The ``scene`` section of the imaging conditions; see the module docstring for the knobs.

    Each attribute is a number or a (lo, hi) range drawn per demo. The defaults are the clean
    scene: nothing is added.
    """

    table_texture: Value = 0.0
    background_texture: Value = 0.0
    clutter: Value = 0
    distractors: Value = 0
    distractor_size: Value = 0.01
    occluder: Value = 0
    occluder_size: Value = 0.05
    occluder_duration: Value = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _check_knob(f.name, getattr(self, f.name), "scene"))

    @classmethod
    def from_json(cls, doc: dict, where: str = "scene") -> SceneConditions:
        """Scene conditions from a JSON object of knobs (missing knobs keep their clean value).

        Args:
            doc: Knob name to a number or a [lo, hi] list.
            where: Where ``doc`` comes from, for error messages (``conditions.json: scene``).

        Raises:
            SceneConditionsError: An unknown knob, or a value that is not a number or range in
                the knob's valid range; the message names the knob and the range.
        """
        if not isinstance(doc, dict):
            raise SceneConditionsError(f"{where}: the scene conditions are a JSON object of knobs, got "
                                       f"{type(doc).__name__}")
        unknown = sorted(set(doc) - set(KNOBS))
        if unknown:
            raise SceneConditionsError(f"{where}: unknown scene knob {unknown[0]!r}; valid: "
                                       f"{', '.join(KNOBS)}")
        return cls(**{name: _check_knob(name, value, where) for name, value in doc.items()})

    def to_json(self) -> dict:
        """Knob name to a number or a [lo, hi] list; :meth:`from_json` reads it back."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return {name: list(v) if isinstance(v, tuple) else v for name, v in values.items()}

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """Every knob's value for one demo: ranges drawn from ``rng`` (knobs in field order),
        numbers as they are."""
        out = {}
        for f in fields(self):
            value, knob = getattr(self, f.name), KNOBS[f.name]
            if isinstance(value, tuple):
                lo, hi = value
                value = int(rng.integers(lo, hi + 1)) if knob.integer else float(rng.uniform(lo, hi))
            out[f.name] = value
        return out


def _check_knob(name: str, value, where: str) -> Value:
    knob = KNOBS[name]
    kind = "an integer" if knob.integer else "a number"
    valid = (f"{where}: scene knob {name!r} must be {kind} in [{knob.low:g}, {knob.high:g}] ({knob.unit}) "
             f"or a range [lo, hi] inside it")

    def number(v) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(v) or not knob.low <= v <= knob.high \
                or (knob.integer and float(v) != int(v)):
            raise SceneConditionsError(f"{valid}, got {value!r}")
        return int(v) if knob.integer else float(v)

    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise SceneConditionsError(f"{valid}, got {value!r}")
        lo, hi = number(value[0]), number(value[1])
        if lo > hi:
            raise SceneConditionsError(f"{valid}, got {value!r} (lo > hi)")
        return (lo, hi)
    return number(value)


SCENE_PRESETS: dict[str, SceneConditions] = {
    # Today's scene, compiled to exactly today's model.
    "clean": SceneConditions(),
    # A lab bench: faint textures, a few objects on the table, no marker colours, no occluder.
    "lab": SceneConditions(table_texture=(0.15, 0.35), background_texture=(0.3, 0.6), clutter=(2, 4)),
    # Strong textures, more clutter, one or two marker-sized distractors of every marker colour,
    # and a card passing in front of one camera.
    "hard": SceneConditions(table_texture=(0.4, 0.8), background_texture=(0.5, 1.0), clutter=(4, 6),
                            distractors=(1, 2), distractor_size=(0.008, 0.014), occluder=1,
                            occluder_size=(0.04, 0.07), occluder_duration=(0.6, 1.2)),
}


@dataclass(frozen=True)
class _OccluderPlan:
    """The card's straight pass: at ``time`` its centre is at ``crossing``; it moves along
    ``direction`` at ``speed``, clamped to ``OCCLUDER_PARK`` either side."""

    crossing: np.ndarray
    direction: np.ndarray
    speed: float
    time: float
    quat: np.ndarray

    def position(self, t: float) -> np.ndarray:
        """Centre (3,) [m] of the card at time ``t`` [s]."""
        return self.positions(np.array([t]))[0]

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Centres (N, 3) [m] of the card at ``times`` (N,) [s]."""
        s = np.clip(self.speed * (np.asarray(times, float) - self.time), -OCCLUDER_PARK, OCCLUDER_PARK)
        return self.crossing + s[:, None] * self.direction


@dataclass
class Dressing:
    """What :func:`dress_scene` added.

    Attributes:
        drawn: The values drawn for this demo (knobs, placements, the occluder's pass), JSON-able.
    """

    drawn: dict = field(default_factory=dict)
    _occluder: _OccluderPlan | None = None
    _mocap: int | None = None

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> None:
        """Moves the occluder to where it is at time ``t`` [s]; call before every physics step."""
        if self._occluder is None:
            return
        if self._mocap is None:
            self._mocap = int(model.body(OCCLUDER).mocapid[0])
        data.mocap_pos[self._mocap] = self._occluder.position(t)
        data.mocap_quat[self._mocap] = self._occluder.quat


def dress_scene(
    root: mjcf.RootElement,
    scene: SceneConditions,
    rng: np.random.Generator,
    rig: StereoRigSpec,
    tcp_path: np.ndarray,
    times: np.ndarray,
) -> Dressing:
    """Adds the dressing ``scene`` asks for to a composed demonstration scene, before compiling.

    Args:
        root: The scene from :func:`prvd.sim.scene.compose_demo_scene`; changed in place.
        scene: The scene conditions.
        rng: Generator of this demo's draws (a clean scene draws nothing).
        rig: The stereo rig the scene is filmed with.
        tcp_path: (N, 3) scripted TCP positions in [m] at ``times``.
        times: (N,) increasing times in [s].

    Returns:
        The dressing: its drawn values and the occluder's ``update``.

    Raises:
        SceneError: The path is malformed, or the dressing does not fit on the table with its
            clearances (the message names the knob to lower).
    """
    tcp_path = np.asarray(tcp_path, float)
    times = np.asarray(times, float)
    if tcp_path.ndim != 2 or tcp_path.shape[1] != 3 or times.shape != (len(tcp_path),) or len(times) < 2 \
            or not np.all(np.diff(times) > 0):
        raise SceneError(f"dress_scene: tcp_path must be (N, 3) [m] at N >= 2 increasing times (N,) [s], got "
                         f"{tcp_path.shape} and {times.shape}")
    values = scene.draw(rng)
    dressing = Dressing(drawn=dict(values))
    if values["table_texture"] > 0:
        dressing.drawn["table"] = _texture_surface(root, "tabletop", "table", values["table_texture"], rng,
                                                   TABLE_TEXTURE_PERIOD, ("speckle", "grain"))
    if values["background_texture"] > 0:
        dressing.drawn["background"] = _texture_surface(root, "floor", "floor", values["background_texture"],
                                                        rng, FLOOR_TEXTURE_PERIOD, ("tiles", "speckle"))
        dressing.drawn["background"]["sky"] = _add_sky(root, values["background_texture"], rng)
    if values["distractors"] > 0 or values["clutter"] > 0:
        placer = _Placer(root, rig, tcp_path)
        if values["distractors"] > 0:
            dressing.drawn["distractor_objects"] = _add_distractors(root, placer, rng, values["distractors"],
                                                                    values["distractor_size"])
        if values["clutter"] > 0:
            dressing.drawn["clutter_objects"] = _add_clutter(root, placer, rng, values["clutter"])
    if values["occluder"] > 0:
        plan, drawn = _plan_occluder(rng, rig, tcp_path, times, values["occluder_size"],
                                     values["occluder_duration"])
        _add_occluder(root, plan, drawn["size_m"], rng)
        dressing._occluder = plan
        dressing.drawn["occluder_pass"] = drawn
    return dressing


# Textures.


def _noise(rng: np.random.Generator, shape: tuple[int, int], beta: float, stretch: float = 1.0) -> np.ndarray:
    """Periodic noise with a 1/f^beta amplitude spectrum, zero mean and unit standard deviation.

    ``stretch`` > 1 elongates features along the rows (wood grain).
    """
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :] * stretch
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    spectrum = np.fft.rfft2(white) / f**beta
    spectrum[0, 0] = 0.0
    out = np.fft.irfft2(spectrum, s=shape)
    return out / out.std()


def _pattern(rng: np.random.Generator, kind: str, n: int) -> np.ndarray:
    """(n, n) periodic pattern, roughly in [-1, 1]."""
    if kind == "speckle":  # laminate: cloudy base with sparse dark and light flecks
        base = 0.5 * _noise(rng, (n, n), 1.2)
        flecks = rng.random((n, n))
        base[flecks < 0.02] -= 1.5
        base[flecks > 0.985] += 1.2
        return np.clip(base, -1.5, 1.5) / 1.5
    if kind == "grain":  # wood: streaks along the rows, rings bent by low-frequency noise
        streaks = _noise(rng, (n, n), 1.0, stretch=8.0)
        rings = np.sin(2 * np.pi * (rng.integers(3, 7) * np.arange(n)[:, None] / n
                                    + 0.15 * _noise(rng, (n, n), 2.0)))
        return np.clip(0.35 * streaks + 0.5 * rings, -1.5, 1.5) / 1.5
    if kind == "tiles":  # floor tiles: cloudy tiles, dark grout lines
        tiles = int(rng.integers(2, 5))
        pattern = 0.4 * _noise(rng, (n, n), 1.5)
        edge = (np.arange(n) * tiles) % n < max(2, n // 64)
        pattern[edge, :] = -1.0
        pattern[:, edge] = -1.0
        return pattern
    raise SceneError(f"unknown texture pattern {kind!r}")  # pragma: no cover


def _away_from_markers(rgb: np.ndarray, distance: float) -> np.ndarray:
    """Pushes every colour of (..., 3) sRGB ``rgb`` radially out to ``distance`` levels from any
    marker colour closer than that (kept inside [0, 255]: colours at the cube's edge move
    along it)."""
    markers = np.array([m.rgb for m in glove_markers()], float)
    flat = rgb.reshape(-1, 3).astype(float)
    for _ in range(4):  # pushing from one marker can approach another; a few passes settle it
        for m in markers:
            v = flat - m
            d = np.linalg.norm(v, axis=1)
            near = d < distance
            if near.any():
                v[near & (d < 1e-6)] = 128.0 - m  # on the marker: push towards mid-grey
                d = np.linalg.norm(v, axis=1)
                flat[near] = m + v[near] / d[near, None] * distance
            np.clip(flat, 0.0, 255.0, out=flat)
    return flat.reshape(rgb.shape)


def _surface_colour(rng: np.random.Generator) -> np.ndarray:
    """A muted base colour (3,) in sRGB levels for a surface: any hue, saturation 0.05-0.35,
    value 0.35-0.7."""
    h, sat, v = rng.uniform(0.0, 1.0), rng.uniform(0.05, 0.35), rng.uniform(0.35, 0.7)
    return 255.0 * np.array(colorsys.hsv_to_rgb(h, sat, v))


def _texture_png(rng: np.random.Generator, kind: str, contrast: float) -> tuple[bytes, list[float]]:
    """A procedural texture as PNG bytes, and its base colour (sRGB levels)."""
    base = _surface_colour(rng)
    tint = rng.normal(0.0, 0.25, 3) + 1.0  # the pattern shifts brightness, slightly tinted
    pattern = _pattern(rng, kind, TEXTURE_SIZE)
    rgb = base + contrast * 90.0 * pattern[..., None] * tint  # 90 levels: full contrast spans ±90
    rgb = _away_from_markers(np.clip(rgb, 0, 255), TEXTURE_MARKER_DISTANCE)
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.round(rgb).astype(np.uint8), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover
        raise SceneError("OpenCV could not encode a texture")
    return png.tobytes(), [round(float(c), 1) for c in base]


def _texture_surface(root: mjcf.RootElement, material: str, name: str, contrast: float,
                     rng: np.random.Generator, period: float, kinds: Sequence[str]) -> dict:
    """Gives the workcell material ``material`` a procedural texture tiled every ``period`` [m]."""
    mat = root.asset.find("material", material)
    if mat is None:
        raise SceneError(f"the workcell has no material {material!r} to texture")
    kind = str(kinds[int(rng.integers(len(kinds)))])
    png, base = _texture_png(rng, kind, contrast)
    tex = root.asset.add("texture", name=f"{PREFIX}{name}", type="2d",
                         file=mjcf.Asset(contents=png, extension=".png"))
    mat.texture = tex
    mat.rgba = [1.0, 1.0, 1.0, 1.0]  # MuJoCo multiplies the texture by the material's colour
    mat.texuniform = True
    mat.texrepeat = [1.0 / period, 1.0 / period]  # with texuniform: repeats per metre
    return {"pattern": kind, "base_rgb": base, "contrast": round(contrast, 4)}


def _add_sky(root: mjcf.RootElement, contrast: float, rng: np.random.Generator) -> dict:
    """A gradient sky where the views see past the floor."""
    top = _away_from_markers(_surface_colour(rng), TEXTURE_MARKER_DISTANCE)
    bottom = _away_from_markers(np.clip(top * (1.0 - 0.6 * contrast), 0, 255), TEXTURE_MARKER_DISTANCE)
    root.asset.add("texture", name=f"{PREFIX}sky", type="skybox", builtin="gradient", width=32, height=192,
                   rgb1=(top / 255).tolist(), rgb2=(bottom / 255).tolist())
    return {"top_rgb": np.round(top, 1).tolist(), "bottom_rgb": np.round(bottom, 1).tolist()}


# Placing objects on the table.


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of ``points`` (K, 3) from the segments a (S, 3) -> b (S, 3); returns (S, K)."""
    ab = b - a
    ap = points[None, :, :] - a[:, None, :]
    s = np.clip(np.einsum("skd,sd->sk", ap, ab) / np.einsum("sd,sd->s", ab, ab)[:, None], 0.0, 1.0)
    return np.linalg.norm(ap - s[..., None] * ab[:, None, :], axis=2)


@dataclass
class _Sphere:
    centre: np.ndarray
    radius: float


class _Placer:
    """Where dressing may go: the table, the cameras' views, away from the hand and the task."""

    def __init__(self, root: mjcf.RootElement, rig: StereoRigSpec, tcp_path: np.ndarray):
        self.rig = rig
        self.cameras = [(position, R) for _, position, R in rig.camera_poses()]
        self.K = intrinsics_from_fovy(rig.fovy_deg, rig.width, rig.height)
        top = tabletop()
        self.table_lo = np.array(top.pos[:2]) - top.size[:2] + TABLE_MARGIN
        self.table_hi = np.array(top.pos[:2]) + top.size[:2] - TABLE_MARGIN
        self.table_z = top.pos[2] + top.size[2]
        self.tcp = tcp_path
        step = max(1, len(tcp_path) // SIGHT_SAMPLES)
        self.sight_points = [tcp_path[::step]]  # points whose lines of sight stay free
        self.task = self._task_objects(root)
        self.sight_points.append(np.array([s.centre for s in self.task]).reshape(-1, 3))
        self.placed: list[tuple[np.ndarray, float, _Sphere]] = []  # (xy, footprint radius, bound)

    @staticmethod
    def _task_objects(root: mjcf.RootElement) -> list[_Sphere]:
        """Bounding spheres of every geom of the scene that is not the workcell's nor the hand's."""
        model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        table = model.body("table").id
        out = []
        for g in range(model.ngeom):
            body = model.geom_bodyid[g]
            name = model.geom(g).name
            if body in (0, table) or name.startswith(HAND_PREFIX) \
                    or model.body(body).name.startswith(HAND_PREFIX):
                continue
            out.append(_Sphere(data.geom_xpos[g].copy(), float(model.geom_rbound[g])))
        return out

    def _in_views(self, p: np.ndarray) -> bool:
        mx, my = VIEW_MARGIN * self.rig.width, VIEW_MARGIN * self.rig.height
        for position, R in self.cameras:
            x = R @ (p - position)
            if x[2] <= 0.05:
                return False
            u, v = (self.K @ (x / x[2]))[:2]
            if not (mx <= u <= self.rig.width - 1 - mx and my <= v <= self.rig.height - 1 - my):
                return False
        return True

    def _blocks_sight(self, bound: _Sphere) -> bool:
        """Whether a bounding sphere cuts a line of sight from a camera to a point kept visible."""
        points = np.concatenate(self.sight_points)
        for position, _ in self.cameras:
            # Segments from each kept point to the camera, against the sphere's centre.
            d = _segment_distance(bound.centre[None], points, np.repeat(position[None], len(points), 0))
            if np.any(d < bound.radius):
                return True
        return False

    def _sight_blocked_by_placed(self, centre: np.ndarray) -> bool:
        others = [s for _, _, s in self.placed] + self.task
        for position, _ in self.cameras:
            for s in others:
                if _segment_distance(s.centre[None], centre[None], position[None])[0, 0] < s.radius:
                    return True
        return False

    def place(self, rng: np.random.Generator, footprint: float, height: float, what: str, knob: str,
              keep_visible: bool) -> np.ndarray:
        """(x, y) [m] for an object of ``footprint`` radius and ``height`` [m] on the table.

        Raises:
            SceneError: Nothing found in ``PLACEMENT_TRIES`` draws; names ``knob``.
        """
        low_tcp = self.tcp[self.tcp[:, 2] < self.table_z + height + HAND_DROP]
        for _ in range(PLACEMENT_TRIES):
            xy = rng.uniform(self.table_lo + footprint, self.table_hi - footprint)
            centre = np.array([xy[0], xy[1], self.table_z + height / 2])
            bound = _Sphere(centre, float(np.hypot(footprint, height / 2)))
            if not self._in_views(centre):
                continue
            reach = np.linalg.norm(low_tcp[:, :2] - xy, axis=1)
            if len(reach) and reach.min() < footprint + HAND_CLEARANCE:
                continue
            gaps = [np.linalg.norm(s.centre[:2] - xy) - s.radius - footprint for s in self.task]
            if gaps and min(gaps) < OBJECT_CLEARANCE:
                continue
            if any(np.linalg.norm(q - xy) < r + footprint + DRESSING_GAP for q, r, _ in self.placed):
                continue
            if self._blocks_sight(bound) or (keep_visible and self._sight_blocked_by_placed(centre)):
                continue
            self.placed.append((xy, footprint, bound))
            if keep_visible:
                self.sight_points.append(centre[None])
            return xy
        raise SceneError(f"could not place {what} on the table with its clearances from the hand's path, "
                         f"the task's objects and the other dressing in {PLACEMENT_TRIES} draws; lower the "
                         f"scene knob {knob!r}")


def _add_distractors(root: mjcf.RootElement, placer: _Placer, rng: np.random.Generator, per_colour: int,
                     size: float) -> list[dict]:
    """``per_colour`` objects in each marker colour: balls, caps (upright cylinders), cubes."""
    out = []
    markers = list(glove_markers())
    for k in range(per_colour):
        for marker in markers:
            shape = ("sphere", "cylinder", "box")[int(rng.integers(3))]
            footprint = size * (math.sqrt(2.0) if shape == "box" else 1.0)
            xy = placer.place(rng, footprint, 2 * size, f"the {marker.name} marker's distractor {k + 1}",
                              "distractors", keep_visible=True)
            name = f"{PREFIX}distractor_{marker.name}_{k}"
            rgba = [c / 255.0 for c in marker.rgb] + [1.0]
            material = root.asset.add("material", name=name, rgba=rgba, emission=DISTRACTOR_EMISSION,
                                      specular=0.2)
            pos = [float(xy[0]), float(xy[1]), placer.table_z + size]
            geom_size = {"sphere": [size], "cylinder": [size, size], "box": [size] * 3}[shape]
            yaw = float(rng.uniform(0, np.pi / 2))
            root.worldbody.add("geom", name=name, type=shape, size=geom_size, pos=pos, material=material,
                               euler=[0.0, 0.0, yaw], contype=1, conaffinity=1, condim=3)
            out.append({"name": name, "colour": marker.name, "shape": shape,
                        "pos": np.round(pos, 5).tolist()})
    return out


def _add_clutter(root: mjcf.RootElement, placer: _Placer, rng: np.random.Generator, count: int) -> list[dict]:
    """``count`` inert objects: boxes (a book, a carton) and cylinders (a mug, a tape roll)."""
    out = []
    for k in range(count):
        shape = ("box", "cylinder")[int(rng.integers(2))]
        if shape == "box":
            half = rng.uniform([0.015, 0.015, 0.005], [0.045, 0.035, MAX_DRESSING_HEIGHT / 2])
            footprint = float(np.hypot(half[0], half[1]))
        else:
            half = np.array([rng.uniform(0.015, 0.035), rng.uniform(0.01, MAX_DRESSING_HEIGHT / 2)])
            footprint = float(half[0])
        height = 2 * float(half[-1])
        xy = placer.place(rng, footprint, height, f"clutter object {k + 1}", "clutter", keep_visible=False)
        name = f"{PREFIX}clutter_{k}"
        rgba = draw_colour(rng)
        pos = [float(xy[0]), float(xy[1]), placer.table_z + height / 2]
        yaw = float(rng.uniform(0, np.pi))
        root.worldbody.add("geom", name=name, type=shape, size=np.round(half, 5).tolist(), pos=pos,
                           euler=[0.0, 0.0, yaw], rgba=list(rgba), contype=1, conaffinity=1, condim=3)
        out.append({"name": name, "shape": shape, "pos": np.round(pos, 5).tolist(),
                    "size": np.round(2 * half, 5).tolist(), "rgba": list(rgba)})
    return out


# The occluder.


def _card_corners(centres: np.ndarray, axes: np.ndarray, half: float) -> np.ndarray:
    """(N, 4, 3) corners, in order around it, of square cards of half width ``half`` [m] centred
    at ``centres`` (N, 3) [m] spanning ``axes`` (2, 3)."""
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    return centres[:, None, :] + half * (signs @ axes)[None]


def _shadows(camera: np.ndarray, corners: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
    """(N,) whether each sphere may lie in its card's shadow seen from ``camera`` [m]: False only
    where one of the four planes through the camera and a card edge separates it from the shadow.

    Args:
        camera: Camera position (3,) [m].
        corners: (N, 4, 3) card corners [m], in order around each card.
        centres: (N, 3) sphere centres [m].
        radius: Sphere radius [m].
    """
    rays = corners - camera
    normals = np.cross(rays, np.roll(rays, -1, axis=1))
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    inside = rays.mean(axis=1)
    normals *= -np.sign(np.einsum("nkd,nd->nk", normals, inside))[..., None]  # outward
    outside = np.einsum("nkd,nd->nk", normals, centres - camera)
    return ~np.any(outside > radius, axis=1)


def _plan_occluder(rng: np.random.Generator, rig: StereoRigSpec, tcp_path: np.ndarray, times: np.ndarray,
                   size: float, duration: float) -> tuple[_OccluderPlan, dict]:
    """The card's pass across one camera's line of sight to the hand, clear of the other's."""
    poses = rig.camera_poses()
    c = int(rng.integers(len(poses)))
    name, camera, _ = poses[c]
    other = poses[1 - c][1]
    t0, t1 = times[0], times[-1]
    t_cross = float(rng.uniform(t0 + OCCLUDER_WINDOW[0] * (t1 - t0), t0 + OCCLUDER_WINDOW[1] * (t1 - t0)))
    tcp = np.array([np.interp(t_cross, times, tcp_path[:, k]) for k in range(3)])
    distance = float(np.linalg.norm(camera - tcp))
    a = (camera - tcp) / distance  # line of sight, towards the camera
    baseline = other - camera
    b = baseline - (baseline @ a) * a  # the baseline across the line of sight
    b /= np.linalg.norm(b)
    m = np.cross(a, b)  # the image-vertical direction the card moves along
    R = np.stack([b, m, a], axis=1)  # card axes: width along b, height along m, thin along a
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.ravel())
    half = size / 2
    while half >= OCCLUDER_MIN_SIZE / 2:
        for f in np.arange(OCCLUDER_MIN_FRACTION, OCCLUDER_MAX_FRACTION + 1e-9, 0.02):
            # While the card's edge is within `reach` of the crossing it overlaps the markers' cone.
            reach = half + (1 - f) * MARKER_REACH
            plan = _OccluderPlan(tcp + f * distance * a, m, 2 * reach / duration, t_cross, quat)
            cards = _card_corners(plan.positions(times), np.stack([b, m]), half)
            if not _shadows(other, cards, tcp_path, MARKER_REACH + OCCLUDER_MARGIN).any():
                drawn = {"camera": name, "time_s": round(t_cross, 4), "fraction": round(float(f), 4),
                         "size_m": round(2 * half, 4), "duration_s": round(duration, 4),
                         "speed_m_s": round(plan.speed, 4), "crossing": np.round(plan.crossing, 5).tolist()}
                return plan, drawn
        half *= 0.8  # a narrower card
    raise SceneError(f"no occluder pass hides markers in camera {name!r} only: the rig's baseline is too "
                     "short for it; set the scene knob 'occluder' to 0")


def _add_occluder(root: mjcf.RootElement, plan: _OccluderPlan, size: float, rng: np.random.Generator) -> None:
    body = root.worldbody.add("body", name=OCCLUDER, mocap=True, pos=plan.position(-np.inf).tolist(),
                              quat=plan.quat.tolist())
    body.add("geom", name=OCCLUDER, type="box", size=[size / 2, size / 2, OCCLUDER_THICKNESS / 2],
             rgba=list(draw_colour(rng)), contype=0, conaffinity=0)
