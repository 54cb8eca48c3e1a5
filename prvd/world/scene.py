"""Composing a task's world from the MJCF pieces in ``scenes/`` with dm_control's ``mjcf``.

The world is the workcell (table, floor, lights), the task's objects and its target pads.
Whoever acts in it adds itself on top: the demonstrator (``prvd.sim``) adds the gloved hand
and the stereo rig's cameras, the robot (``prvd.robot``) adds an arm. Neither knows the other.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from ..errors import SceneError
from ..geometry import yaw_quaternion


def scenes_dir() -> Path:
    """The folder of MJCF scene pieces (``$PRVD_SCENES`` overrides the repository's)."""
    env = os.environ.get("PRVD_SCENES")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "scenes"
    if not (path / "workcell" / "workcell.xml").is_file():
        raise SceneError(f"no prvd scenes folder at {path} (set PRVD_SCENES to one)")
    return path


@dataclass(frozen=True)
class ObjectPlacement:
    """An object of a task's world.

    Attributes:
        name: Name of the object in the scene (its frame body is ``<name>/``, its geometry
            on the child body ``<name>/block``).
        model: Model file under ``scenes/objects/`` without ``.xml``.
        pos: Position of the object's frame in the world in [m].
        yaw: Rotation about the world z axis in [rad].
        size: Full size (3,) in [m] of the object's box, replacing the model's; None keeps the
            model's. Only for models made of one box geom (``block``, ``base_block``); the mass
            scales with the volume, so the density stays the model's.
        rgba: Colour (r, g, b, a) in [0, 1] of every material and geom of the object, replacing
            the model's; None keeps the model's.
    """

    name: str
    model: str
    pos: tuple[float, float, float]
    yaw: float = 0.0
    size: tuple[float, float, float] | None = None
    rgba: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.size is not None and (len(self.size) != 3 or not all(np.isfinite(self.size))
                                      or min(self.size) <= 0):
            raise SceneError(f"object {self.name!r}: size must be 3 positive lengths in [m], got {self.size}")
        if self.rgba is not None and (len(self.rgba) != 4 or not all(0.0 <= c <= 1.0 for c in self.rgba)):
            raise SceneError(f"object {self.name!r}: rgba must be 4 numbers in [0, 1], got {self.rgba}")


def _override_object(child: mjcf.RootElement, obj: ObjectPlacement) -> None:
    """Applies ``obj``'s size and colour overrides to its freshly parsed model."""
    geoms = child.find_all("geom")
    if obj.size is not None:
        if len(geoms) != 1 or (geoms[0].type or "sphere") != "box":
            raise SceneError(f"object {obj.name!r}: a size override needs a model made of one box geom; "
                             f"{obj.model!r} has {len(geoms)} geoms")
        geom = geoms[0]
        old = np.asarray(geom.size, float)
        new = np.asarray(obj.size, float) / 2.0
        geom.size = new.tolist()
        if geom.mass is not None:
            geom.mass = float(geom.mass) * float(np.prod(new / old))
    if obj.rgba is not None:
        for material in child.asset.find_all("material"):
            material.rgba = list(obj.rgba)
        for geom in geoms:
            if geom.material is None:
                geom.rgba = list(obj.rgba)


def compose_world(
    objects: Sequence[ObjectPlacement] = (),
    targets: Sequence[tuple[str, tuple[float, float, float]]] = (),
    offscreen: tuple[int, int] = (640, 480),
) -> mjcf.RootElement:
    """Builds the MJCF of a world: the workcell, the objects on free joints, the target pads.

    Args:
        objects: The objects, each on a free joint.
        targets: Target pads drawn on the table: (name, position [m]).
        offscreen: Size (width, height) in [px] of the offscreen buffer, at least the largest
            image any camera added later renders.
    """
    root_dir = scenes_dir()
    root = mjcf.from_path(str(root_dir / "workcell" / "workcell.xml"))
    root.model = "prvd_scene"
    glob = root.visual.get_children("global")
    glob.offwidth = max(int(offscreen[0]), 64)
    glob.offheight = max(int(offscreen[1]), 64)

    for obj in objects:
        path = root_dir / "objects" / f"{obj.model}.xml"
        if not path.is_file():
            available = sorted(p.stem for p in (root_dir / "objects").glob("*.xml"))
            raise SceneError(f"no object model {obj.model!r}; available: {', '.join(available)}")
        child = mjcf.from_path(str(path))
        child.model = obj.name
        _override_object(child, obj)
        frame = root.worldbody.attach(child)
        frame.pos = list(obj.pos)
        frame.quat = yaw_quaternion(obj.yaw).tolist()
        # Free joints belong on children of the world: the attachment frame is one.
        frame.add("freejoint", name="free")
    for name, pos in targets:
        pad = mjcf.from_path(str(root_dir / "objects" / "target_pad.xml"))
        pad.model = name
        frame = root.worldbody.attach(pad)
        frame.pos = list(pos)
    return root


def add_view_camera(
    worldbody, name: str, eye: Sequence[float], target: Sequence[float], fovy_deg: float
) -> None:
    """Adds a camera at ``eye`` [m] looking at ``target`` [m] with a horizontal x axis.

    Args:
        worldbody: The ``mjcf`` worldbody element.
        name: Camera name.
        eye: Optical centre in the world [m].
        target: World point on the optical axis [m].
        fovy_deg: Vertical field of view in [deg].
    """
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    forward = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:
        raise SceneError(f"camera {name!r} looks straight up or down; give it a horizontal tilt")
    x /= np.linalg.norm(x)
    # MuJoCo cameras look along their -z with y up.
    y = np.cross(-forward, x)
    worldbody.add("camera", name=name, pos=eye.tolist(), xyaxes=np.concatenate([x, y]).tolist(),
                  fovy=fovy_deg)


def compile_model(root: mjcf.RootElement) -> mujoco.MjModel:
    """Compiles an ``mjcf`` root with MuJoCo's own compiler."""
    try:
        return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    except ValueError as exc:
        raise SceneError(f"scene {root.model!r} does not compile: {exc}") from exc

