<!--
  A square wooden peg for the insert task: 20 mm x 20 mm, 80 mm tall, beech at 720 kg/m^3
  (23 g). prvd gives it a free joint; its frame is at its centre, and prvd attaches it so that
  it stands on the table. It fits the 23 mm hole of `hole_block` with 3 mm of clearance.
-->
<mujoco model="peg">
  <asset>
    <material name="beech" rgba="0.72 0.50 0.30 1" specular="0.1" shininess="0.2"/>
  </asset>
  <worldbody>
    <body name="peg">
      <geom name="peg" type="box" size="0.01 0.01 0.04" density="720" material="beech"
        contype="1" conaffinity="3" condim="4" friction="0.6 0.02 0.001"/>
    </body>
  </worldbody>
</mujoco>
