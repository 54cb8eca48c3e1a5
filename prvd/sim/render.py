"""Offscreen rendering of the stereo views and of their per-pixel marker labels.

Rendering on Mesa's software rasteriser is bound by the thread that issues the OpenGL calls
(llvmpipe transforms the vertices there), so :class:`StereoRenderer` owns a thread of its
own: the caller's thread copies the simulation into per-camera scenes (``mjv_updateScene``,
a fraction of a millisecond) and goes on stepping the physics while the render thread draws
and reads back the previous frame. Every OpenGL context and call lives on that one thread.
Minified 2D textures (the scene dressing's) are sampled bilinearly without mipmaps, which
costs llvmpipe a fifth less on a lab frame and moves its pixels by hundredths of a level on
average (see :meth:`StereoRenderer._make_context`); a scene without textures renders as
MuJoCo draws it.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import mujoco
import numpy as np

from ..rig import Camera

# Sets of per-camera scenes in flight: one being drawn, one being filled, one spare.
SCENE_SLOTS = 3

Window = tuple[int, int, int, int]


class StereoRenderer:
    """Renders RGB views and marker label masks of named cameras.

    Each camera's scene is built once per request and drawn up to twice: in colour, and with
    MuJoCo's segmentation rendering, whose per-pixel segment ids become marker labels (0 for
    background, i for the i-th marker geom). It uses MuJoCo's low-level rendering API so that
    the segment ids are decoded with one table lookup. :meth:`request` returns at once with a
    future; :meth:`render` waits for it.

    Args:
        model: Compiled model (its lights, materials and shadow-map size as they should be
            rendered: the render context is made here).
        cameras: Names of the cameras to render.
        width: Image width in [px].
        height: Image height in [px].
        marker_geom_ids: Geom ids of the markers, in label order.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        cameras: Sequence[str],
        width: int,
        height: int,
        marker_geom_ids: Sequence[int],
    ):
        self.model = model
        self.cameras = list(cameras)
        self.width, self.height = width, height
        self._option = mujoco.MjvOption()
        self._viewport = mujoco.MjrRect(0, 0, width, height)
        self._cams = []
        for name in self.cameras:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = model.camera(name).id
            self._cams.append(cam)
        self._geom_label = np.zeros(model.ngeom, dtype=np.uint8)
        for label, gid in enumerate(marker_geom_ids, start=1):
            self._geom_label[gid] = label
        self._slots = [[mujoco.MjvScene(model, maxgeom=2000) for _ in self._cams] for _ in range(SCENE_SLOTS)]
        self._jobs: list[Future | None] = [None] * SCENE_SLOTS
        self._next = 0
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="prvd-render")
        self._thread.submit(self._make_context).result()

    def _make_context(self) -> None:  # on the render thread
        self._gl = mujoco.GLContext(self.width, self.height)
        self._gl.make_current()
        self._con = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        flat = [i for i in range(self.model.ntex) if self.model.tex_type[i] == mujoco.mjtTexture.mjTEXTURE_2D]
        if flat:
            from OpenGL import GL  # PyOpenGL, as MuJoCo's own GL contexts use it

            # Minified 2D textures are sampled bilinearly in the full-size texture, as magnified
            # ones are, rather than blended across two mipmap levels (MuJoCo's trilinear
            # default). On the first frames of three lab seeds the values move by 0.05-0.07
            # levels on average, 99 % of them by at most 2 (up to 16 on a few of the farthest
            # floor's grout lines, where the texture is minified most), and a lab stereo frame
            # costs 20.7 ms of CPU against 25.5 (23.2 with the nearest mipmap level),
            # interleaved in one run.
            for i in flat:
                GL.glBindTexture(GL.GL_TEXTURE_2D, int(self._con.texture[i]))
                GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR)
            GL.glBindTexture(GL.GL_TEXTURE_2D, 0)

    def request(
        self,
        data: mujoco.MjData,
        label_windows: Sequence[Window | None] | None = None,
        rgb: bool = True,
        labels: bool = True,
    ) -> Future:
        """Captures ``data`` now and renders it on the render thread.

        Args:
            data: Data after ``mj_forward``; it may change as soon as the call returns.
            label_windows: Per camera, a pixel box (x0, y0, x1, y1) (end exclusive) known to
                hold every marker's image: labels are rendered there only and are 0 outside.
                None, or a None entry, renders the labels of the whole frame.
            rgb: Render the colour views.
            labels: Render the label masks.

        Returns:
            A future of (rgbs, labels): per camera (H, W, 3) and (H, W) uint8 images, top row
            first (empty lists for what was not asked).
        """
        slot = self._next
        self._next = (slot + 1) % SCENE_SLOTS
        if self._jobs[slot] is not None:
            self._jobs[slot].result()  # its scenes are free again
        scenes = self._slots[slot]
        for cam, scn in zip(self._cams, scenes):
            mujoco.mjv_updateScene(self.model, data, self._option, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        windows = list(label_windows) if label_windows else [None] * len(self._cams)
        job = self._thread.submit(self._draw, scenes, windows, rgb, labels)
        self._jobs[slot] = job
        return job

    def render(
        self,
        data: mujoco.MjData,
        label_windows: Sequence[Window | None] | None = None,
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """(rgb (H, W, 3) uint8, labels (H, W) uint8) for each camera, top row first.

        Args:
            data: Data after ``mj_forward``.
            label_windows: As in :meth:`request`.
        """
        rgbs, labels = self.request(data, label_windows).result()
        return list(zip(rgbs, labels))

    def render_rgb(self, data: mujoco.MjData) -> list[np.ndarray]:
        """rgb (H, W, 3) uint8 of each camera, top row first (no labels)."""
        return self.request(data, None, labels=False).result()[0]

    def render_labels(
        self,
        data: mujoco.MjData,
        label_windows: Sequence[Window | None] | None = None,
    ) -> list[np.ndarray]:
        """labels (H, W) uint8 of each camera (no colour); ``label_windows`` as in :meth:`request`."""
        return self.request(data, label_windows, rgb=False).result()[1]

    # On the render thread.

    def _draw(self, scenes, windows, want_rgb: bool, want_labels: bool):
        rgbs, labelled = [], []
        for scn, window in zip(scenes, windows):
            flags = scn.flags
            if want_rgb:
                flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
                flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
                mujoco.mjr_render(self._viewport, scn, self._con)
                buf = np.empty((self.height, self.width, 3), np.uint8)
                mujoco.mjr_readPixels(buf, None, self._viewport, self._con)
                rgbs.append(buf[::-1].copy())  # OpenGL's first row is the bottom one
            if not want_labels:
                continue
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
            flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
            shadows = flags[mujoco.mjtRndFlag.mjRND_SHADOW]
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # labels need no shadow map
            if window is None:
                buf = np.empty((self.height, self.width, 3), np.uint8)
                mujoco.mjr_render(self._viewport, scn, self._con)
                mujoco.mjr_readPixels(buf, None, self._viewport, self._con)
                labels = self._decode(scn, buf[::-1])
            else:
                x0, y0, x1, y1 = window
                labels = np.zeros((self.height, self.width), np.uint8)
                if x1 > x0 and y1 > y0:
                    labels[y0:y1, x0:x1] = self._render_labels_window(scn, window)
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
            flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
            labelled.append(labels)
        return rgbs, labelled

    def _segment_labels(self, scn: mujoco.MjvScene) -> np.ndarray:
        """Label of every segment id in the scene (segment id 0 is background)."""
        lut = np.zeros(scn.ngeom + 2, dtype=np.uint8)
        geom = int(mujoco.mjtObj.mjOBJ_GEOM)
        for i in range(scn.ngeom):
            g = scn.geoms[i]
            if g.segid >= 0 and g.objtype == geom and 0 <= g.objid < len(self._geom_label):
                lut[g.segid + 1] = self._geom_label[g.objid]
        return lut

    def _decode(self, scn: mujoco.MjvScene, seg: np.ndarray) -> np.ndarray:
        lut = self._segment_labels(scn)
        if len(lut) <= 256:
            return lut[seg[..., 0]]
        # Segment ids spill into the green and blue channels.
        ids = seg[..., 0].astype(np.int64) | (seg[..., 1].astype(np.int64) << 8) \
            | (seg[..., 2].astype(np.int64) << 16)
        return lut[np.minimum(ids, len(lut) - 1)]

    def _render_labels_window(self, scn: mujoco.MjvScene, window: Window) -> np.ndarray:
        """Labels of the pixels [x0, x1) x [y0, y1) of the scene, top row first.

        The camera frustum is cut down to the window and drawn into a viewport of the
        window's size, so every pixel is sampled exactly where the full frame samples it.
        """
        x0, y0, x1, y1 = window
        w, h = x1 - x0, y1 - y0
        cams = [scn.camera[i] for i in range(2)]
        saved = [(c.frustum_center, c.frustum_width, c.frustum_bottom, c.frustum_top) for c in cams]
        for c, (centre, half_w, bottom, top) in zip(cams, saved):
            if half_w == 0.0:  # MuJoCo's "from the viewport's aspect ratio"
                half_w = 0.5 * (top - bottom) * self.width / self.height
            left, right = centre - half_w, centre + half_w
            # Pixel edges e in [0, W] map linearly to [left, right]; rows go top to bottom.
            lo = left + (right - left) * x0 / self.width
            hi = left + (right - left) * x1 / self.width
            c.frustum_center, c.frustum_width = 0.5 * (lo + hi), 0.5 * (hi - lo)
            c.frustum_top = top - (top - bottom) * y0 / self.height
            c.frustum_bottom = top - (top - bottom) * y1 / self.height
        rect = mujoco.MjrRect(0, 0, w, h)
        mujoco.mjr_render(rect, scn, self._con)
        buf = np.empty((h, w, 3), np.uint8)
        mujoco.mjr_readPixels(buf, None, rect, self._con)
        for c, (centre, half_w, bottom, top) in zip(cams, saved):
            c.frustum_center, c.frustum_width, c.frustum_bottom, c.frustum_top = centre, half_w, bottom, top
        return self._decode(scn, buf[::-1])

    def _free(self) -> None:
        self._con.free()
        self._gl.free()

    def close(self) -> None:
        """Waits for the renders in flight and frees the render context."""
        try:
            for job in self._jobs:
                if job is not None:
                    job.exception()
        finally:
            self._thread.submit(self._free).result()
            self._thread.shutdown(wait=True)


def sphere_image_axes(camera: Camera, centre: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes (a, b) in [px] of the images of spheres; see :func:`sphere_image_area`."""
    p = camera.to_camera(centre)
    d = np.linalg.norm(p, axis=-1)
    cos_theta = p[..., 2] / d
    sin_a = radius / d
    f = np.sqrt(camera.K[0, 0] * camera.K[1, 1])
    denom = cos_theta**2 - sin_a**2
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(denom > 0, f * sin_a * np.sqrt(1 - sin_a**2) / denom, np.nan)
        b = np.where(denom > 0, f * sin_a / np.sqrt(denom), np.nan)
    return a, b


def fully_visible(labels: np.ndarray, label: int, centre_px: np.ndarray, minor_px: float) -> bool:
    """Whether no occluder and no image edge cuts into the image of a marker.

    Every pixel whose centre lies within ``minor_px - 0.75`` of the projected centre (a disc
    inside the marker's elliptical image, clear of its anti-aliasing-free edge) must carry
    the marker's label, and the disc must lie inside the image.
    """
    h, w = labels.shape
    r = minor_px - 0.75
    if not np.isfinite(r) or r <= 0.5:
        return False
    u, v = centre_px
    if u - minor_px - 1 < 0 or v - minor_px - 1 < 0 or u + minor_px + 1 > w - 1 \
            or v + minor_px + 1 > h - 1:
        return False
    x0, x1 = int(np.ceil(u - r)), int(np.floor(u + r))
    y0, y1 = int(np.ceil(v - r)), int(np.floor(v + r))
    ys, xs = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
    inside = (xs - u) ** 2 + (ys - v) ** 2 <= r * r
    return bool(np.all(labels[y0 : y1 + 1, x0 : x1 + 1][inside] == label))


def sphere_image_area(camera: Camera, centre: np.ndarray, radius: float) -> np.ndarray:
    """Area in [px²] of the image of unoccluded spheres under an ideal pinhole camera.

    A sphere of radius r whose centre is at distance d and at angle θ off the optical axis
    projects to an ellipse with semi-axes a = f sinα cosα / (cos²θ − sin²α) and
    b = f sinα / √(cos²θ − sin²α), sin α = r / d (the image of its tangent cone).

    Args:
        camera: Camera (its distortion is ignored; prvd's synthetic cameras have none).
        centre: (..., 3) sphere centres in the world in [m].
        radius: Sphere radius in [m].
    """
    a, b = sphere_image_axes(camera, centre, radius)
    return np.pi * a * b
