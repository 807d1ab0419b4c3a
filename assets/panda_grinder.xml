<!--
  Franka-Panda-like 7-joint arm carrying a six-axis force/torque sensor at its flange and an end
  grinding actuator (spindle + 0.3 kg head). Link offsets, joint axes and joint limits are the
  Panda's (as in mujoco_menagerie/franka_emika_panda); masses are the Panda's, inertias simplified.
  Only the grinding head collides: arm geoms are visual. See assets/README.md for every parameter.
  This file is included by the workpiece scenes; it holds no workpiece.
-->
<mujoco model="panda_grinder">
  <compiler angle="radian" autolimits="true"/>
  <!-- Solver: 3 Newton / 4 line-search iterations. Against 6 / 8 MJX ran 1.55x faster with
       the calibration and the MJX-vs-C agreement unchanged to the digits measured
       (bench/step_levers.py, assets/README.md). Elliptic cones: pyramidal ones ran faster
       but put MJX and C MuJoCo 1.9 N RMS apart on the curved part. The timestep and the
       Newton iterations are set from the config (env.physics_timestep_s,
       env.solver_iterations) when the cell is loaded; the values here are their defaults. -->
  <option timestep="0.002" integrator="implicitfast" iterations="3" ls_iterations="4"
          cone="elliptic" jacobian="dense">
    <flag eulerdamp="disable"/>
  </option>

  <!-- The arm joints carry their Panda ranges but no limit constraints (limited="false"): the
       IK clips every joint target to the actuator's ctrlrange, which is the same range, so a
       limit row could never act, and the 7 rows cost MJX 1.41x in speed (bench/step_levers.py). -->
  <default>
    <default class="panda">
      <joint armature="0.1" damping="1"/>
      <geom type="capsule" contype="0" conaffinity="0" group="2" rgba="0.92 0.92 0.95 1"/>
      <position kp="18000" kv="450" forcerange="-87 87"/>
      <default class="panda_wrist">
        <position kp="8000" kv="200" forcerange="-12 12"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0.4 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.3 0.33 0.36 1" contype="0" conaffinity="0"/>
    <body name="link0" childclass="panda">
      <inertial pos="-0.041 0 0.05" mass="0.63" diaginertia="0.0032 0.0034 0.0033"/>
      <geom name="link0_visual" fromto="0 0 0 0 0 0.14" size="0.07"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <inertial pos="0.0039 0.0021 -0.0476" mass="4.97" diaginertia="0.0281 0.0263 0.0094"/>
        <joint name="joint1" axis="0 0 1" range="-2.8973 2.8973" limited="false"/>
        <geom name="link1_visual" fromto="0 0 -0.19 0 0 0" size="0.06"/>
        <body name="link2" quat="1 -1 0 0" gravcomp="1">
          <inertial pos="-0.0032 -0.0349 0.0034" mass="0.647" diaginertia="0.0087 0.0076 0.0036"/>
          <joint name="joint2" axis="0 0 1" range="-1.7628 1.7628" limited="false"/>
          <geom name="link2_visual" fromto="0 0 0 0 -0.2 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0" gravcomp="1">
            <inertial pos="0.0275 0.0393 -0.0664" mass="3.23" diaginertia="0.0230 0.0214 0.0089"/>
            <joint name="joint3" axis="0 0 1" range="-2.8973 2.8973" limited="false"/>
            <geom name="link3_visual" fromto="0 0 -0.12 0.0825 0 0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0" gravcomp="1">
              <inertial pos="-0.0532 0.1045 0.0274" mass="3.59" diaginertia="0.0245 0.0211 0.0098"/>
              <joint name="joint4" axis="0 0 1" range="-3.0718 -0.0698" limited="false"/>
              <geom name="link4_visual" fromto="0 0 0 -0.0825 0.2 0" size="0.055"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0" gravcomp="1">
                <inertial pos="-0.0110 0.0426 -0.1104" mass="1.23" diaginertia="0.0355 0.0294 0.0086"/>
                <joint name="joint5" axis="0 0 1" range="-2.8973 2.8973" limited="false"/>
                <geom name="link5_visual" fromto="0 0 -0.23 0 0 0" size="0.05"/>
                <body name="link6" quat="1 1 0 0" gravcomp="1">
                  <inertial pos="0.0601 -0.0141 0.0105" mass="1.67" diaginertia="0.0020 0.0043 0.0054"/>
                  <joint name="joint6" axis="0 0 1" range="-0.0175 3.7525" limited="false"/>
                  <geom name="link6_visual" fromto="0 0 0 0.088 0 0" size="0.05"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0" gravcomp="1">
                    <inertial pos="0.0105 -0.0044 0.0614" mass="0.735" diaginertia="0.0125 0.0100 0.0048"/>
                    <joint name="joint7" axis="0 0 1" range="-2.8973 2.8973" limited="false"/>
                    <geom name="link7_visual" fromto="0 0 0 0 0 0.1" size="0.045"/>
                    <!-- Flange (0.107 m from the joint-7 axis origin, as on the Panda) carrying the F/T
                         sensor body. The sensor site sits on the body that carries the tool, so the
                         reading is the interaction between the 0.3 kg tool subtree and the flange. -->
                    <body name="flange" pos="0 0 0.107" gravcomp="1">
                      <inertial pos="0 0 0.01" mass="0.25" diaginertia="0.0002 0.0002 0.0002"/>
                      <geom name="ft_sensor_visual" type="cylinder" size="0.04 0.0175" pos="0 0 0.0175"
                            rgba="0.2 0.2 0.2 1"/>
                      <body name="tool" pos="0 0 0.035" gravcomp="1">
                        <site name="ft_site" pos="0 0 0" size="0.01" rgba="1 0 0 1"/>
                        <inertial pos="0 0 0.03" mass="0.2" diaginertia="0.00012 0.00012 0.00008"/>
                        <geom name="spindle_housing_visual" type="cylinder" size="0.03 0.03" pos="0 0 0.03"
                              rgba="0.8 0.45 0.1 1"/>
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
                                rgba="0.5 0.5 0.55 1"/>
                        </body>
                      </body>
                    </body>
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
    <position name="act_joint1" joint="joint1" class="panda" ctrlrange="-2.8973 2.8973"/>
    <position name="act_joint2" joint="joint2" class="panda" ctrlrange="-1.7628 1.7628"/>
    <position name="act_joint3" joint="joint3" class="panda" ctrlrange="-2.8973 2.8973"/>
    <position name="act_joint4" joint="joint4" class="panda" ctrlrange="-3.0718 -0.0698"/>
    <position name="act_joint5" joint="joint5" class="panda_wrist" ctrlrange="-2.8973 2.8973"/>
    <position name="act_joint6" joint="joint6" class="panda_wrist" ctrlrange="-0.0175 3.7525"/>
    <position name="act_joint7" joint="joint7" class="panda_wrist" ctrlrange="-2.8973 2.8973"/>
    <!-- Spindle: velocity servo; the target speed is set per episode from the config (rad/s). -->
    <velocity name="act_spindle" joint="spindle_joint" kv="0.05" forcerange="-2 2"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft_site"/>
    <torque name="ft_torque" site="ft_site"/>
  </sensor>
</mujoco>
