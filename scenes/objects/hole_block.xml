<!--
  A steel fixture block with a square through hole for the insert task: 70 mm x 70 mm, 35 mm
  tall, the hole 23 mm x 23 mm (3 mm wider than the 20 mm peg of `peg`) below a 7 mm x 45 deg
  lead-in chamfer round its mouth, so 28 mm of the hole's depth has the 3 mm clearance. The
  chamfer opens the mouth to 37 mm: it catches a peg that comes down up to about 6 mm off the
  hole's axis and turned up to about 15 deg from it (what a robot's grasp can differ from the
  demonstrator's, see prvd/world/insert.py), and guides it in. The hole goes through to the
  table, which is its bottom. Steel, 7850 kg/m^3 (about 1.2 kg), so the peg does not push it
  about.

  The block is four mitred walls, one convex mesh turned by 0, 90, 180 and 270 deg about z:
  a wall runs from the hole's edge (y = 11.5 mm) to the outside (y = 35 mm) between the mitre
  lines |x| = y, and its top inner edge is cut at 45 deg from y = 11.5 mm, 7 mm below the top,
  to y = 18.5 mm at the top. Its frame is at the centre of its bounding box; prvd attaches it
  so that it rests on the table.

  The site `hole` is the box of the hole below the chamfer (23 x 23 x 28 mm): its top face is
  the hole's mouth, from which prvd.world.insert measures the peg's depth.
-->
<mujoco model="hole_block">
  <asset>
    <material name="steel" rgba="0.45 0.47 0.50 1" specular="0.5" shininess="0.5"/>
    <mesh name="wall" vertex="-0.035 0.035 -0.0175  0.035 0.035 -0.0175  -0.035 0.035 0.0175  0.035 0.035 0.0175
      -0.0115 0.0115 -0.0175  0.0115 0.0115 -0.0175  -0.0115 0.0115 0.0105  0.0115 0.0115 0.0105
      -0.0185 0.0185 0.0175  0.0185 0.0185 0.0175"/>
  </asset>
  <default>
    <default class="steel">
      <geom type="mesh" mesh="wall" density="7850" material="steel" contype="1" conaffinity="3"
        condim="4" friction="0.5 0.02 0.001"/>
    </default>
  </default>
  <worldbody>
    <body name="block">
      <geom name="wall_py" class="steel"/>
      <geom name="wall_nx" class="steel" quat="0.707106781187 0 0 0.707106781187"/>
      <geom name="wall_ny" class="steel" quat="0 0 0 1"/>
      <geom name="wall_px" class="steel" quat="0.707106781187 0 0 -0.707106781187"/>
      <site name="hole" type="box" size="0.0115 0.0115 0.014" pos="0 0 -0.0035" group="4"/>
    </body>
  </worldbody>
</mujoco>
