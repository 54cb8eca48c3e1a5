"""The demonstration scene: the task's world (:mod:`prvd.world`) with the gloved hand and
the stereo rig's cameras added."""

from __future__ import annotations

from dm_control import mjcf

from ..world import TaskLayout, compose_world, scenes_dir
from .stereo import StereoRigSpec, add_rig_cameras

HAND_PREFIX = "hand/"
HAND_TARGET = "hand_target"
HAND_START = (0.0, -0.3, 0.2)  # [m] where the hand's frame is placed before the script moves it
# Names of the directional lights added beyond the workcell's own (``lights``); their direction
# and colour are set on the compiled model (:class:`prvd.sim.conditions.LightingRig`).
ADDED_LIGHT_PREFIX = "added_light_"


def compose_demo_scene(
    layout: TaskLayout | None,
    rig: StereoRigSpec,
    hand_pos: tuple[float, float, float] = HAND_START,
    lights: int = 0,
) -> mjcf.RootElement:
    """Builds the MJCF of a demonstration: the world of ``layout`` (the bare workcell when
    None), the gloved hand driven through a mocap weld, and the rig's cameras.

    Args:
        layout: The task's layout.
        rig: The stereo rig; its resolution sets the offscreen buffer.
        hand_pos: Where the hand's frame starts [m].
        lights: Number of directional lights the scene should have: shadowless lights
            named ``added_light_<i>`` are added until the workcell's own reach it (fewer
            are never removed).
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
    for i in range(len(root.find_all("light")), lights):
        root.worldbody.add("light", name=f"{ADDED_LIGHT_PREFIX}{i}", directional="true", castshadow="false",
                           pos=[0.0, 0.0, 2.0], dir=[0.0, 0.0, -1.0], diffuse=[0.0, 0.0, 0.0],
                           specular=[0.0, 0.0, 0.0])
    return root
