<!-- The grinding cell for every workpiece. A part is data (grind_mjx.surfaces), not a geom: the
     head meets a contact plate whose pose follows the part's surface under the head every physics
     step, in MJX and in C MuJoCo alike. The plate body's body_pos / body_quat are set to the tangent
     plane of the undeformed surface at the point whose normal passes through the head's centre
     (not a mocap body: MJX places a mocap body's children from the model's static pose). Its slide
     joint runs along that normal, and the joint's spring stiffness (N/m) is the part's normal
     stiffness. Stiffness, damping, friction and the plate's pose are overwritten per environment. -->
<mujoco model="grinding_cell">
  <include file="panda_grinder.xml"/>
  <worldbody>
    <body name="workpiece" pos="0.5 0 0.15" gravcomp="1">
      <joint name="workpiece_slide" type="slide" axis="0 0 1" stiffness="2000" damping="40" armature="0"/>
      <!-- The centre of mass at the frame's origin: 10 mm below it, the C engine's contact
           chattered (a 1e-9 m change of the start moved the force by 1 N, assets/README.md). -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.004 0.004 0.004"/>
      <!-- The plate's top face is the tangent plane; the head's contact stays near its centre. -->
      <geom name="workpiece_surface" type="box" size="0.04 0.04 0.01" pos="0 0 -0.01"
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
          friction="0.3 0.3 0.005 0.0001 0.0001" solref="0.004 1" solimp="0.95 0.95 0.0005"
          solreffriction="0.2 1"/>
  </contact>
</mujoco>
