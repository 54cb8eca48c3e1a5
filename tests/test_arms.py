"""The arm models are the cited arms, their Jacobians are right, and the gripper holds a block."""

import re

import mujoco
import numpy as np
import pytest
from dm_control import mjcf
from scipy.spatial.transform import Rotation

from prvd.errors import UnknownNameError
from prvd.robot.arm import (
    ARMS,
    GRIPPER_STROKE,
    Arm,
    arm_mjcf,
    arm_spec,
    compile_arm_scene,
    robots_dir,
)
from prvd.robot.errors import RobotError

# The published standard DH tables, typed in again here so that the test checks the MJCF
# against the sources, not against itself: T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
#   UR5e: Universal Robots, "DH parameters for calculations of kinematics and dynamics".
#   PUMA 560: Corke's Robotics Toolbox mdl_puma560 (Paul's frames, Armstrong et al. 1986).
DH = {
    "ur5e": dict(d=[0.1625, 0, 0, 0.1333, 0.0997, 0.0996], a=[0, -0.425, -0.3922, 0, 0, 0],
                 alpha=[np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]),
    "puma560": dict(d=[0, 0, 0.15005, 0.4318, 0, 0], a=[0, 0.4318, 0.0203, 0, 0, 0],
                    alpha=[np.pi / 2, 0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0]),
}


def _Tz(z):
    T = np.eye(4)
    T[2, 3] = z
    return T


# The fixed transforms that align the MJCF with the DH chains: T_base_0 from the mounting
# surface to DH frame 0, and T_6_flange from DH frame 6 to the `attachment_site`.
#   UR5e: both identity (UR's DH frame 0 is on the mounting surface, frame 6 is the flange).
#   PUMA: shoulder axis 26.45 in = 0.67183 m above the mounting surface (Corke's Robotics
#   Toolbox Puma560), flange
#   56.25 mm beyond the wrist centre (Lee's d6, Corke 1996 Table 2.1).
ALIGN = {"ur5e": (np.eye(4), np.eye(4)), "puma560": (_Tz(26.45 * 0.0254), _Tz(0.05625))}

# The gripper's TCP: 104.5 mm out of the flange, the same on every arm.
TCP_OFFSET = 0.1045


def dh_fk(name, q):
    """T_base_flange by the published DH table."""
    T_base_0, T_6_flange = ALIGN[name]
    T = T_base_0.copy()
    p = DH[name]
    for qi, d, a, alpha in zip(q, p["d"], p["a"], p["alpha"]):
        ct, st, ca, sa = np.cos(qi), np.sin(qi), np.cos(alpha), np.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct],
                          [st, ct * ca, -ct * sa, a * st],
                          [0.0, sa, ca, d],
                          [0.0, 0.0, 0.0, 1.0]])
    return T @ T_6_flange


def _warnings(data):
    return {mujoco.mjtWarning(i).name: int(data.warning[i].number)
            for i in range(len(data.warning)) if data.warning[i].number}


def _home(name):
    model = compile_arm_scene(name)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return model, data, Arm(model, data)


def _random_q(spec, rng):
    lo, hi = spec.joint_ranges.T
    return rng.uniform(lo, hi)


ROBOT_MJCF = sorted(robots_dir().rglob("*.xml"))


@pytest.mark.parametrize("path", ROBOT_MJCF, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_robot_mjcf_compiles_and_steps(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(1.0 / model.opt.timestep))
    assert not _warnings(data), _warnings(data)


@pytest.mark.parametrize("name", ARMS)
def test_scene_steps_one_second_with_control_noise_and_no_warning(name):
    model, data, arm = _home(name)
    key = model.key("home")
    np.testing.assert_array_equal(key.ctrl, key.qpos)  # menagerie habit: ctrl = qpos
    home = arm.q
    rng = np.random.default_rng(0)
    offset = np.zeros(6)
    worst = 0.0
    for step in range(int(1.0 / model.opt.timestep)):
        # A random walk of the targets (about 1 rad/s of jitter), bounded to +-0.1 rad around home.
        offset = np.clip(offset + 0.002 * rng.standard_normal(6), -0.1, 0.1)
        arm.command(home + offset)
        if step % 50 == 0:
            arm.set_gripper(rng.uniform(0.0, GRIPPER_STROKE))
        mujoco.mj_step(model, data)
        worst = max(worst, float(np.abs(arm.q - home).max()))
    assert not _warnings(data), _warnings(data)
    # The servos stay within the targets' envelope (no overshoot growing into instability) ...
    assert worst < 0.12, worst
    # ... and, back on home, settle there at rest: gravity compensation leaves no static error.
    arm.command(home)
    mujoco.mj_step(model, data, nstep=int(0.5 / model.opt.timestep))
    np.testing.assert_allclose(arm.q, home, atol=1e-4)
    np.testing.assert_allclose(arm.qd, 0.0, atol=1e-3)
    assert not _warnings(data), _warnings(data)


@pytest.mark.parametrize("name", ARMS)
def test_forward_kinematics_match_the_published_dh_table(name):
    model, data, arm = _home(name)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = _random_q(arm.spec, rng)
        arm.set_q(q)
        p, R = arm.flange_pose()
        T = dh_fk(name, q)
        np.testing.assert_allclose(p, T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(R, T[:3, :3], atol=1e-9)
        # The TCP is on the flange's z axis, TCP_OFFSET out of it, with the flange's orientation.
        p_tcp, R_tcp = arm.tcp_pose()
        np.testing.assert_allclose(p_tcp, T[:3, 3] + TCP_OFFSET * T[:3, 2], atol=1e-9)
        np.testing.assert_allclose(R_tcp, T[:3, :3], atol=1e-9)


@pytest.mark.parametrize("name", ARMS)
def test_tcp_jacobian_matches_finite_differences(name):
    model, data, arm = _home(name)
    rng = np.random.default_rng(2)
    h = 1e-6
    for q in [arm.spec.home, *(_random_q(arm.spec, rng) for _ in range(3))]:
        arm.set_q(q)
        J = arm.jacobian()
        J_fd = np.zeros((6, 6))
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            arm.set_q(q + dq)
            p_plus, R_plus = arm.tcp_pose()
            arm.set_q(q - dq)
            p_minus, R_minus = arm.tcp_pose()
            J_fd[:3, i] = (p_plus - p_minus) / (2 * h)
            # World-frame angular velocity: log(R(q + h) R(q - h)^T) / 2h.
            J_fd[3:, i] = Rotation.from_matrix(R_plus @ R_minus.T).as_rotvec() / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-7)


@pytest.mark.parametrize("name", ARMS)
def test_manipulability_is_positive_at_home_and_vanishes_at_the_wrist_singularity(name):
    model, data, arm = _home(name)
    s = np.linalg.svd(arm.jacobian(), compute_uv=False)
    assert arm.manipulability() == pytest.approx(np.prod(s), rel=1e-9)
    assert arm.min_singular_value() == pytest.approx(s[-1], rel=1e-12)
    assert arm.min_singular_value() > 0.05  # home is well away from singularities
    # q5 = 0 lines up the axes of joints 4 and 6 on both arms.
    q = arm.spec.home.copy()
    q[4] = 0.0
    arm.set_q(q)
    assert arm.min_singular_value() < 1e-9
    assert arm.manipulability() < 1e-9


@pytest.mark.parametrize("name", ARMS)
def test_spec_agrees_with_the_model(name):
    model, data, arm = _home(name)
    spec = arm.spec
    assert spec is arm_spec(name) and arm.name == name
    assert len(spec.joint_names) == 6
    np.testing.assert_allclose(model.jnt_range[arm.joint_ids], spec.joint_ranges, atol=1e-10)
    np.testing.assert_allclose(model.actuator_ctrlrange[arm.actuator_ids], spec.joint_ranges, atol=1e-10)
    torque_range = np.c_[-spec.torque_limits, spec.torque_limits]
    np.testing.assert_allclose(model.actuator_forcerange[arm.actuator_ids], torque_range)
    np.testing.assert_allclose(model.jnt_actfrcrange[arm.joint_ids], torque_range)
    np.testing.assert_allclose(arm.q, spec.home, atol=1e-10)
    assert np.all(spec.velocity_limits > 0) and np.all(spec.acceleration_limits > 0)
    assert spec.gripper_stroke == pytest.approx(model.jnt_range[
        [model.joint(j).id for j in ("left_finger", "right_finger")], 1].sum())
    assert arm.gripper_aperture() == pytest.approx(spec.gripper_stroke)  # home: open
    assert not spec.home.flags.writeable


def test_both_arms_carry_the_same_gripper():
    blocks = {}
    for name in ARMS:
        text = (robots_dir() / name / f"{name}.xml").read_text()
        parts = re.findall(r"<!-- prvd gripper: begin (\w+) -->(.*?)<!-- prvd gripper: end \1 -->",
                           text, re.S)
        assert [p for p, _ in parts] == ["defaults", "assets", "body", "actuators"]
        blocks[name] = [[line.strip() for line in block.strip().splitlines()] for _, block in parts]
    assert blocks["ur5e"] == blocks["puma560"]


def _lift_ik(arm, data, target_p, target_R, q):
    """Newton iterations on the TCP pose with the arm's own Jacobian (on a scratch data)."""
    for _ in range(50):
        arm.set_q(q)
        p, R = arm.tcp_pose()
        err = np.r_[target_p - p, Rotation.from_matrix(target_R @ R.T).as_rotvec()]
        if np.linalg.norm(err) < 1e-10:
            break
        q = q + np.linalg.lstsq(arm.jacobian(), err, rcond=None)[0]
    return q


def _grasp_world(name, block_pos, block_yaw, support_top):
    world = mjcf.RootElement(model="grasp")
    world.compiler.angle = "radian"
    world.compiler.autolimits = True
    world.option.timestep = 0.002
    world.option.integrator = "implicitfast"
    world.option.cone = "elliptic"
    world.option.impratio = 10
    world.worldbody.add("geom", name="floor", type="plane", size=[2, 2, 0.05])
    world.worldbody.attach(arm_mjcf(name))
    # A pedestal the block stands on, and the 35 mm x 35 mm x 40 mm, 50 g wooden block of
    # scenes/objects/block.xml.
    world.worldbody.add("geom", name="support", type="box", pos=[block_pos[0], block_pos[1], support_top / 2],
                        size=[0.03, 0.03, support_top / 2])
    block = world.worldbody.add("body", name="block", pos=block_pos,
                                quat=[np.cos(block_yaw / 2), 0, 0, np.sin(block_yaw / 2)])
    block.add("freejoint")
    block.add("geom", name="block", type="box", size=[0.0175, 0.0175, 0.02], mass=0.05,
              condim=4, friction=[1.0, 0.02, 0.001])
    return mujoco.MjModel.from_xml_string(world.to_xml_string(), world.get_assets())


@pytest.mark.parametrize("name", ARMS)
def test_gripper_holds_a_block_while_the_arm_lifts_it(name):
    # Where the TCP is at home, from the arm's own scene.
    _, _, scene_arm = _home(name)
    p_tcp, R_tcp = scene_arm.tcp_pose()
    assert R_tcp[2, 2] == pytest.approx(-1.0)  # home points the tool down
    # The block's centre 3 mm below the TCP, its faces square to the pads (normals along tcp y).
    block_pos = p_tcp - [0.0, 0.0, 0.003]
    support_top = block_pos[2] - 0.02
    yaw = np.arctan2(R_tcp[1, 0], R_tcp[0, 0])
    model = _grasp_world(name, block_pos, yaw, support_top)
    data = mujoco.MjData(model)
    arm = Arm(model, data, prefix=f"{name}/")
    assert arm.tcp_site == f"{name}/tcp"
    block = model.body("block").id
    arm.set_q(arm.spec.home)
    arm.set_gripper(GRIPPER_STROKE)
    data.ctrl[arm.gripper_actuator_ids] = data.qpos[arm.gripper_qpos_adr] = GRIPPER_STROKE / 2
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(arm.tcp_pose()[0], p_tcp, atol=1e-9)  # the attached arm is the scene's

    def run(seconds):
        for _ in range(round(seconds / model.opt.timestep)):
            mujoco.mj_step(model, data)

    run(0.2)
    arm.set_gripper(0.0)
    run(0.8)
    # The fingers stopped on the block (35 mm), squeezing it a fraction of a millimetre.
    assert arm.gripper_aperture() == pytest.approx(0.035, abs=1e-3)

    def block_in_tcp():
        p, R = arm.tcp_pose()
        return R.T @ (data.xpos[block] - p)

    held = block_in_tcp()
    p_start, R_start = arm.tcp_pose()
    q_start = arm.q

    # Lift the TCP 10 cm straight up with a quintic joint motion in 1 s, then hold 0.5 s.
    scratch = mujoco.MjData(model)
    q_goal = _lift_ik(Arm(model, scratch, prefix=f"{name}/"), scratch, p_start + [0.0, 0.0, 0.10], R_start,
                      q_start)
    duration, t0 = 1.0, data.time
    for _ in range(round(duration / model.opt.timestep)):
        s = min(data.time - t0, duration) / duration
        blend, rate = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
        arm.command(q_start + blend * (q_goal - q_start), rate * (q_goal - q_start))
        mujoco.mj_step(model, data)
    arm.command(q_goal)
    run(0.5)

    assert not _warnings(data), _warnings(data)
    p_end, _ = arm.tcp_pose()
    np.testing.assert_allclose(p_end, p_start + [0.0, 0.0, 0.10], atol=1e-3)
    drift = block_in_tcp() - held
    assert abs(drift[2]) < 0.005, drift  # along the approach axis: the block did not slide out
    assert np.linalg.norm(drift) < 0.005, drift
    assert data.xpos[block][2] > support_top + 0.02 + 0.09  # and it left the pedestal


def test_attached_arm_is_placeable():
    world = mjcf.RootElement(model="cell")
    frame = world.worldbody.attach(arm_mjcf("ur5e"))
    frame.pos = [0.3, -0.2, 0.1]
    frame.quat = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]  # 90 deg about z
    model = mujoco.MjModel.from_xml_string(world.to_xml_string(), world.get_assets())
    data = mujoco.MjData(model)
    arm = Arm(model, data, prefix="ur5e/")
    q = arm.spec.home
    arm.set_q(q)
    T = dh_fk("ur5e", q)
    Rz = Rotation.from_euler("z", np.pi / 2).as_matrix()
    p, R = arm.flange_pose()
    np.testing.assert_allclose(p, [0.3, -0.2, 0.1] + Rz @ T[:3, 3], atol=1e-9)
    np.testing.assert_allclose(R, Rz @ T[:3, :3], atol=1e-9)


def test_unknown_arm_name_lists_the_arms():
    for call in (arm_spec, arm_mjcf, compile_arm_scene):
        with pytest.raises(UnknownNameError) as info:
            call("kuka_kr6")
        assert "kuka_kr6" in str(info.value)
        assert "puma560" in str(info.value) and "ur5e" in str(info.value)
        assert info.value.kind == "robot" and info.value.valid == sorted(ARMS)
    model, data, _ = _home("ur5e")
    with pytest.raises(UnknownNameError):
        Arm(model, data, name="kuka_kr6")
    with pytest.raises(RobotError, match="found no arm"):
        Arm(model, data, prefix="left/")


def test_bad_arm_input_raises_and_writes_nothing():
    model, data, arm = _home("ur5e")
    qpos, ctrl = data.qpos.copy(), data.ctrl.copy()
    for bad in (np.zeros(5), np.full(6, np.nan), [[0.0] * 6]):
        with pytest.raises(RobotError, match="6 finite numbers"):
            arm.set_q(bad)
        with pytest.raises(RobotError, match="6 finite numbers"):
            arm.command(bad)
    with pytest.raises(RobotError, match="6 finite numbers"):
        arm.command(np.zeros(6), qd=np.zeros(3))
    for aperture in (-0.001, 0.0851, float("nan")):
        with pytest.raises(RobotError, match="aperture"):
            arm.set_gripper(aperture)
    np.testing.assert_array_equal(data.qpos, qpos)
    np.testing.assert_array_equal(data.ctrl, ctrl)
