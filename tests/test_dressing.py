"""Scene dressing: clean adds nothing, the occluder hides markers in one camera only, the
distractors show in both views in their marker colours, the hand never touches the dressing,
bad knobs are refused by name."""

import dataclasses
import json

import cv2
import mujoco
import numpy as np
import pytest

from prvd.errors import PrvdError
from prvd.sim import StereoRigSpec, glove_markers, rig_from_model, script_for
from prvd.sim.dressing import (
    KNOBS,
    PREFIX,
    SCENE_PRESETS,
    TEXTURE_MARKER_DISTANCE,
    SceneConditions,
    SceneConditionsError,
    dress_scene,
)
from prvd.sim.hand import GlovedHand, grip_poses
from prvd.sim.render import StereoRenderer
from prvd.sim.scene import compose_demo_scene
from prvd.world import compile_model, get_task

RIG = StereoRigSpec(width=160, height=120)
MIN_VISIBLE_PIXELS = 4  # as prvd.sim.generate counts a marker visible


def _demo(task="pick_place", layout_seed=None, seed=0, rig=RIG):
    """(layout, script, times (N,) [s], scripted TCP (N, 3) [m]) of one demonstration."""
    layout = get_task(task).layout(None if layout_seed is None else np.random.default_rng(layout_seed))
    model = compile_model(compose_demo_scene(layout, rig))
    script = script_for(task)(layout, GlovedHand(model, mujoco.MjData(model)), np.random.default_rng(seed))
    times = np.arange(0.0, script.duration, 1 / 30)
    return layout, script, times, script.sample(times)[0]


def _dressed(conditions, task="pick_place", layout_seed=None, seed=0, rig=RIG):
    layout, script, times, tcp = _demo(task, layout_seed, seed, rig)
    root = compose_demo_scene(layout, rig)
    dressing = dress_scene(root, conditions, np.random.default_rng(seed), rig, tcp, times)
    model = compile_model(root)
    data = mujoco.MjData(model)
    return layout, script, dressing, model, data, GlovedHand(model, data)


def _model_bytes(model):
    buf = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def _pose_hand(script, hand, data, t):
    _, quat, closure, wrist = script.sample([t])
    hand.place(wrist[0], quat[0])
    data.qpos[hand.joint_qpos] = grip_poses(script.grip, closure)[0]


def test_clean_compiles_to_the_undressed_model():
    layout, _, times, tcp = _demo()
    plain = compose_demo_scene(layout, RIG)
    dressed = compose_demo_scene(layout, RIG)
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    dressing = dress_scene(dressed, SCENE_PRESETS["clean"], rng, RIG, tcp, times)
    assert dressed.to_xml_string() == plain.to_xml_string()
    assert _model_bytes(compile_model(dressed)) == _model_bytes(compile_model(plain))
    assert rng.bit_generator.state == state  # a clean scene draws nothing
    assert all(dressing.drawn[k] == 0 for k in ("table_texture", "background_texture", "clutter",
                                                   "distractors", "occluder"))
    json.dumps(dressing.drawn)


@pytest.mark.parametrize("baseline, seed", [(0.12, 0), (0.12, 1), (0.06, 2)])
def test_occluder_hides_markers_in_one_camera_and_none_in_the_other(baseline, seed):
    rig = dataclasses.replace(RIG, baseline=baseline)
    _, script, dressing, model, data, hand = _dressed(SCENE_PRESETS["hard"], seed=seed, rig=rig)
    plan = dressing.drawn["occluder_pass"]
    json.dumps(dressing.drawn)
    occluded = list(rig.names).index(plan["camera"])
    renderer = StereoRenderer(model, rig.names, rig.width, rig.height, hand.marker_geom_ids)
    mocap = model.body("dress_occluder").mocapid[0]
    hidden_frames = 0
    try:
        # Frames across the pass, at 30 Hz.
        half = plan["duration_s"] / 2
        for t in np.arange(plan["time_s"] - half, plan["time_s"] + half, 1 / 30):
            _pose_hand(script, hand, data, t)
            dressing.update(model, data, t)
            mujoco.mj_forward(model, data)
            with_card = [labels for _, labels in renderer.render(data)]
            data.mocap_pos[mocap] = [0.0, 0.0, -5.0]  # under the floor: out of every view
            mujoco.mj_forward(model, data)
            without = [labels for _, labels in renderer.render(data)]
            # The other camera sees exactly what it would without the card.
            np.testing.assert_array_equal(with_card[1 - occluded], without[1 - occluded])
            counts = [np.bincount(v[occluded].ravel(), minlength=6)[1:] for v in (with_card, without)]
            hidden_frames += bool(np.any((counts[1] >= MIN_VISIBLE_PIXELS) & (counts[0] == 0)))
    finally:
        renderer.close()
    assert hidden_frames >= 3, hidden_frames


def test_distractors_show_in_both_views_in_their_marker_colours():
    conditions = dataclasses.replace(SCENE_PRESETS["hard"], distractor_size=0.02)  # ~2.7 px radius
    _, script, dressing, model, data, hand = _dressed(conditions, task="stack", layout_seed=3)
    objects = dressing.drawn["distractor_objects"]
    markers = glove_markers()
    assert sorted({o["colour"] for o in objects}) == sorted(markers.names)
    # The hand out of the way, below the table.
    hand.place(np.array([0.0, -0.3, -0.5]), np.array([1.0, 0.0, 0.0, 0.0]))
    mujoco.mj_forward(model, data)
    ids = [model.geom(o["name"]).id for o in objects]
    calib = rig_from_model(model, data, RIG.names, RIG.width, RIG.height)
    renderer = StereoRenderer(model, RIG.names, RIG.width, RIG.height, ids)
    try:
        views = renderer.render(data)
    finally:
        renderer.close()
    nominal = np.array([m.rgb for m in markers], float)
    for c, (rgb, labels) in enumerate(views):
        uv = calib[c].project(data.geom_xpos[ids])
        for label, (o, (u, v)) in enumerate(zip(objects, uv), start=1):
            assert labels[int(round(v)), int(round(u))] == label, (RIG.names[c], o)
            seen = rgb[labels == label].mean(axis=0)
            nearest = markers.names[int(np.argmin(np.linalg.norm(nominal - seen, axis=1)))]
            assert nearest == o["colour"], (RIG.names[c], o, seen)


@pytest.mark.parametrize("task, layout_seed", [("pick_place", None), ("stack", 4)])
def test_the_demonstration_never_touches_the_dressing(task, layout_seed):
    """Physics of a whole demonstration among as much dressing as the knobs allow: no contact
    of the hand or the carried block with it within 5 mm, and the block still reaches its goal."""
    conditions = SceneConditions(clutter=12, distractors=3, distractor_size=0.02)
    layout, script, dressing, model, data, hand = _dressed(conditions, task, layout_seed)
    dress = {g for g in range(model.ngeom) if model.geom(g).name.startswith(PREFIX)}
    assert len(dress) == 12 + 3 * 5
    model.geom_margin[list(dress)] = 0.005  # contacts show 5 mm before a touch
    steps = np.arange(int(script.duration / model.opt.timestep) + 1) * model.opt.timestep
    _, quat, closure, wrist = script.sample(steps)
    joints = grip_poses(script.grip, closure)
    hand.place(wrist[0], quat[0])
    data.qpos[hand.joint_qpos] = joints[0]
    block = model.body(f"{layout.manipulated}/").id
    touched = set()
    for j, t in enumerate(steps):
        dressing.update(model, data, t)
        hand.set_wrist_pose(wrist[j], quat[j])
        hand.set_joint_targets(joints[j])
        mujoco.mj_step(model, data)
        for con in data.contact[: data.ncon]:
            pair = {con.geom1, con.geom2}
            if pair & dress:
                touched |= {model.geom(g).name for g in pair}
    assert not touched, touched
    assert layout.placement_error(data.xpos[block]) < layout.goal_tolerance


def test_texture_colours_keep_away_from_the_markers():
    _, _, dressing, model, _, _ = _dressed(SCENE_PRESETS["hard"], seed=3)
    root = compose_demo_scene(get_task("pick_place").layout(None), RIG)
    _, _, times, tcp = _demo(seed=3)
    dress_scene(root, SCENE_PRESETS["hard"], np.random.default_rng(3), RIG, tcp, times)
    pngs = [v for k, v in root.get_assets().items() if k.endswith(".png")]
    assert len(pngs) == 2  # the table's and the floor's
    markers = np.array([m.rgb for m in glove_markers()], float)
    for png in pngs:
        rgb = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1].reshape(-1, 3)
        colours = np.unique(rgb, axis=0).astype(float)
        distance = np.linalg.norm(colours[:, None] - markers[None], axis=2).min()
        assert distance >= TEXTURE_MARKER_DISTANCE - 1.0  # rounding to whole levels
        assert len(colours) > 100  # a texture, not a flat colour
    assert model.ntex >= 3  # the table's, the floor's and the sky


def test_drawn_values_are_deterministic_and_in_range():
    _, _, times, tcp = _demo()
    drawn = []
    for _ in range(2):
        root = compose_demo_scene(get_task("pick_place").layout(None), RIG)
        rng = np.random.default_rng(9)
        drawn.append(dress_scene(root, SCENE_PRESETS["hard"], rng, RIG, tcp, times).drawn)
    assert drawn[0] == drawn[1]
    for name, value in SCENE_PRESETS["hard"].to_json().items():
        lo, hi = value if isinstance(value, list) else (value, value)
        assert lo <= drawn[0][name] <= hi, name


@pytest.mark.parametrize("preset", sorted(SCENE_PRESETS))
def test_presets_round_trip_through_json(preset):
    doc = json.loads(json.dumps(SCENE_PRESETS[preset].to_json()))
    assert SceneConditions.from_json(doc, "conditions.json: scene") == SCENE_PRESETS[preset]


@pytest.mark.parametrize("doc, knob", [
    ({"clutter": 13}, "clutter"),
    ({"clutter": 2.5}, "clutter"),
    ({"distractors": [3, 1]}, "distractors"),
    ({"distractors": [1, 2, 3]}, "distractors"),
    ({"table_texture": -0.1}, "table_texture"),
    ({"occluder_size": "big"}, "occluder_size"),
    ({"occluder": True}, "occluder"),
    ({"occluder_duration": float("nan")}, "occluder_duration"),
    ({"tabel_texture": 0.2}, "tabel_texture"),
])
def test_bad_knobs_are_refused_by_name(doc, knob):
    with pytest.raises(SceneConditionsError) as info:
        SceneConditions.from_json(doc, "conditions.json: scene")
    message = str(info.value)
    assert isinstance(info.value, PrvdError)
    assert message.startswith("conditions.json: scene: ") and repr(knob) in message, message
    if knob in KNOBS:  # the valid range is in the message
        assert f"[{KNOBS[knob].low:g}, {KNOBS[knob].high:g}]" in message, message
    else:
        assert "valid: table_texture" in message
