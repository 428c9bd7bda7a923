<!-- Walker2d, the gym v2 model that D4RL recorded (gym 0.23.1 walker2d.xml), in local
     coordinates, with explicit legacy inertials (MuJoCo < 2.1.2 capsule rule). The right foot has
     friction 0.9 and the left 1.9, as in v2-v4. Numbers and their sources: docs/robots.md. -->
<mujoco model="walker2d">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <joint limited="true" armature="0.01" damping="0.1"/>
    <geom contype="1" conaffinity="0" condim="3" friction="0.7 0.1 0.1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="40 40 40" conaffinity="1" condim="3"/>
    <body name="torso" pos="0 0 1.25">
      <inertial pos="0 0 0" mass="3.53429174" diaginertia="0.0618501054 0.0618501054 0.00441786467"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" armature="0" damping="0" ref="1.25"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0" limited="false" armature="0" damping="0"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0.2 0 0 -0.2" size="0.05" friction="0.9 0.1 0.1"/>
      <body name="thigh" pos="0 0 -0.2">
        <inertial pos="0 0 -0.225" mass="3.92699082" diaginertia="0.0842666779 0.0842666779 0.00490873852"/>
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-2.61799 0"/>
        <geom name="thigh_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" friction="0.9 0.1 0.1"/>
        <body name="leg" pos="0 0 -0.7">
          <inertial pos="0 0 0" mass="2.71433605" diaginertia="0.0670441005 0.0670441005 0.00217146884"/>
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-2.61799 0"/>
          <geom name="leg_geom" type="capsule" fromto="0 0 0.25 0 0 -0.25" size="0.04" friction="0.9 0.1 0.1"/>
          <body name="foot" pos="0.2 0 -0.35">
            <inertial pos="-0.1 0 0.1" quat="0.7071068 0 -0.7071068 0" mass="2.94053072"
                      diaginertia="0.0192114674 0.0192114674 0.0052929553"/>
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.2 0 0.1" range="-0.785398 0.785398"/>
            <geom name="foot_geom" type="capsule" fromto="-0.2 0 0.1 0 0 0.1" size="0.06" friction="0.9 0.1 0.1"/>
          </body>
        </body>
      </body>
      <body name="thigh_left" pos="0 0 -0.2">
        <inertial pos="0 0 -0.225" mass="3.92699082" diaginertia="0.0842666779 0.0842666779 0.00490873852"/>
        <joint name="thigh_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-2.61799 0"/>
        <geom name="thigh_left_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" friction="0.9 0.1 0.1"/>
        <body name="leg_left" pos="0 0 -0.7">
          <inertial pos="0 0 0" mass="2.71433605" diaginertia="0.0670441005 0.0670441005 0.00217146884"/>
          <joint name="leg_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-2.61799 0"/>
          <geom name="leg_left_geom" type="capsule" fromto="0 0 0.25 0 0 -0.25" size="0.04" friction="0.9 0.1 0.1"/>
          <body name="foot_left" pos="0.2 0 -0.35">
            <inertial pos="-0.1 0 0.1" quat="0.7071068 0 -0.7071068 0" mass="2.94053072"
                      diaginertia="0.0192114674 0.0192114674 0.0052929553"/>
            <joint name="foot_left_joint" type="hinge" axis="0 -1 0" pos="-0.2 0 0.1" range="-0.785398 0.785398"/>
            <geom name="foot_left_geom" type="capsule" fromto="-0.2 0 0.1 0 0 0.1" size="0.06" friction="1.9 0.1 0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="thigh_joint" joint="thigh_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="leg_joint" joint="leg_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="foot_joint" joint="foot_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="thigh_left_joint" joint="thigh_left_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="leg_left_joint" joint="leg_left_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="foot_left_joint" joint="foot_left_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
