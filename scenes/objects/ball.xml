<!--
  A small glass bead for the pour task: 10 mm across, soda-lime glass at 2500 kg/m^3 (1.3 g).
  prvd gives each ball its own free joint; the pour layout drops a dozen of them into the cup.
  Glass on plastic and ceramic slides with a friction of about 0.4; condim 3 lets it roll freely.
  Glass is hard: a stiff contact (time constant 4 ms, twice the physics step) stops a bead that
  falls 10 cm within 3 mm, where the default 20 ms would let it sink through a thin wall.
-->
<mujoco model="ball">
  <asset>
    <material name="glass" rgba="0.55 0.60 0.62 1" specular="0.5" shininess="0.6"/>
  </asset>
  <worldbody>
    <body name="ball">
      <geom name="ball" type="sphere" size="0.005" density="2500" material="glass"
        contype="1" conaffinity="3" condim="3" friction="0.4 0.005 0.0001" solref="0.004 1"/>
    </body>
  </worldbody>
</mujoco>
