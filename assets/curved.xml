<!-- Curved workpiece: a cylinder of radius 0.15 m (axis along y, crest at z = 0.15 m).
     The workpiece rides on a vertical slide joint whose spring stiffness (N/m) is the workpiece
     stiffness; the contact itself is made far stiffer (see assets/README.md) so that force over
     indentation is that spring's stiffness. Stiffness and damping are overwritten per environment. -->
<mujoco model="grinding_cell_curved">
  <include file="panda_grinder.xml"/>
  <worldbody>
    <body name="workpiece" pos="0.5 0 0.1" gravcomp="1">
      <joint name="workpiece_slide" type="slide" axis="0 0 1" stiffness="2000" damping="40" armature="0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.004 0.004 0.004"/>
      <!-- A cylinder of radius 0.15 m lying along y, modelled as a long capsule so that the sphere head
           collides with it analytically in both MJX and C MuJoCo. Crest at x = 0.5 m, z = 0.15 m. -->
      <geom name="workpiece_surface" type="capsule" size="0.15 0.06" pos="0 0 -0.1" quat="1 1 0 0" contype="0" conaffinity="0" rgba="0.55 0.6 0.7 1"/>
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
