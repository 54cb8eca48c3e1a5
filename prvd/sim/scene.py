"""The demonstration scene: the task's world (:mod:`prvd.world`) with the gloved hand and
the stereo rig's cameras added."""

from __future__ import annotations

from dm_control import mjcf

from ..world import TaskLayout, compose_world, scenes_dir
from .stereo import StereoRigSpec, add_rig_cameras

HAND_PREFIX = "hand/"
HAND_TARGET = "hand_target"
HAND_START = (0.0, -0.3, 0.2)  # [m] where the hand's frame is placed before the script moves it


def compose_demo_scene(
    layout: TaskLayout | None,
    rig: StereoRigSpec,
    hand_pos: tuple[float, float, float] = HAND_START,
) -> mjcf.RootElement:
    """Builds the MJCF of a demonstration: the world of ``layout`` (the bare workcell when
    None), the gloved hand driven through a mocap weld, and the rig's cameras.

    Args:
        layout: The task's layout.
        rig: The stereo rig; its resolution sets the offscreen buffer.
        hand_pos: Where the hand's frame starts [m].
    """
    root = compose_world(layout.objects if layout else (), layout.targets if layout else (),
                         offscreen=(rig.width, rig.height))
    hand = mjcf.from_path(str(scenes_dir() / "hand" / "hand.xml"))
    hand.model = HAND_PREFIX.rstrip("/")
    frame = root.worldbody.attach(hand)
    frame.pos = list(hand_pos)
    frame.add("freejoint", name="free")
    # The wrist follows a mocap target through a stiff weld. A teleported mocap body has no
    # velocity, so friction could not carry a held object; a simulated palm dragged by the
    # weld does, and its fingers hold the object by contact and friction alone.
    target = root.worldbody.add("body", name=HAND_TARGET, mocap="true", pos=list(hand_pos))
    target.add("site", name=HAND_TARGET, size=[0.004], group=4)
    root.equality.add(
        "weld", name="hand_drive", body1=HAND_TARGET, body2=hand.find("body", "palm"),
        solref=[0.004, 1.0], solimp=[0.99, 0.999, 0.001],
    )

    add_rig_cameras(root.worldbody, rig)
    return root
