"""An arm in a task's world: the scene it executes in, and the model its IK plans with.

The world (:mod:`prvd.world`) gives the workcell, the task's objects and where the arm
stands; this module attaches the arm. The robot knows no cameras and no demonstrator: an
execution is filmed from the world's fixed view camera.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
from dm_control import mjcf

from ..geometry import yaw_quaternion
from ..world import RobotBase, TaskLayout, add_view_camera, as_base, compile_model, compose_world, get_task
from ..world.workcell import TABLETOP_GEOM, VIEW_CAMERA, VIEW_EYE, VIEW_FOVY_DEG, VIEW_TARGET, tabletop
from .arm import Arm, arm_mjcf, arm_spec


class RobotScene(NamedTuple):
    """A compiled workcell with an arm: ``model``, ``data``, the ``arm`` handle, the task's
    ``layout`` and the arm's ``base``."""

    model: mujoco.MjModel
    data: mujoco.MjData
    arm: Arm
    layout: TaskLayout
    base: RobotBase


def attach_arm(root: mjcf.RootElement, robot: str, base: RobotBase) -> None:
    """Attaches ``robot``'s MJCF (arm and gripper) to ``root`` at ``base``."""
    frame = root.worldbody.attach(arm_mjcf(robot))
    frame.pos = list(base.position)
    frame.quat = yaw_quaternion(base.yaw).tolist()


def build_scene(
    robot: str,
    task: str,
    base: RobotBase | tuple | None = None,
    image_size: tuple[int, int] = (320, 240),
    layout: TaskLayout | None = None,
) -> RobotScene:
    """``task``'s world with ``robot`` standing at ``base`` (its default placement when None).

    Args:
        robot: "ur5e" or "puma560".
        task: A task of :data:`prvd.world.TASKS`.
        base: Where the arm stands.
        image_size: (width, height) [px] the world's view camera ``view`` can render at.
        layout: Where the task's objects stand; the task's nominal layout when None.
    """
    arm_spec(robot)
    base = as_base(base, robot)
    task_spec = get_task(task)
    layout = layout or task_spec.layout(None)
    root = compose_world(layout.objects, layout.targets, offscreen=image_size)
    add_view_camera(root.worldbody, VIEW_CAMERA, VIEW_EYE, VIEW_TARGET, VIEW_FOVY_DEG)
    attach_arm(root, robot, base)
    model = compile_model(root)
    data = mujoco.MjData(model)
    return RobotScene(model, data, Arm(model, data, prefix=f"{robot}/"), layout, base)


def ik_model(robot: str, base: RobotBase | tuple | None = None) -> tuple[mujoco.MjModel, Arm]:
    """The arm and the table at the same base: IK works on the arm's joints only, with the
    workcell's table top as an obstacle."""
    top = tabletop()
    root = mjcf.RootElement(model=f"{robot}_ik")
    root.compiler.autolimits = True
    root.worldbody.add("geom", name=TABLETOP_GEOM, type="box", pos=list(top.pos), size=list(top.size))
    attach_arm(root, robot, as_base(base, robot))
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    return model, Arm(model, mujoco.MjData(model), prefix=f"{robot}/")
