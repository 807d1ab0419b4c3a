<!-- The grinding cell's scene for every arm and every workpiece. The cell (grind_mjx/twin/scene.py)
     attaches into it the arm (assets/panda_arm.xml, assets/ur5e_arm.xml or a user's MJCF), the
     F/T sensor and head at the arm's flange (assets/grinding_tool.xml), and then the
     spring-mounted contact plate (assets/workpiece.xml). The options here hold whatever options
     the arm's own file sets. -->
<mujoco model="grinding_cell">
  <compiler angle="radian" autolimits="true"/>
  <!-- Solver: 3 Newton / 4 line-search iterations. Against 6 / 8 MJX ran 1.55x faster with
       the calibration and the MJX-vs-C agreement unchanged to the digits measured
       (docs/results.md, The step's levers; assets/README.md). Elliptic cones: pyramidal ones ran faster
       but put MJX and C MuJoCo 1.9 N RMS apart on the curved part. The timestep and the
       Newton iterations are set from the config (env.physics_timestep_s,
       env.solver_iterations) when the cell is loaded; the values here are their defaults. -->
  <option timestep="0.002" integrator="implicitfast" iterations="3" ls_iterations="4"
          cone="elliptic" jacobian="dense">
    <flag eulerdamp="disable"/>
  </option>
  <worldbody>
    <light name="top" pos="0.4 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.3 0.33 0.36 1" contype="0" conaffinity="0"/>
  </worldbody>
  <!-- The only contact of the cell, between the head (assets/grinding_tool.xml) and the plate
       (assets/workpiece.xml). Stiff in the normal direction (solref 4 ms = 2 timesteps,
       impedance 0.99) so that the spring mount alone sets the stiffness; soft in friction
       (solreffriction 0.2 s, elliptic cone), which removes the stick-slip chatter that a stiff
       friction constraint shows at the timestep scale while the head slides. Friction is
       overwritten per episode. -->
  <contact>
    <pair name="head_workpiece" geom1="tool/head" geom2="workpiece/surface" condim="3"
          friction="0.3 0.3 0.005 0.0001 0.0001" solref="0.004 1" solimp="0.95 0.95 0.0005"
          solreffriction="0.2 1"/>
  </contact>
</mujoco>
