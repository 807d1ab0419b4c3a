<!-- The six-axis F/T sensor and the end grinding actuator (spindle + 0.3 kg head) that the cell
     mounts on every arm's flange (MjSpec attach; grind_mjx/twin/scene.py). The body "ft_sensor"
     is the sensor's housing, fixed to the flange; the sensor site sits on the body that carries
     the tool, so the reading is the interaction between the 0.3 kg tool subtree and the flange.
     z points along the tool, into the work. See assets/README.md for every parameter. -->
<mujoco model="grinding_tool">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="ft_sensor" gravcomp="1">
      <inertial pos="0 0 0.01" mass="0.25" diaginertia="0.0002 0.0002 0.0002"/>
      <geom name="ft_sensor_visual" type="cylinder" size="0.04 0.0175" pos="0 0 0.0175"
            contype="0" conaffinity="0" group="2" rgba="0.2 0.2 0.2 1"/>
      <body name="housing" pos="0 0 0.035" gravcomp="1">
        <site name="ft_site" pos="0 0 0" size="0.01" rgba="1 0 0 1"/>
        <inertial pos="0 0 0.03" mass="0.2" diaginertia="0.00012 0.00012 0.00008"/>
        <geom name="spindle_housing_visual" type="cylinder" size="0.03 0.03" pos="0 0 0.03"
              contype="0" conaffinity="0" group="2" rgba="0.8 0.45 0.1 1"/>
        <!-- TCP: the bottom point of the grinding head, on the non-rotating housing so its
             frame does not spin with the spindle. -->
        <site name="tcp" pos="0 0 0.1" size="0.004" rgba="0 1 0 1"/>
        <!-- The head collides as a sphere on the non-rotating housing: MJX cannot collide
             cylinders with boxes, meshes or height fields, and a sphere spinning at
             spindle speed in frictional contact makes the contact chatter. Its bottom
             is the TCP, 0.1 m below ft_site. -->
        <geom name="head" type="sphere" size="0.015" pos="0 0 0.085"
              contype="0" conaffinity="0" group="1" rgba="0.4 0.4 0.45 1"/>
        <body name="spindle" pos="0 0 0.06" gravcomp="1">
          <joint name="spindle_joint" type="hinge" axis="0 0 1" armature="0.0005" damping="0.001"/>
          <inertial pos="0 0 0.02" mass="0.1" diaginertia="0.00004 0.00004 0.00003"/>
          <!-- The spinning rotor and grinding disc (visual; they carry the rotor's mass). -->
          <geom name="grinding_disc_visual" type="cylinder" size="0.024 0.006" pos="0 0 0.016"
                contype="0" conaffinity="0" group="2" rgba="0.5 0.5 0.55 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Spindle: velocity servo; the target speed is set per episode from the config (rad/s). -->
    <velocity name="act_spindle" joint="spindle_joint" kv="0.05" forcerange="-2 2"/>
  </actuator>
  <sensor>
    <force name="ft_force" site="ft_site"/>
    <torque name="ft_torque" site="ft_site"/>
  </sensor>
</mujoco>
