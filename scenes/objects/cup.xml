<!--
  A square plastic cup for the pour task (prvd gives it a free joint when it composes a scene):
  50 mm x 50 mm outside, 60 mm tall, 2.5 mm walls and a 3 mm bottom, open at the top.
  Polypropylene, 900 kg/m^3 (about 31 g), slippery: friction 0.4 against glass, and no
  torsional friction of its own (condim 3), so a bead rolls along a corner of the tilted cup
  instead of sticking there; the glove's and the gripper's pads bring their own friction to
  the grasp (MuJoCo takes the larger of two geoms' frictions, and the pads' priority).
  Square, not round: both the glove's pinch and the robot's flat parallel pads close on flat
  faces wherever along a face they land.
  Its frame is at the centre of its bounding box; prvd attaches it so that it rests on the table.
  The site `mouth` marks the centre of the opening (its axis is the cup's +z); the site
  `interior` is the box inside the walls, above the bottom (prvd.world.pour counts the balls
  still in the cup with it).
-->
<mujoco model="cup">
  <default>
    <default class="plastic">
      <geom type="box" density="900" material="plastic" contype="1" conaffinity="3" condim="3"
        friction="0.4 0.005 0.0001" solref="0.004 1"/>
    </default>
  </default>
  <asset>
    <material name="plastic" rgba="0.20 0.55 0.62 1" specular="0.2" shininess="0.3"/>
  </asset>
  <worldbody>
    <body name="cup">
      <geom name="bottom" class="plastic" size="0.025 0.025 0.0015" pos="0 0 -0.0285"/>
      <geom name="wall_px" class="plastic" size="0.00125 0.025 0.0285" pos="0.02375 0 0.0015"/>
      <geom name="wall_nx" class="plastic" size="0.00125 0.025 0.0285" pos="-0.02375 0 0.0015"/>
      <geom name="wall_py" class="plastic" size="0.0225 0.00125 0.0285" pos="0 0.02375 0.0015"/>
      <geom name="wall_ny" class="plastic" size="0.0225 0.00125 0.0285" pos="0 -0.02375 0.0015"/>
      <site name="mouth" pos="0 0 0.03" size="0.004" group="4"/>
      <site name="interior" type="box" size="0.0225 0.0225 0.0285" pos="0 0 0.0015" group="4"/>
    </body>
  </worldbody>
</mujoco>
