<!--
  UR5e-class 6-joint arm (`robot.builtin = "ur5e"`), written from Universal Robots' published
  facts for the UR5e: the DH parameters d1 = 0.1625, a2 = -0.425, a3 = -0.3922, d4 = 0.1333,
  d5 = 0.0997, d6 = 0.0996 m; the link masses 3.761, 8.058, 2.846, 1.37, 1.3, 0.365 kg; joint
  ranges of +-2 pi (the elbow +-pi); joint torques of 150 N m (base, shoulder, elbow) and
  28 N m (wrists). The lateral offset d4 is split over the shoulder (0.138 m), the elbow
  (-0.131 m) and wrist 1 (0.1263 m), as on the real arm. Centres of mass sit at the links'
  middles and the inertias are simplified (diagonal, of the right order). Capsules, visual only.
  The servos are the cell's choice (assets/README.md): they give about 30 kN/m at the TCP in
  the working posture, less than the Panda-like arm's 43 kN/m. The cell mounts the F/T sensor
  and head at the site "flange" (z out of the flange) and sets the solver options.
-->
<mujoco model="ur5e_arm">
  <compiler angle="radian" autolimits="true"/>

  <!-- As on the Panda-like arm: joint ranges held by the servos' ctrlrange, no limit rows. -->
  <default>
    <default class="ur5e">
      <joint axis="0 1 0" armature="0.1" damping="1"/>
      <geom type="capsule" contype="0" conaffinity="0" group="2" rgba="0.7 0.75 0.8 1"/>
      <default class="size3">
        <joint range="-6.2832 6.2832" limited="false"/>
        <position kp="12000" kv="300" forcerange="-150 150" ctrlrange="-6.2832 6.2832"/>
        <default class="size3_elbow">
          <joint range="-3.1416 3.1416" limited="false"/>
          <position ctrlrange="-3.1416 3.1416"/>
        </default>
      </default>
      <default class="size1">
        <joint range="-6.2832 6.2832" limited="false"/>
        <position kp="4000" kv="100" forcerange="-28 28" ctrlrange="-6.2832 6.2832"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="ur5e">
      <inertial pos="0 0 0.04" mass="4.0" diaginertia="0.0044 0.0044 0.0072"/>
      <geom name="base_visual" fromto="0 0 0 0 0 0.09" size="0.065"/>
      <body name="shoulder_link" pos="0 0 0.1625" gravcomp="1">
        <inertial pos="0 0 0" mass="3.761" diaginertia="0.0103 0.0103 0.0067"/>
        <joint name="shoulder_pan" class="size3" axis="0 0 1"/>
        <geom name="shoulder_visual" fromto="0 0 -0.07 0 0 0.07" size="0.06"/>
        <body name="upper_arm_link" pos="0 0.138 0" quat="1 0 1 0" gravcomp="1">
          <inertial pos="0 0 0.2125" mass="8.058" diaginertia="0.1339 0.1339 0.0151"/>
          <joint name="shoulder_lift" class="size3"/>
          <geom name="upper_arm_visual" fromto="0 0 0 0 0 0.425" size="0.054"/>
          <body name="forearm_link" pos="0 -0.131 0.425" gravcomp="1">
            <inertial pos="0 0 0.196" mass="2.846" diaginertia="0.0312 0.0312 0.0041"/>
            <joint name="elbow" class="size3_elbow"/>
            <geom name="forearm_visual" fromto="0 0 0 0 0 0.3922" size="0.04"/>
            <body name="wrist_1_link" pos="0 0 0.3922" quat="1 0 1 0" gravcomp="1">
              <inertial pos="0 0.1263 0" mass="1.37" diaginertia="0.0026 0.0026 0.0022"/>
              <joint name="wrist_1" class="size1"/>
              <geom name="wrist_1_visual" fromto="0 0 0 0 0.1263 0" size="0.04"/>
              <body name="wrist_2_link" pos="0 0.1263 0" gravcomp="1">
                <inertial pos="0 0 0.0997" mass="1.3" diaginertia="0.0026 0.0026 0.0022"/>
                <joint name="wrist_2" class="size1" axis="0 0 1"/>
                <geom name="wrist_2_visual" fromto="0 0 0 0 0 0.0997" size="0.04"/>
                <body name="wrist_3_link" pos="0 0 0.0997" gravcomp="1">
                  <inertial pos="0 0.07 0" mass="0.365" diaginertia="0.0002 0.0002 0.0002"/>
                  <joint name="wrist_3" class="size1"/>
                  <geom name="wrist_3_visual" fromto="0 0 0 0 0.0996 0" size="0.035"/>
                  <!-- The tool flange, d6 = 0.0996 m along wrist 3's axis; its z points out. -->
                  <site name="flange" pos="0 0.0996 0" quat="0.70710678 -0.70710678 0 0" size="0.005"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="act_shoulder_pan" joint="shoulder_pan" class="size3"/>
    <position name="act_shoulder_lift" joint="shoulder_lift" class="size3"/>
    <position name="act_elbow" joint="elbow" class="size3_elbow"/>
    <position name="act_wrist_1" joint="wrist_1" class="size1"/>
    <position name="act_wrist_2" joint="wrist_2" class="size1"/>
    <position name="act_wrist_3" joint="wrist_3" class="size1"/>
  </actuator>
</mujoco>
