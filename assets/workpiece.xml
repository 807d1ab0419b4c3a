<!-- The spring-mounted contact plate that every workpiece is seen through. A part is data
     (grind_mjx/task/surfaces.py), not a geom: the head meets this plate, whose pose follows the
     part's surface under the head every physics step, in MJX and in C MuJoCo alike. The plate
     body's body_pos / body_quat are set to the tangent plane of the undeformed surface at the point
     whose normal passes through the head's centre (not a mocap body: MJX places a mocap body's
     children from the model's static pose). Its slide joint runs along that normal, and the
     joint's spring stiffness (N/m) is the part's normal stiffness. Stiffness, damping, friction
     and the plate's pose are overwritten per environment. -->
<mujoco model="workpiece">
  <worldbody>
    <body name="plate" pos="0.5 0 0.15" gravcomp="1">
      <joint name="slide" type="slide" axis="0 0 1" stiffness="2000" damping="40" armature="0"/>
      <!-- The centre of mass at the frame's origin: 10 mm below it, the C engine's contact
           chattered (a 1e-9 m change of the start moved the force by 1 N, assets/README.md). -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.004 0.004 0.004"/>
      <!-- The plate's top face is the tangent plane; the head's contact stays near its centre. -->
      <geom name="surface" type="box" size="0.04 0.04 0.01" pos="0 0 -0.01"
            contype="0" conaffinity="0" rgba="0.55 0.6 0.7 1"/>
    </body>
  </worldbody>
</mujoco>
