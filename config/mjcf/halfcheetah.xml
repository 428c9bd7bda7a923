<!-- HalfCheetah, the gym v2 model that D4RL recorded (gym 0.23.1 half_cheetah.xml), with explicit
     inertials holding the legacy capsule masses after settotalmass=14 (MuJoCo < 2.1.2 rule).
     Numbers and their sources: docs/robots.md. -->
<mujoco model="halfcheetah">
  <compiler angle="radian" coordinate="local" inertiafromgeom="false"/>
  <option timestep="0.01" gravity="0 0 -9.81"/>
  <default>
    <joint limited="true" armature="0.1" damping="0.01" stiffness="8" solimplimit="0 0.8 0.03" solreflimit="0.02 1"/>
    <geom contype="1" conaffinity="0" condim="3" friction="0.4 0.1 0.1" solimp="0.0 0.8 0.01" solref="0.02 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="40 40 40" conaffinity="1" condim="3"/>
    <body name="torso" pos="0 0 0.7">
      <inertial pos="0.149137931 0 0.0248563218" quat="0.5223011 0.4766567 0.4766567 0.5223011" mass="6.36031332"
                diaginertia="0.894453607 0.883565022 0.0176177962"/>
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 0" limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 0" limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0" limited="false" armature="0" damping="0" stiffness="0"/>
      <geom name="torso" type="capsule" fromto="-0.5 0 0 0.5 0 0" size="0.046"/>
      <geom name="head" type="capsule" pos="0.6 0 0.1" axisangle="0 1 0 0.87" size="0.046 0.15"/>
      <body name="bthigh" pos="-0.5 0 0">
        <inertial pos="0.1 0 -0.13" quat="-0.3232896 0 -0.9463001 0" mass="1.53524804"
                  diaginertia="0.0152557598 0.0152557598 0.00162429243"/>
        <joint name="bthigh" type="hinge" axis="0 1 0" pos="0 0 0" range="-0.52 1.05" stiffness="240" damping="6"/>
        <geom name="bthigh" type="capsule" pos="0.1 0 -0.13" axisangle="0 1 0 -3.8" size="0.046 0.145"/>
        <body name="bshin" pos="0.16 0 -0.25">
          <inertial pos="-0.14 0 -0.07" quat="0.5276199 0 -0.8494806 0" mass="1.58093995"
                    diaginertia="0.0166083011 0.0166083011 0.00167263446"/>
          <joint name="bshin" type="hinge" axis="0 1 0" pos="0 0 0" range="-0.785 0.785" stiffness="180" damping="4.5"/>
          <geom name="bshin" type="capsule" pos="-0.14 0 -0.07" axisangle="0 1 0 -2.03" size="0.046 0.15"/>
          <body name="bfoot" pos="-0.28 0 -0.14">
            <inertial pos="0.03 0 -0.097" quat="0.9909013 0 -0.1345903 0" mass="1.0691906"
                      diaginertia="0.00544431854 0.00544431854 0.00113120366"/>
            <joint name="bfoot" type="hinge" axis="0 1 0" pos="0 0 0" range="-0.4 0.785" stiffness="120" damping="3"/>
            <geom name="bfoot" type="capsule" pos="0.03 0 -0.097" axisangle="0 1 0 -0.27" size="0.046 0.094"/>
          </body>
        </body>
      </body>
      <body name="fthigh" pos="0.5 0 0">
        <inertial pos="-0.07 0 -0.12" quat="0.96639 0 0.2570806 0" mass="1.42558747"
                  diaginertia="0.0123185013 0.0123185013 0.00150827154"/>
        <joint name="fthigh" type="hinge" axis="0 1 0" pos="0 0 0" range="-1 0.7" stiffness="180" damping="4.5"/>
        <geom name="fthigh" type="capsule" pos="-0.07 0 -0.12" axisangle="0 1 0 0.52" size="0.046 0.133"/>
        <body name="fshin" pos="-0.14 0 -0.24">
          <inertial pos="0.065 0 -0.09" quat="0.9553365 0 -0.2955202 0" mass="1.17885117"
                    diaginertia="0.00716269974 0.00716269974 0.00124722454"/>
          <joint name="fshin" type="hinge" axis="0 1 0" pos="0 0 0" range="-1.2 0.87" stiffness="120" damping="3"/>
          <geom name="fshin" type="capsule" pos="0.065 0 -0.09" axisangle="0 1 0 -0.6" size="0.046 0.106"/>
          <body name="ffoot" pos="0.13 0 -0.18">
            <inertial pos="0.045 0 -0.07" quat="0.9553365 0 -0.2955202 0" mass="0.84986945"
                      diaginertia="0.00289975457 0.00289975457 0.00089916188"/>
            <joint name="ffoot" type="hinge" axis="0 1 0" pos="0 0 0" range="-0.5 0.5" stiffness="60" damping="1.5"/>
            <geom name="ffoot" type="capsule" pos="0.045 0 -0.07" axisangle="0 1 0 -0.6" size="0.046 0.07"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="bthigh" joint="bthigh" gear="120"/>
    <motor name="bshin" joint="bshin" gear="90"/>
    <motor name="bfoot" joint="bfoot" gear="60"/>
    <motor name="fthigh" joint="fthigh" gear="120"/>
    <motor name="fshin" joint="fshin" gear="60"/>
    <motor name="ffoot" joint="ffoot" gear="30"/>
  </actuator>
</mujoco>
