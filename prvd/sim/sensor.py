"""The simulated camera: from rendered light to the 8-bit image a real camera would write.

MuJoCo's render is taken as the scene's sRGB-encoded radiance as an ideal camera sees it.
:class:`Sensor` turns it into a camera's output, in linear light (IEC 61966-2-1 transfer
function) and in this order, for each pixel and channel of linear value L:

1. lens: the image was rendered on a wider pinhole canvas and :class:`Lens` remaps it into
   the distorted image (OpenCV's model, the ``dist`` of ``rig.json``);
2. motion blur: renders at sub-frame instants across the exposure are averaged
   (:func:`subframe_offsets`);
3. vignetting, cos⁴-law shaped: ``V(ρ) = 1 / (1 + c ρ²)²`` with ρ the distance from the
   principal point over that of the corner and ``c = (1 - v)^(-1/2) - 1``, so a corner gets
   ``1 - v`` of the centre's light;
4. exposure: ``L · 2^EV``;
5. sensor and gain (when ``full_well_e`` > 0): the image keeps the brightness S = L · 2^EV
   that exposure gives it, and the analog gain G says how it got there: the pixel collected
   ``e = S · FW / G`` electrons (a higher gain, a shorter exposure or a smaller aperture:
   fewer electrons for the same image). Shot noise (Poisson, variance e) and read noise
   (σ_r) are drawn as one Gaussian of variance ``e + σ_r²`` (the normal limit of Poisson
   statistics, accurate above ~10 e⁻, which is every 8-bit level above the darkest few)
   and scaled back by ``G / FW``; the signal clips at 1 (the ADC's full scale, which the
   full well FW / G reaches first);
6. white balance: red and blue multiplied by their gains, clipped at 1;
7. quantisation: sRGB-encoded and rounded to 8 bits (through a 16-bit linear table);
8. compression: optionally a JPEG round trip at the given quality.

The predicted 8-bit standard deviation of a flat patch of signal S is therefore
``255 · d(sRGB)/dS · (G / FW) · sqrt(S · FW / G + σ_r²)`` (plus quantisation, 1/√12 DN).

Noise is drawn from a stream of the demo's seed per camera and frame (so frames can be
processed on any thread) by inverse-transform sampling of a 65536-entry normal table: the
PCG64 stream's raw 64-bit words, each cut into four uniform 16-bit indices, pick its
entries (the table's quantiles reach ±4.3 σ and its variance is exactly 1; these are the
indices ``Generator.integers(0, 65536, dtype=uint16)`` draws, without its bookkeeping). That
is six times faster than ``Generator.standard_normal``. The rest runs in OpenCV's kernels,
which release the GIL (two views develop at once on two cores), ``BLOCK_ROWS`` rows at a
time so that a block's passes stay in the core's cache: ``L += σ z`` in one pass, white
balance and scaling in another, then one gather that rounds, clips and encodes. The images
equal those of the whole-frame numpy passes this replaced (every value of a 640×480 lab and
hard frame, checked). Cost at 640×480 (one core, load ~7): about 1.5 ms per view without
noise, 6 ms with noise (10–13 ms before).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import cv2
import numpy as np
from scipy.special import ndtri

from ..rig import Camera
from .conditions import CameraConditions, ConditionsError

_NOISE_STREAM = 0x6E6F6973  # "nois"
# The knobs of the camera that act on the light after the lens and the exposure's blur.
SENSOR_KNOBS = ("exposure_ev", "gain", "full_well_e", "read_noise_e", "wb_red", "wb_blue", "vignetting",
                "jpeg_quality")
CANVAS_MARGIN = 1.5  # [px] of canvas beyond the farthest sample, for bilinear interpolation
# Rows of a frame developed at a time: a 640 px block's float32 scratch (240 KB an array) stays
# in a core's L2 cache; whole-frame passes took 1.7 times as long (10 against 5.8 ms a view).
BLOCK_ROWS = 32


def _srgb_decode(v: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 transfer function: sRGB-encoded values in [0, 1] to linear light."""
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _srgb_encode(lin: np.ndarray) -> np.ndarray:
    """Linear light in [0, 1] to sRGB-encoded values in [0, 1]."""
    return np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055)


# 8-bit sRGB to linear light, and a 16-bit linear grid to rounded 8-bit sRGB.
SRGB_TO_LINEAR = _srgb_decode(np.arange(256) / 255.0).astype(np.float32)
_LINEAR_LEVELS = 65535
_LINEAR_TO_SRGB8 = np.round(255.0 * _srgb_encode(np.arange(_LINEAR_LEVELS + 1) / _LINEAR_LEVELS)) \
    .astype(np.uint8)
# The same at half steps of the grid: entry j is the level of grid point (j + 1) // 2, so that
# truncating 2 x to an index (one conversion, which the gather needs anyway) rounds x half up.
_HALF_STEP_TO_SRGB8 = _LINEAR_TO_SRGB8[(np.arange(2 * _LINEAR_LEVELS + 1) + 1) // 2]
# Normal quantiles at the centres of 65536 equal-probability cells, scaled to unit variance.
_NORMAL = ndtri((np.arange(65536) + 0.5) / 65536)
_NORMAL = (_NORMAL / _NORMAL.std()).astype(np.float32)


def srgb_slope(value_8bit: float) -> float:
    """d(sRGB 8-bit)/d(linear) at an 8-bit level [DN per unit of linear light]."""
    lin = float(_srgb_decode(np.array(value_8bit / 255.0)))
    if lin <= 0.0031308:
        return 255.0 * 12.92
    return 255.0 * 1.055 / 2.4 * lin ** (1 / 2.4 - 1)


def to_linear(rgb: np.ndarray) -> np.ndarray:
    """8-bit sRGB image to float32 linear light."""
    return cv2.LUT(rgb, SRGB_TO_LINEAR)


def to_srgb8(linear: np.ndarray, gains: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> np.ndarray:
    """Linear light (H, W, 3), times per-channel ``gains`` and clipped to [0, 1], to a rounded
    8-bit sRGB image; ``linear`` is overwritten.

    One OpenCV pass scales each channel to half steps of the 16-bit grid; their truncation to
    indices and a clipped table lookup round to the grid (half up), clip to [0, 1] and encode.
    """
    cv2.multiply(linear, tuple(2.0 * _LINEAR_LEVELS * float(g) for g in gains) + (0.0,), dst=linear)
    return np.take(_HALF_STEP_TO_SRGB8, linear.astype(np.intp), mode="clip")


def vignetting_map(width: int, height: int, principal_point: tuple[float, float],
                   vignetting: float) -> np.ndarray:
    """(H, W) float32 fraction of the centre's light each pixel receives (see the module)."""
    cx, cy = principal_point
    corner2 = max((x - cx) ** 2 + (y - cy) ** 2 for x in (0, width - 1) for y in (0, height - 1))
    c = (1.0 - vignetting) ** -0.5 - 1.0
    ys, xs = np.mgrid[0:height, 0:width]
    rho2 = ((xs - cx) ** 2 + (ys - cy) ** 2) / corner2
    return (1.0 / (1.0 + c * rho2) ** 2).astype(np.float32)


def subframe_offsets(shutter_deg: float, samples: int, fps: float, dt: float) -> np.ndarray:
    """Physics steps, relative to a frame's instant, at which its exposure is sampled.

    The exposure lasts ``shutter_deg / 360 / fps`` and is centred on the frame's instant; it
    is sampled at the centres of ``samples`` equal parts, each rounded to the nearest step of
    the physics (a step sampled twice weighs twice).

    Args:
        shutter_deg: Shutter angle in [deg]; 0 gives the instant alone.
        samples: Number of renders averaged.
        fps: Frame rate in [Hz].
        dt: Physics timestep in [s].

    Returns:
        (S,) int offsets in steps, symmetric about 0.
    """
    exposure = shutter_deg / 360.0 / fps
    if exposure <= 0.0:
        return np.zeros(1, dtype=int)
    centres = ((np.arange(samples) + 0.5) / samples - 0.5) * exposure / dt
    return (np.sign(centres) * np.floor(np.abs(centres) + 0.5)).astype(int)


class Sensor:
    """The camera model of :mod:`prvd.sim.sensor` for one camera of a demo.

    Args:
        camera: Drawn camera conditions (numbers, no ranges).
        width: Image width in [px].
        height: Image height in [px].
        principal_point: (cx, cy) in [px], the centre of the vignetting.
        seed: The demo's seed.
        index: The camera's index in the rig (its own noise stream).
    """

    def __init__(self, camera: CameraConditions, width: int, height: int,
                 principal_point: tuple[float, float], seed: int, index: int):
        self.camera = camera
        self.seed, self.index = int(seed), int(index)
        self.exposure = 2.0 ** camera.exposure_ev
        # Vignetting and exposure, per channel (a full array multiplies three times faster than
        # a broadcast one).
        self.light = (np.repeat(vignetting_map(width, height, principal_point, camera.vignetting)[..., None]
                                * np.float32(self.exposure), 3, axis=2)
                      if camera.vignetting > 0 else None)
        self.wb = (float(camera.wb_red), 1.0, float(camera.wb_blue))
        self._read_variance: np.ndarray | None = None
        # Whether the camera changes the light it is given (lens and blur act before it).
        self.changes_light = any(getattr(camera, n) != d for n, (_, d) in camera.knobs().items()
                                 if n in SENSOR_KNOBS)

    def noise_sigma(self, signal: np.ndarray | float) -> np.ndarray | float:
        """Standard deviation of the sensor noise, in units of full scale, of a pixel whose
        signal (linear, after vignetting and exposure) is ``signal``: the pixel collects
        ``signal · FW / G`` electrons, and the gain G scales them back to the signal."""
        fw, g = self.camera.full_well_e, self.camera.gain
        return np.sqrt(np.maximum(signal, 0.0) * (g / fw) + (g * self.camera.read_noise_e / fw) ** 2)

    def noise_indices(self, frame: int, shape: tuple[int, ...]) -> np.ndarray:
        """Uniform uint16 indices into the normal table, of ``shape``, for frame ``frame`` of
        this camera: the same for the same seed, camera and frame (see the module)."""
        n = math.prod(shape)
        words = np.random.PCG64([self.seed, _NOISE_STREAM, self.index, int(frame)]).random_raw(-(-n // 4))
        return words.view(np.uint16)[:n].reshape(shape)

    def normal(self, frame: int, shape: tuple[int, ...]) -> np.ndarray:
        """Standard normal float32 draws of ``shape`` for frame ``frame`` of this camera."""
        return np.take(_NORMAL, self.noise_indices(frame, shape))

    def capture(self, linear: np.ndarray, frame: int) -> np.ndarray:
        """The camera's 8-bit sRGB image of ``linear`` light (H, W, 3) float32 at frame ``frame``.

        ``linear`` is overwritten. The frame is developed ``BLOCK_ROWS`` rows at a time, so
        each block's passes run in the core's cache.
        """
        cam = self.camera
        h = linear.shape[0]
        rgb = np.empty(linear.shape, np.uint8)
        noisy = cam.full_well_e > 0
        index = self.noise_indices(frame, linear.shape) if noisy else None
        block = (min(BLOCK_ROWS, h),) + linear.shape[1:]
        sigma, z = np.empty(block, np.float32), np.empty(block, np.float32)
        if noisy and (self._read_variance is None or self._read_variance.shape != block):
            fw, g = cam.full_well_e, cam.gain
            self._read_variance = np.full(block, (g * cam.read_noise_e / fw) ** 2, np.float32)
        for r0 in range(0, h, BLOCK_ROWS):
            r1 = min(h, r0 + BLOCK_ROWS)
            light, n = linear[r0:r1], r1 - r0
            if self.light is not None:
                np.multiply(light, self.light[r0:r1], out=light)
            elif self.exposure != 1.0:
                np.multiply(light, np.float32(self.exposure), out=light)
            if noisy:
                cv2.scaleAdd(light, cam.gain / cam.full_well_e, self._read_variance[:n], dst=sigma[:n])
                cv2.sqrt(sigma[:n], sigma[:n])
                np.take(_NORMAL, index[r0:r1], out=z[:n])
                cv2.accumulateProduct(sigma[:n], z[:n], light)  # L += σ z
            if min(self.wb) < 1.0:
                # The raw signal clips at full scale before white balance (a gain >= 1 clips it
                # in the encoding anyway).
                np.minimum(light, np.float32(1.0), out=light)
            rgb[r0:r1] = to_srgb8(light, self.wb)  # white balance, clipping and encoding
        if cam.jpeg_quality > 0:
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, int(cam.jpeg_quality)])
            if not ok:
                raise ConditionsError("OpenCV could not JPEG-encode a frame (camera.jpeg_quality)")
            rgb = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return rgb


def undistorted_rays(K: np.ndarray, dist: np.ndarray, width: int, height: int,
                     pixels: np.ndarray) -> np.ndarray:
    """Normalised undistorted coordinates (..., 2) of a grid of distorted pixels (R, C, 2) [px].

    Raises:
        ConditionsError: The pixels are not square, or the distortion folds the grid over: a
            pixel has no ray that projects back onto it, or neighbouring pixels' rays are out
            of order (the distortion is not invertible out to the image's edges).
    """
    K = np.asarray(K, float)
    if K[0, 1] != 0.0 or K[0, 0] != K[1, 1]:
        raise ConditionsError("lens distortion needs square pixels without skew (fx = fy)")
    probe = Camera("lens", width, height, K, np.asarray(dist, float), np.eye(3), np.zeros(3))
    xy = probe.undistort_pixels(pixels)
    rays = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    with np.errstate(invalid="ignore"):
        error = np.abs(probe.project(rays) - pixels).max()
        ordered = (np.diff(xy[..., 0], axis=-1) > 0).all() and (np.diff(xy[..., 1], axis=-2) > 0).all()
    if not np.isfinite(error) or error > 1e-6 or not ordered:
        k = ", ".join(f"{n} = {c:g}" for n, c in zip(("k1", "k2", "p1", "p2", "k3"), np.ravel(dist)))
        raise ConditionsError(f"camera distortion ({k}) folds the {width}x{height} image over (it is not "
                              "invertible out to the corners); use smaller coefficients")
    return xy


def check_lens(camera: CameraConditions, K: np.ndarray, width: int, height: int) -> None:
    """Checks that every distortion the camera's ranges can draw is invertible on the image.

    The edges of the image are tested at every corner of the box of coefficient ranges (the
    radial slope is linear in the coefficients, so it is lowest at one of them).

    Raises:
        ConditionsError: Some drawable distortion folds the image over.
    """
    if not camera.has_distortion:
        return
    names = ("k1", "k2", "p1", "p2", "k3")
    u, v = np.arange(width, dtype=float), np.arange(height, dtype=float)
    rows = [np.stack([u, np.full_like(u, y)], axis=-1)[None] for y in (0.0, height - 1.0)]
    cols = [np.stack([np.full_like(v, x), v], axis=-1)[:, None] for x in (0.0, width - 1.0)]
    for corner in itertools.product(*(sorted(set(camera.extremes(n))) for n in names)):
        for edge in rows + cols:
            undistorted_rays(K, np.array(corner), width, height, edge)


class Lens:
    """A distorting lens, rendered: a wider pinhole canvas remapped into the distorted image.

    Each pixel (u, v) of the distorted image sees the ray of its undistorted normalised
    coordinates (x, y) (``Camera.undistort_pixels``); the canvas is a pinhole image with the
    same focal length and its principal point at its centre (MuJoCo's symmetric frustum),
    just large enough to hold every such ray, so the distorted pixel samples the canvas at
    (f x + c'x, f y + c'y): bilinearly for light. Labels are exact: a pixel inside a region of
    one label on the canvas takes it, and a pixel on an edge takes the label of the surface its
    own ray meets (:meth:`warp_labels`); nearest-neighbour sampling of the canvas would shift a
    marker's mask by up to half a pixel where the map's fraction is locally constant.
    ``Camera.project`` with ``dist`` then maps a world point exactly to where its image lands.

    Args:
        K: (3, 3) intrinsics of the distorted image in [px] (square pixels, no skew).
        dist: (5,) OpenCV distortion coefficients (k1, k2, p1, p2, k3).
        width: Distorted image width in [px].
        height: Distorted image height in [px].

    Raises:
        ConditionsError: The distortion folds the image over (not invertible on it).
    """

    def __init__(self, K: np.ndarray, dist: np.ndarray, width: int, height: int):
        K = np.asarray(K, float)
        self.width, self.height, self.dist = width, height, np.asarray(dist, float)
        self.f = float(K[0, 0])
        ys, xs = np.mgrid[0:height, 0:width].astype(float)
        xy = undistorted_rays(K, self.dist, width, height, np.stack([xs, ys], axis=-1))
        half_x = np.abs(xy[..., 0]).max() * self.f + CANVAS_MARGIN
        half_y = np.abs(xy[..., 1]).max() * self.f + CANVAS_MARGIN
        self.canvas_width = int(math.ceil(2.0 * half_x)) + 1
        self.canvas_height = int(math.ceil(2.0 * half_y)) + 1
        ccx, ccy = (self.canvas_width - 1) / 2.0, (self.canvas_height - 1) / 2.0
        self.canvas_K = np.array([[self.f, 0.0, ccx], [0.0, self.f, ccy], [0.0, 0.0, 1.0]])
        # Where each distorted pixel's centre lies on the canvas [canvas px].
        self.map_x = self.f * xy[..., 0] + ccx
        self.map_y = self.f * xy[..., 1] + ccy
        # Float maps sample at the exact points (fixed-point CV_16SC2 maps round them to 1/32 px,
        # moving a sharp edge's light by up to 0.024 of full scale) and remap a 640x480 view
        # faster: 1.9 against 2.3 ms, interleaved on one core.
        self._maps = (self.map_x.astype(np.float32), self.map_y.astype(np.float32))

    @property
    def canvas_fovy_deg(self) -> float:
        """Vertical field of view in [deg] of the canvas camera (the focal length kept)."""
        return math.degrees(2.0 * math.atan(0.5 * self.canvas_height / self.f))

    def canvas_camera(self, camera: Camera) -> Camera:
        """The pinhole camera of the canvas at the pose of ``camera``."""
        return Camera(camera.name, self.canvas_width, self.canvas_height, self.canvas_K, np.zeros(5),
                      camera.R, camera.t)

    def warp(self, canvas: np.ndarray) -> np.ndarray:
        """Canvas light (Hc, Wc, 3) float32 to the distorted image (H, W, 3), bilinearly."""
        return cv2.remap(canvas, self._maps[0], self._maps[1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    def canvas_window(self, window: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
        """The canvas pixel box (end exclusive) holding the canvas pixels round every point the
        distorted image's pixels in ``window`` (x0, y0, x1, y1) look at."""
        x0, y0, x1, y1 = window
        if x1 <= x0 or y1 <= y0:
            return (0, 0, 0, 0)
        mx, my = self.map_x[y0:y1, x0:x1], self.map_y[y0:y1, x0:x1]
        cx0 = int(np.clip(np.floor(mx.min()), 0, self.canvas_width))
        cy0 = int(np.clip(np.floor(my.min()), 0, self.canvas_height))
        cx1 = int(np.clip(np.floor(mx.max()) + 2, 0, self.canvas_width))
        cy1 = int(np.clip(np.floor(my.max()) + 2, 0, self.canvas_height))
        return (cx0, cy0, max(cx0, cx1), max(cy0, cy1))

    def warp_labels(self, canvas: np.ndarray, window: tuple[int, int, int, int],
                    cast: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """Labels (H, W) of the distorted image, in ``window`` (0 elsewhere), from the canvas's.

        A pixel whose canvas point has the same label at the four canvas pixels round it takes
        that label (a marker's edge, curving at a radius of several pixels, can cut into such a
        cell by a few hundredths of a pixel at most); every other pixel, on an edge, takes the
        label of what ``cast`` finds along its own ray.

        Args:
            canvas: (Hc, Wc) canvas labels, rendered at least in :meth:`canvas_window` of
                ``window``.
            window: The box (x0, y0, x1, y1) of the distorted image to label.
            cast: Labels (N,) of the first surface along N rays (N, 3), in the camera frame.
        """
        out = np.zeros((self.height, self.width), np.uint8)
        x0, y0, x1, y1 = window
        if x1 <= x0 or y1 <= y0:
            return out
        mx, my = self.map_x[y0:y1, x0:x1], self.map_y[y0:y1, x0:x1]
        ix = np.clip(np.floor(mx).astype(np.int64), 0, self.canvas_width - 2)
        iy = np.clip(np.floor(my).astype(np.int64), 0, self.canvas_height - 2)
        corners = [canvas[iy, ix], canvas[iy, ix + 1], canvas[iy + 1, ix], canvas[iy + 1, ix + 1]]
        block = corners[0].copy()
        edge = (corners[1] != block) | (corners[2] != block) | (corners[3] != block)
        if edge.any():
            ccx, ccy = self.canvas_K[0, 2], self.canvas_K[1, 2]
            rays = np.stack([(mx[edge] - ccx) / self.f, (my[edge] - ccy) / self.f,
                             np.ones(int(edge.sum()))], axis=-1)
            block[edge] = cast(rays)
        out[y0:y1, x0:x1] = block
        return out
