<!--
  A PUMA 560 with the prvd parallel gripper at its flange (written for prvd; no other
  project's MJCF was copied).

  Kinematics: the classic standard DH table of the PUMA 560 (Paul's frame assignment, as in
  P. Corke, "A Simple and Systematic Approach to Assigning Denavit-Hartenberg Parameters",
  IEEE Trans. Robotics 23(3), 2007, and Corke's Robotics Toolbox `mdl_puma560`, after
  Armstrong, Khatib & Burdick, "The explicit dynamic model and inertial parameters of the
  PUMA 560 arm", ICRA 1986):
    joint  d [m]     a [m]    alpha [rad]
      1    0         0         pi/2
      2    0         0.4318    0
      3    0.15005   0.0203   -pi/2
      4    0.4318    0         pi/2
      5    0         0        -pi/2
      6    0         0         0
  Every link body sits in DH frame i-1 (rotated by q_i about its z axis, the joint axis), and
  the next body is placed by Tz(d_i) Tx(a_i) Rx(alpha_i), i.e. pos = (a_i, 0, d_i),
  quat = Rx(alpha_i); joint angles are DH angles with zero offsets. Two fixed transforms
  complete the arm:
    base:   DH frame 0 is 26.45 in = 0.67183 m above the mounting surface (Corke's Robotics
            Toolbox `Puma560`, mounting surface to shoulder axis): T_base_0 = Tz(0.67183).
    flange: DH frame 6 is at the wrist centre; the tool flange is d6 = 56.25 mm further
            along z6 (Lee's value, as in Corke, "Visual Control of Robots", 1996, Table 2.1):
            T_6_flange = Tz(0.05625), the `attachment_site`.

  Joint ranges: Robotics Toolbox `mdl_puma560` (after Wang & Chen, IEEE Trans. RA 7(4), 1991):
  q1 +-160, q2 -45..225, q3 -225..45, q4 -110..170, q5 +-100, q6 +-266 deg.
  Masses, centres of mass and inertias: Armstrong et al. 1986 as tabulated in `mdl_puma560`
  (standard-DH link frames, converted to the body frames below); link 1 has no published
  mass (it does not enter the dynamics of a vertical axis), so it gets a nominal 1 kg on its
  axis with Armstrong's 0.35 kg m^2 about it.
  Armature = motor inertia x gear ratio^2 and damping = motor viscous friction x gear ratio^2
  (Jm, B and G of `mdl_puma560`). Torque limits: Armstrong et al. 1986, Table 7 (maximum
  torque 97.6, 186.4, 89.4, 24.2, 20.1, 21.3 N m).

  Gravity: every body has gravcomp="1" and every joint actuatorgravcomp="true", i.e. the
  joint servos carry the arm's weight, within their torque limits. Geometry: plausible
  primitives around the link axes (the upper arm beside the trunk, the forearm between them,
  offsets summing to d3). The arm does not collide with itself (contype 2 / conaffinity 1).

  The gripper block between the "prvd gripper" markers is identical, line for line, in
  robots/ur5e/ur5e.xml; tests/test_arms.py checks that.
-->
<mujoco model="puma560">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="puma560">
      <joint axis="0 0 1" actuatorgravcomp="true"/>
      <position inheritrange="1"/>
      <site size="0.006" group="4" rgba="0.9 0.2 0.2 1"/>
      <default class="visual">
        <geom type="cylinder" contype="0" conaffinity="0" group="2" density="0" material="puma_beige"/>
      </default>
      <default class="collision">
        <geom type="capsule" contype="2" conaffinity="1" group="3" density="0"/>
      </default>
    </default>
    <!-- prvd gripper: begin defaults -->
    <default class="gripper">
      <!-- Fingers: slide joints opening along +-y of the gripper, 0 (closed) to 42.5 mm each.
           The heavy damping makes them close at about 0.1 m/s, like an electric gripper. -->
      <joint type="slide" axis="0 1 0" range="0 0.0425" armature="0.01" damping="150"/>
      <position kp="800" forcerange="-20 20" ctrlrange="0 0.0425"/>
      <site size="0.006" group="4" rgba="0.2 0.9 0.2 1"/>
      <default class="gripper_visual">
        <geom type="box" contype="0" conaffinity="0" group="2" density="0" material="gripper_dark"/>
      </default>
      <default class="gripper_collision">
        <geom type="box" contype="2" conaffinity="1" group="3" density="0"/>
        <!-- The pads win contact mixing (priority), so a held object always meets friction
             1.5 with torsional friction (condim 4) and a stiff contact. -->
        <default class="gripper_pad">
          <geom priority="1" friction="1.5 0.01 0.0001" condim="4" solref="0.004 1"
            solimp="0.95 0.99 0.001"/>
        </default>
      </default>
    </default>
    <!-- prvd gripper: end defaults -->
  </default>

  <asset>
    <material name="puma_beige" rgba="0.86 0.82 0.72 1" specular="0.2" shininess="0.3"/>
    <material name="puma_brown" rgba="0.45 0.33 0.24 1" specular="0.2" shininess="0.3"/>
    <material name="puma_dark" rgba="0.20 0.20 0.21 1" specular="0.2"/>
    <!-- prvd gripper: begin assets -->
    <material name="gripper_dark" rgba="0.22 0.23 0.25 1" specular="0.2"/>
    <material name="gripper_pad" rgba="0.08 0.08 0.08 1" specular="0.05"/>
    <!-- prvd gripper: end assets -->
  </asset>

  <worldbody>
    <!-- The pedestal: origin on the mounting surface, z up along joint 1. -->
    <body name="base" childclass="puma560">
      <geom class="visual" name="base_plate" material="puma_dark" size="0.16 0.01" pos="0 0 0.01"/>
      <geom class="visual" name="pedestal" material="puma_brown" size="0.1 0.24" pos="0 0 0.26"/>
      <geom class="collision" name="pedestal_c" type="cylinder" size="0.1 0.25" pos="0 0 0.25"/>

      <!-- Tz(0.67183): DH frame 0 on the shoulder axis. -->
      <body name="link_1" pos="0 0 0.67183" gravcomp="1">
        <inertial pos="0 0 0" mass="1" diaginertia="0.2 0.2 0.35"/>
        <!-- Jm G^2 = 200e-6 x 62.6111^2; B G^2 = 1.48e-3 x 62.6111^2. -->
        <joint name="waist" range="-2.79252680319 2.79252680319" armature="0.784" damping="5.80"
          actuatorfrcrange="-97.6 97.6"/>
        <geom class="visual" fromto="0 0 -0.19 0 0 0.02" size="0.09"/>
        <geom class="visual" fromto="0 0.06 0 0 -0.17 0" size="0.09"/>
        <geom class="collision" fromto="0 0 -0.17 0 0 0.0" size="0.092"/>
        <geom class="collision" fromto="0 0.05 0 0 -0.16 0" size="0.092"/>

        <!-- Rx(pi/2): DH frame 1, z along joint 2 (the shoulder axis). -->
        <body name="link_2" quat="0.707106781187 0.707106781187 0 0" gravcomp="1">
          <!-- CoM (-0.3638, 0.006, 0.2275) in DH frame 2. -->
          <inertial pos="0.068 0.006 0.2275" mass="17.4" diaginertia="0.13 0.524 0.539"/>
          <!-- Jm G^2 = 200e-6 x 107.815^2; B G^2 = 0.817e-3 x 107.815^2. -->
          <joint name="shoulder" range="-0.785398163397 3.92699081699" armature="2.325" damping="9.50"
            actuatorfrcrange="-186.4 186.4"/>
          <geom class="visual" material="puma_brown" fromto="0 0 0.17 0 0 0.30" size="0.085"/>
          <geom class="visual" type="capsule" fromto="0 0 0.2435 0.4318 0 0.2435" size="0.055"/>
          <geom class="visual" material="puma_brown" fromto="0.4318 0 0.30 0.4318 0 0.19" size="0.06"/>
          <geom class="collision" fromto="0 0 0.17 0 0 0.29" size="0.087"/>
          <geom class="collision" fromto="0 0 0.2435 0.4318 0 0.2435" size="0.06"/>
          <geom class="collision" fromto="0.4318 0 0.29 0.4318 0 0.20" size="0.062"/>

          <!-- Tx(a2): DH frame 2, the elbow. -->
          <body name="link_3" pos="0.4318 0 0" gravcomp="1">
            <!-- CoM (-0.0203, -0.0141, 0.070) in DH frame 3. The published inertia (0.066, 0.086,
                 0.0125) about DH frame 3's axes is not physical (0.066 + 0.0125 < 0.086): its
                 smallest entry, about the forearm axis, is raised to 0.020. -->
            <inertial pos="0 0.07 0.16415" mass="4.8" diaginertia="0.066 0.020 0.086"/>
            <!-- Jm G^2 = 200e-6 x 53.7063^2; B G^2 = 1.38e-3 x 53.7063^2. -->
            <joint name="elbow" range="-3.92699081699 0.785398163397" armature="0.577" damping="3.98"
              actuatorfrcrange="-89.4 89.4"/>
            <geom class="visual" material="puma_brown" fromto="0 0 0.20 0 0 0.11" size="0.06"/>
            <geom class="visual" type="capsule" fromto="0.0203 -0.06 0.15005 0.0203 0.36 0.15005" size="0.045"/>
            <geom class="collision" fromto="0 0 0.20 0 0 0.11" size="0.062"/>
            <geom class="collision" fromto="0.0203 -0.06 0.15005 0.0203 0.36 0.15005" size="0.048"/>

            <!-- Tz(d3) Tx(a3) Rx(-pi/2): DH frame 3, z along the forearm (joint 4). -->
            <body name="link_4" pos="0.0203 0 0.15005" quat="0.707106781187 -0.707106781187 0 0" gravcomp="1">
              <!-- CoM (0, 0.019, 0) in DH frame 4. -->
              <inertial pos="0 0 0.4508" mass="0.82" diaginertia="0.0018 0.0018 0.0013"/>
              <!-- Jm G^2 = 33e-6 x 76.0364^2; B G^2 = 71.2e-6 x 76.0364^2. -->
              <joint name="wrist_rotation" range="-1.91986217719 2.96705972839" armature="0.191" damping="0.412"
                actuatorfrcrange="-24.2 24.2"/>
              <geom class="visual" fromto="0 0 0.36 0 0 0.395" size="0.045"/>
              <geom class="visual" type="box" size="0.03 0.048 0.008" pos="0 0 0.398"/>
              <geom class="visual" type="box" size="0.03 0.006 0.036" pos="0 0.042 0.43"/>
              <geom class="visual" type="box" size="0.03 0.006 0.036" pos="0 -0.042 0.43"/>
              <geom class="collision" fromto="0 0 0.36 0 0 0.40" size="0.048"/>
              <geom class="collision" type="box" size="0.03 0.048 0.036" pos="0 0 0.43"/>

              <!-- Tz(d4) Rx(pi/2): DH frame 4 at the wrist centre, z along joint 5. -->
              <body name="link_5" pos="0 0 0.4318" quat="0.707106781187 0.707106781187 0 0" gravcomp="1">
                <inertial pos="0 0 0" mass="0.34" diaginertia="0.0003 0.0003 0.0004"/>
                <!-- Jm G^2 = 33e-6 x 71.923^2; B G^2 = 82.6e-6 x 71.923^2. -->
                <joint name="wrist_bend" range="-1.74532925199 1.74532925199" armature="0.171" damping="0.427"
                  actuatorfrcrange="-20.1 20.1"/>
                <geom class="visual" material="puma_dark" fromto="0 0 -0.034 0 0 0.034" size="0.032"/>
                <geom class="visual" fromto="0 0 0 0 0.036 0" size="0.028"/>
                <geom class="collision" fromto="0 0 -0.034 0 0 0.034" size="0.033"/>

                <!-- Rx(-pi/2): DH frame 5, z along joint 6. -->
                <body name="link_6" quat="0.707106781187 -0.707106781187 0 0" gravcomp="1">
                  <!-- CoM (0, 0, 0.032) in DH frame 6. -->
                  <inertial pos="0 0 0.032" mass="0.09" diaginertia="0.00015 0.00015 0.00004"/>
                  <!-- Jm G^2 = 33e-6 x 76.686^2; B G^2 = 36.7e-6 x 76.686^2. -->
                  <joint name="flange_rotation" range="-4.64257581030 4.64257581030" armature="0.194" damping="0.216"
                    actuatorfrcrange="-21.3 21.3"/>
                  <geom class="visual" material="puma_dark" fromto="0 0 0.034 0 0 0.05625" size="0.025"/>
                  <geom class="collision" type="cylinder" fromto="0 0 0.036 0 0 0.05625" size="0.025"/>

                  <!-- T_6_flange = Tz(0.05625): the tool flange, z out of it. -->
                  <body name="flange" pos="0 0 0.05625">
                    <site name="attachment_site"/>
                    <!-- prvd gripper: begin body -->
                    <!-- The prvd parallel gripper, mounted on the flange: z along the approach
                         (out of the flange), fingers opening along +-y. The pads' inner faces are
                         at y = +q_left and y = -q_right, so the aperture between them is
                         q_left + q_right, 0 to 85 mm. The `tcp` site is midway between the pads,
                         at the centre of their 35 mm x 22 mm contact faces. -->
                    <body name="gripper" childclass="gripper" gravcomp="1">
                      <inertial pos="0 0 0.036" mass="0.65" diaginertia="0.0010 0.0004 0.0009"/>
                      <geom class="gripper_visual" name="gripper_coupling" type="cylinder" size="0.0315 0.006" pos="0 0 0.006"/>
                      <geom class="gripper_visual" name="gripper_housing" size="0.022 0.062 0.025" pos="0 0 0.037"/>
                      <geom class="gripper_collision" name="gripper_housing_c" size="0.022 0.062 0.031" pos="0 0 0.031"/>
                      <site name="tcp" pos="0 0 0.1045"/>
                      <body name="left_finger" pos="0 0 0.062" gravcomp="1">
                        <inertial pos="0 0.008 0.035" mass="0.06" diaginertia="2.2e-5 2.0e-5 5.0e-6"/>
                        <joint name="left_finger"/>
                        <geom class="gripper_visual" name="left_finger" size="0.011 0.004 0.03" pos="0 0.010 0.03"/>
                        <geom class="gripper_visual" name="left_pad" material="gripper_pad" size="0.011 0.003 0.0175" pos="0 0.003 0.0425"/>
                        <geom class="gripper_collision" name="left_finger_c" size="0.011 0.004 0.03" pos="0 0.010 0.03"/>
                        <geom class="gripper_pad" name="left_pad_c" size="0.011 0.003 0.0175" pos="0 0.003 0.0425"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.062" gravcomp="1">
                        <inertial pos="0 -0.008 0.035" mass="0.06" diaginertia="2.2e-5 2.0e-5 5.0e-6"/>
                        <joint name="right_finger" axis="0 -1 0"/>
                        <geom class="gripper_visual" name="right_finger" size="0.011 0.004 0.03" pos="0 -0.010 0.03"/>
                        <geom class="gripper_visual" name="right_pad" material="gripper_pad" size="0.011 0.003 0.0175" pos="0 -0.003 0.0425"/>
                        <geom class="gripper_collision" name="right_finger_c" size="0.011 0.004 0.03" pos="0 -0.010 0.03"/>
                        <geom class="gripper_pad" name="right_pad_c" size="0.011 0.003 0.0175" pos="0 -0.003 0.0425"/>
                      </body>
                    </body>
                    <!-- prvd gripper: end body -->
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Stiff position servos; kv damps them to about critical at typical inertias. -->
    <position name="waist" joint="waist" class="puma560" kp="4000" kv="170" forcerange="-97.6 97.6"/>
    <position name="shoulder" joint="shoulder" class="puma560" kp="8000" kv="340" forcerange="-186.4 186.4"/>
    <position name="elbow" joint="elbow" class="puma560" kp="3000" kv="100" forcerange="-89.4 89.4"/>
    <position name="wrist_rotation" joint="wrist_rotation" class="puma560" kp="500" kv="19" forcerange="-24.2 24.2"/>
    <position name="wrist_bend" joint="wrist_bend" class="puma560" kp="500" kv="19" forcerange="-20.1 20.1"/>
    <position name="flange_rotation" joint="flange_rotation" class="puma560" kp="500" kv="19" forcerange="-21.3 21.3"/>
    <!-- prvd gripper: begin actuators -->
    <!-- One position servo per finger; ctrl is the finger's opening in [m] (half the
         aperture), so a keyframe's ctrl equals its qpos. -->
    <position name="left_finger" joint="left_finger" class="gripper"/>
    <position name="right_finger" joint="right_finger" class="gripper"/>
    <!-- prvd gripper: end actuators -->
  </actuator>
</mujoco>
