<!--
  A wide, mauve-glazed ceramic bowl for the pour task: 140 mm across inside, 48 mm tall, 5 mm walls
  and an 8 mm bottom (stoneware, 2300 kg/m^3, about 0.54 kg, so a ball or a brush of the cup does not move
  it). The round wall is 24 flat segments (written by a one-off script: segment k at angle
  k * 15 deg, centred on the wall's mid radius, as wide as the outer circle's chord).
  Its frame is at the centre of its bounding box; prvd attaches it so that it rests on the table.
  The site `interior` is the cylinder inside the walls, above the bottom: a ball whose centre is
  in it is in the bowl (prvd.world.pour reads its size from the compiled model).
-->
<mujoco model="bowl">
  <default>
    <default class="ceramic">
      <geom type="box" density="2300" material="ceramic" contype="1" conaffinity="3" condim="3"
        friction="0.6 0.005 0.0001"
        solref="0.004 1"/>
    </default>
  </default>
  <asset>
    <material name="ceramic" rgba="0.40 0.30 0.45 1" specular="0.3" shininess="0.4"/>
  </asset>
  <worldbody>
    <body name="bowl">
      <geom name="bottom" class="ceramic" type="cylinder" size="0.075 0.004" pos="0 0 -0.02"/>
      <geom name="wall_00" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.07250 0.00000 0.0040" quat="1.000000 0 0 0.000000"/>
      <geom name="wall_01" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.07003 0.01876 0.0040" quat="0.991445 0 0 0.130526"/>
      <geom name="wall_02" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.06279 0.03625 0.0040" quat="0.965926 0 0 0.258819"/>
      <geom name="wall_03" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.05127 0.05127 0.0040" quat="0.923880 0 0 0.382683"/>
      <geom name="wall_04" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.03625 0.06279 0.0040" quat="0.866025 0 0 0.500000"/>
      <geom name="wall_05" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.01876 0.07003 0.0040" quat="0.793353 0 0 0.608761"/>
      <geom name="wall_06" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.00000 0.07250 0.0040" quat="0.707107 0 0 0.707107"/>
      <geom name="wall_07" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.01876 0.07003 0.0040" quat="0.608761 0 0 0.793353"/>
      <geom name="wall_08" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.03625 0.06279 0.0040" quat="0.500000 0 0 0.866025"/>
      <geom name="wall_09" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.05127 0.05127 0.0040" quat="0.382683 0 0 0.923880"/>
      <geom name="wall_10" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.06279 0.03625 0.0040" quat="0.258819 0 0 0.965926"/>
      <geom name="wall_11" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.07003 0.01876 0.0040" quat="0.130526 0 0 0.991445"/>
      <geom name="wall_12" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.07250 0.00000 0.0040" quat="0.000000 0 0 1.000000"/>
      <geom name="wall_13" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.07003 -0.01876 0.0040" quat="-0.130526 0 0 0.991445"/>
      <geom name="wall_14" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.06279 -0.03625 0.0040" quat="-0.258819 0 0 0.965926"/>
      <geom name="wall_15" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.05127 -0.05127 0.0040" quat="-0.382683 0 0 0.923880"/>
      <geom name="wall_16" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.03625 -0.06279 0.0040" quat="-0.500000 0 0 0.866025"/>
      <geom name="wall_17" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.01876 -0.07003 0.0040" quat="-0.608761 0 0 0.793353"/>
      <geom name="wall_18" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="-0.00000 -0.07250 0.0040" quat="-0.707107 0 0 0.707107"/>
      <geom name="wall_19" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.01876 -0.07003 0.0040" quat="-0.793353 0 0 0.608761"/>
      <geom name="wall_20" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.03625 -0.06279 0.0040" quat="-0.866025 0 0 0.500000"/>
      <geom name="wall_21" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.05127 -0.05127 0.0040" quat="-0.923880 0 0 0.382683"/>
      <geom name="wall_22" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.06279 -0.03625 0.0040" quat="-0.965926 0 0 0.258819"/>
      <geom name="wall_23" class="ceramic" type="box" size="0.0025 0.00987 0.0200" pos="0.07003 -0.01876 0.0040" quat="-0.991445 0 0 0.130526"/>
      <site name="interior" type="cylinder" size="0.07 0.02" pos="0 0 0.004" group="4"/>
    </body>
  </worldbody>
</mujoco>
