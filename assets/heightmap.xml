<!-- A user's part from a height map. grind_mjx.workpieces fills the height field's size and
     elevation data through mujoco.MjSpec; the values here are placeholders. The lowest map value
     sits at world z = 0.14 m; the mount is the same spring-loaded slide as for the built-in parts. -->
<mujoco model="grinding_cell_heightmap">
  <include file="panda_grinder.xml"/>
  <asset>
    <hfield name="workpiece_hfield" nrow="2" ncol="2" size="0.08 0.06 0.01 0.02"/>
  </asset>
  <worldbody>
    <body name="workpiece" pos="0.5 0 0.1" gravcomp="1">
      <joint name="workpiece_slide" type="slide" axis="0 0 1" stiffness="2000" damping="40" armature="0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.004 0.004 0.004"/>
      <geom name="workpiece_surface" type="hfield" hfield="workpiece_hfield" pos="0 0 0.04"
            contype="0" conaffinity="0" rgba="0.55 0.6 0.7 1"/>
    </body>
  </worldbody>
  <!-- The only contact of the cell. Stiff in the normal direction (solref 4 ms = 2 timesteps,
       impedance 0.99) so that the spring mount alone sets the stiffness; soft in friction
       (solreffriction 0.2 s, elliptic cone), which removes the stick-slip chatter that a stiff
       friction constraint shows at the timestep scale while the head slides. Friction is
       overwritten per episode. -->
  <contact>
    <pair name="head_workpiece" geom1="head" geom2="workpiece_surface" condim="3"
          friction="0.3 0.3 0.005 0.0001 0.0001" solref="0.004 1" solimp="0.99 0.99 0.0005"
          solreffriction="0.2 1"/>
  </contact>
</mujoco>
