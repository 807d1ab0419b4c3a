<!-- A KUKA-LBR-iiwa-14-like 7-joint arm, as a user might write it: degrees, torque motors,
     no gravity compensation, colliding geoms, an own floor and options. -->
<mujoco model="iiwa_like">
  <compiler angle="degree"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <default>
    <joint damping="0.5" armature="0.1"/>
    <geom type="capsule" rgba="1 0.5 0 1"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="3 3 0.1"/>
    <body name="iiwa_base">
      <geom fromto="0 0 0 0 0 0.15" size="0.09" mass="5"/>
      <body name="l1" pos="0 0 0.1575">
        <joint name="a1" axis="0 0 1" range="-170 170"/>
        <geom fromto="0 0 0 0 0 0.2" size="0.08" mass="4"/>
        <body name="l2" pos="0 0 0.2025">
          <joint name="a2" axis="0 1 0" range="-120 120"/>
          <geom fromto="0 0 0 0 0 0.2" size="0.08" mass="4"/>
          <body name="l3" pos="0 0 0.2045">
            <joint name="a3" axis="0 0 1" range="-170 170"/>
            <geom fromto="0 0 0 0 0 0.2" size="0.07" mass="3"/>
            <body name="l4" pos="0 0 0.2155">
              <joint name="a4" axis="0 -1 0" range="-120 120"/>
              <geom fromto="0 0 0 0 0 0.18" size="0.07" mass="2.7"/>
              <body name="l5" pos="0 0 0.1845">
                <joint name="a5" axis="0 0 1" range="-170 170"/>
                <geom fromto="0 0 0 0 0 0.2" size="0.06" mass="1.7"/>
                <body name="l6" pos="0 0 0.2155">
                  <joint name="a6" axis="0 1 0" range="-120 120"/>
                  <geom fromto="0 0 0 0 0 0.06" size="0.06" mass="1.8"/>
                  <body name="l7" pos="0 0 0.081">
                    <joint name="a7" axis="0 0 1" range="-175 175"/>
                    <geom fromto="0 0 0 0 0 0.045" size="0.04" mass="0.3"/>
                    <site name="media_flange" pos="0 0 0.045"/>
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
    <motor name="m1" joint="a1" ctrlrange="-320 320"/>
    <motor name="m2" joint="a2" ctrlrange="-320 320"/>
    <motor name="m3" joint="a3" ctrlrange="-176 176"/>
    <motor name="m4" joint="a4" ctrlrange="-176 176"/>
    <motor name="m5" joint="a5" ctrlrange="-110 110"/>
    <motor name="m6" joint="a6" ctrlrange="-40 40"/>
    <motor name="m7" joint="a7" ctrlrange="-40 40"/>
  </actuator>
</mujoco>
