"""The virtual stereo rig: its parameters, its MuJoCo cameras and their exact calibration."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import SceneError
from ..rig import Camera, StereoRig, intrinsics_from_fovy


@dataclass(frozen=True)
class StereoRigSpec:
    """Parameters of a two-camera rig.

    The rig frame sits at ``centre`` and looks at ``target``; its x axis is horizontal.
    The left camera is at ``centre - baseline/2 · x``, the right one at ``+ baseline/2 · x``,
    each turned inwards by half the vergence.

    Attributes:
        width: Image width in [px].
        height: Image height in [px].
        fovy_deg: Vertical field of view in [deg].
        baseline: Distance between the optical centres in [m].
        vergence_deg: Angle between the two optical axes in [deg]; None converges them on
            ``target``, 0 makes them parallel.
        centre: Midpoint of the optical centres in the world frame [m].
        target: World point the rig looks at [m].
        names: Names of the left and right cameras.
    """

    width: int = 640
    height: int = 480
    fovy_deg: float = 48.0
    baseline: float = 0.12
    vergence_deg: float | None = None
    centre: tuple[float, float, float] = (-0.35, 0.45, 0.85)
    target: tuple[float, float, float] = (0.0, -0.02, 0.06)
    names: tuple[str, str] = ("left", "right")

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise SceneError(f"rig resolution must be at least 16x16 px, got {self.width}x{self.height}")
        if not 1.0 <= self.fovy_deg <= 170.0:
            raise SceneError(f"fovy_deg must be in [1, 170] deg, got {self.fovy_deg}")
        if not self.baseline > 0:
            raise SceneError(f"baseline must be positive in [m], got {self.baseline}")
        if self.vergence_deg is not None and not 0.0 <= self.vergence_deg < 90.0:
            raise SceneError(f"vergence_deg must be in [0, 90) deg, got {self.vergence_deg}")
        if len(self.names) != 2 or self.names[0] == self.names[1]:
            raise SceneError(f"a stereo rig needs two distinct camera names, got {self.names}")

    def camera_poses(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(name, position [m], R world-to-camera in OpenCV axes) of both cameras."""
        centre, target = np.asarray(self.centre, float), np.asarray(self.target, float)
        forward = target - centre
        distance = float(np.linalg.norm(forward))
        forward /= distance
        right = np.cross(forward, [0.0, 0.0, 1.0])
        if np.linalg.norm(right) < 1e-9:
            raise SceneError("the rig looks straight up or down; give it a horizontal tilt")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        if self.vergence_deg is None:
            half = math.atan2(self.baseline / 2.0, distance)
        else:
            half = math.radians(self.vergence_deg) / 2.0
        poses = []
        for name, side in zip(self.names, (-1.0, 1.0)):
            position = centre + side * self.baseline / 2.0 * right
            # Toe in: each optical axis turns about the rig's down axis towards the other camera.
            z = math.cos(half) * forward - side * math.sin(half) * right
            x = np.cross(down, z)
            x /= np.linalg.norm(x)
            y = np.cross(z, x)
            poses.append((name, position, np.stack([x, y, z])))
        return poses


def add_rig_cameras(worldbody, spec: StereoRigSpec) -> None:
    """Adds the rig's cameras to an ``mjcf`` worldbody element."""
    for name, position, R in spec.camera_poses():
        # MuJoCo cameras look along their -z with y up: flip OpenCV's y and z.
        x_axis, y_axis = R[0], -R[1]
        worldbody.add(
            "camera",
            name=name,
            pos=position.tolist(),
            xyaxes=np.concatenate([x_axis, y_axis]).tolist(),
            fovy=spec.fovy_deg,
            resolution=[spec.width, spec.height],
        )


def camera_from_model(
    model: mujoco.MjModel, data: mujoco.MjData, name: str, width: int, height: int, *,
    fovy_deg: float | None = None, dist: np.ndarray | None = None,
) -> Camera:
    """The exact OpenCV calibration of a MuJoCo camera as it is rendered.

    MuJoCo renders a symmetric frustum with square pixels: fy follows from fovy and the
    principal point is the image centre. Its camera frame looks along -z with y up, which
    OpenCV's frame (z forward, y down) turns about x by pi.

    Args:
        model: Compiled model.
        data: Data after at least ``mj_kinematics`` (camera poses are read from it).
        name: Camera name in the model.
        width: Rendered width in [px].
        height: Rendered height in [px].
        fovy_deg: Vertical field of view in [deg] of the image, when it is not the MuJoCo
            camera's own (a distorted image remapped from a wider pinhole render,
            :class:`prvd.sim.sensor.Lens`).
        dist: (5,) OpenCV distortion coefficients of that image; zeros when None.
    """
    cam = model.camera(name)
    if cam.fovy[0] <= 0:
        raise SceneError(f"camera {name!r} has no field of view")
    xmat = data.cam(name).xmat.reshape(3, 3)  # columns: camera axes in the world frame
    R = np.stack([xmat[:, 0], -xmat[:, 1], -xmat[:, 2]])
    t = -R @ data.cam(name).xpos
    K = intrinsics_from_fovy(float(cam.fovy[0]) if fovy_deg is None else fovy_deg, width, height)
    return Camera(name=name, width=width, height=height, K=K,
                  dist=np.zeros(5) if dist is None else np.asarray(dist, float), R=R, t=t)


def rig_from_model(
    model: mujoco.MjModel, data: mujoco.MjData, names, width: int, height: int, *,
    fovy_deg: float | None = None, dist: np.ndarray | None = None,
) -> StereoRig:
    """The calibrated :class:`StereoRig` of the named MuJoCo cameras (see
    :func:`camera_from_model` for ``fovy_deg`` and ``dist``)."""
    return StereoRig(tuple(camera_from_model(model, data, n, width, height, fovy_deg=fovy_deg, dist=dist)
                           for n in names))
