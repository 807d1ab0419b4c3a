<!--
  Franka-Panda-like 7-joint arm, the cell's default robot (`robot.builtin = "panda"`). Link
  offsets, joint axes and joint limits are the Panda's (as in mujoco_menagerie/franka_emika_panda);
  masses are the Panda's, inertias simplified. Arm geoms are visual only. The cell mounts the F/T
  sensor and grinding head at the frame "flange" (assets/grinding_tool.xml) and sets the solver
  options (assets/cell.xml). See assets/README.md for every parameter.
-->
<mujoco model="panda_arm">
  <compiler angle="radian" autolimits="true"/>

  <!-- The arm joints carry their Panda ranges but no limit constraints (limited="false"): the
       IK clips every joint target to the actuator's ctrlrange, which is the same range, so a
       limit row could never act, and the 7 rows cost MJX 1.41x in speed (docs/results.md, The step's levers). -->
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
                    <!-- The flange: 0.107 m from the joint-7 axis origin, as on the Panda. The cell
                         mounts the F/T sensor and the grinding head here (assets/grinding_tool.xml).
                         A frame, not a site: it compiles to nothing, so the cell holds the sites
                         it always held. -->
                    <frame name="flange" pos="0 0 0.107"/>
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
  </actuator>

</mujoco>
