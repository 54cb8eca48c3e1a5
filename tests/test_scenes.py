"""Every scene compiles, steps for 1 s with noisy control and renders with no MuJoCo warning."""

import mujoco
import numpy as np
import pytest

from prvd.sim import StereoRigSpec, compose_demo_scene
from prvd.sim.hand import GlovedHand
from prvd.sim.render import StereoRenderer
from prvd.sim.stereo import rig_from_model
from prvd.world import compile_model, get_task, scenes_dir, workspace_corners

PIECES = sorted(p for p in scenes_dir().rglob("*.xml"))
RIG = StereoRigSpec(width=160, height=120)


def _assert_no_warnings(data):
    counts = {mujoco.mjtWarning(i).name: int(data.warning[i].number) for i in range(len(data.warning))}
    assert not any(counts.values()), counts


@pytest.mark.parametrize("path", PIECES, ids=lambda p: str(p.relative_to(scenes_dir())))
def test_every_mjcf_piece_compiles_and_steps(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(1.0 / model.opt.timestep))
    _assert_no_warnings(data)


@pytest.mark.parametrize("task", ["pick_place", "stack", None])
def test_task_scene_steps_one_second_and_renders(task):
    model = compile_model(compose_demo_scene(get_task(task).layout(None) if task else None, RIG))
    data = mujoco.MjData(model)
    hand = GlovedHand(model, data)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange[hand.actuator_ids].T
    mujoco.mj_forward(model, data)
    for _ in range(int(1.0 / model.opt.timestep)):
        hand.set_joint_targets(np.clip(0.5 * (lo + hi) + 0.1 * rng.standard_normal(len(lo)), lo, hi))
        mujoco.mj_step(model, data)
    _assert_no_warnings(data)
    renderer = StereoRenderer(model, RIG.names, RIG.width, RIG.height, hand.marker_geom_ids)
    views = renderer.render(data)
    renderer.close()
    for rgb, labels in views:
        assert rgb.shape == (RIG.height, RIG.width, 3) and rgb.std() > 5  # a scene, not a blank
        assert labels.shape == (RIG.height, RIG.width)
    _assert_no_warnings(data)


def test_default_rig_sees_the_whole_workspace():
    spec = StereoRigSpec()
    model = compile_model(compose_demo_scene(None, spec))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rig = rig_from_model(model, data, spec.names, spec.width, spec.height)
    assert rig.baseline == pytest.approx(spec.baseline, abs=1e-9)
    for cam in rig.cameras:
        px = cam.project(workspace_corners())
        assert cam.in_image(px, margin=5.0).all(), (cam.name, px)
