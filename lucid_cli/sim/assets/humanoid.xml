<!--
  The 15-body, 28-hinge humanoid of AMP/ASE/HumanVLA, written for this project from the
  measured facts in reference/humanoid.md (offsets, masses, collision shapes, ranges, gains).
  Units: metres, kilograms, degrees. Each 3-DoF joint is three sequential hinges x, y, z,
  so the joint rotation is Rx(a) Ry(b) Rz(c) exactly.
  PD gains sit on position actuators (kp, kv, forcerange = torque limit); the joints carry
  no springs (MuJoCo would read Isaac Gym's stiffness/damping as passive springs).
  Stability: under uniformly random actions a PD drive saturated at its torque limit has no
  damping left, and the chain diverged at 1/120 s (measured: 9 of 10 random-action episodes).
  So 10% of each joint's kd is a passive joint damper (implicit under implicitfast, never
  clipped) and the actuator keeps kv = 0.9 kd: the unsaturated D gain is exactly kd.
  Body masses are set through geom masses (split by volume where a body has several geoms).
  Collision bits: humanoid geoms contype=2 conaffinity=1 collide with the world (contype=1,
  conaffinity=3) but not with each other; scene.py can switch self-collision on.
-->
<mujoco model="lucid_humanoid">
  <compiler angle="degree" inertiafromgeom="true" autolimits="true"/>
  <!-- humanoid.md: Euler at 1/120 s diverged with these gains; implicitfast at 1/120 s is stable -->
  <option timestep="0.008333333333333333" integrator="implicitfast"/>

  <default>
    <joint type="hinge" limited="true" stiffness="0" armature="0.02"/>
    <!-- reference contact parameters: friction 1, condim 1 on the body, 3 on hands and feet -->
    <geom condim="1" friction="1.0 0.005 0.0001" solref="0.015 1" solimp="0.9 0.99 0.003"
          contype="2" conaffinity="1" rgba="0.75 0.6 0.45 1"/>
    <default class="grip">
      <geom condim="3"/>
    </default>
    <position ctrllimited="false" forcelimited="true"/>
  </default>

  <worldbody>
    <body name="pelvis" pos="0 0 0.89">
      <freejoint name="root"/>
      <geom name="pelvis" type="sphere" size="0.09" pos="0 0 0.07" mass="6.8004"/>
      <geom name="upper_waist" type="sphere" size="0.07" pos="0 0 0.205" mass="3.1996"/>

      <body name="torso" pos="0 0 0.2362">
        <joint damping="10" name="abdomen_x" axis="1 0 0" range="-60 60"/>
        <joint damping="10" name="abdomen_y" axis="0 1 0" range="-60 90"/>
        <joint damping="10" name="abdomen_z" axis="0 0 1" range="-50 50"/>
        <geom name="torso" type="sphere" size="0.11" pos="0 0 0.12" mass="9.0394"/>
        <geom name="right_clavicle" type="capsule" size="0.045"
              fromto="-0.0060 -0.0458 0.2288 -0.0168 -0.1282 0.2376" mass="1.4853"/>
        <geom name="left_clavicle" type="capsule" size="0.045"
              fromto="-0.0060 0.0458 0.2288 -0.0168 0.1282 0.2376" mass="1.4853"/>

        <body name="head" pos="0 0 0.2239">
          <joint damping="1" name="neck_x" axis="1 0 0" range="-50 50" armature="0.01"/>
          <joint damping="1" name="neck_y" axis="0 1 0" range="-40 60" armature="0.01"/>
          <joint damping="1" name="neck_z" axis="0 0 1" range="-45 45" armature="0.01"/>
          <geom name="head" type="sphere" size="0.095" pos="0 0 0.175" mass="3.88"/>
        </body>

        <body name="right_upper_arm" pos="-0.024 -0.1831 0.2435">
          <joint damping="4" name="right_shoulder_x" axis="1 0 0" range="-180 45"/>
          <joint damping="4" name="right_shoulder_y" axis="0 1 0" range="-180 60"/>
          <joint damping="4" name="right_shoulder_z" axis="0 0 1" range="-90 90"/>
          <geom name="right_upper_arm" type="capsule" size="0.045" fromto="0 0 -0.05 0 0 -0.23" mass="1.5"/>
          <body name="right_lower_arm" pos="0 0 -0.2748">
            <joint damping="3" name="right_elbow" axis="0 1 0" range="-160 0" armature="0.01"/>
            <geom name="right_lower_arm" type="capsule" size="0.04" fromto="0 0 -0.0525 0 0 -0.1875" mass="1.0"/>
            <body name="right_hand" pos="0 0 -0.2589">
              <geom name="right_hand" class="grip" type="sphere" size="0.04" mass="0.5"/>
            </body>
          </body>
        </body>

        <body name="left_upper_arm" pos="-0.024 0.1831 0.2435">
          <joint damping="4" name="left_shoulder_x" axis="1 0 0" range="-45 180"/>
          <joint damping="4" name="left_shoulder_y" axis="0 1 0" range="-180 60"/>
          <joint damping="4" name="left_shoulder_z" axis="0 0 1" range="-90 90"/>
          <geom name="left_upper_arm" type="capsule" size="0.045" fromto="0 0 -0.05 0 0 -0.23" mass="1.5"/>
          <body name="left_lower_arm" pos="0 0 -0.2748">
            <joint damping="3" name="left_elbow" axis="0 1 0" range="-160 0" armature="0.01"/>
            <geom name="left_lower_arm" type="capsule" size="0.04" fromto="0 0 -0.0525 0 0 -0.1875" mass="1.0"/>
            <body name="left_hand" pos="0 0 -0.2589">
              <geom name="left_hand" class="grip" type="sphere" size="0.04" mass="0.5"/>
            </body>
          </body>
        </body>
      </body>

      <body name="right_thigh" pos="0 -0.0849 0">
        <joint damping="5" name="right_hip_x" axis="1 0 0" range="-60 15"/>
        <joint damping="5" name="right_hip_y" axis="0 1 0" range="-140 60"/>
        <joint damping="5" name="right_hip_z" axis="0 0 1" range="-60 35"/>
        <geom name="right_thigh" type="capsule" size="0.055" fromto="0 0 -0.06 0 0 -0.36" mass="4.5"/>
        <body name="right_shin" pos="0 0 -0.4215">
          <joint damping="5" name="right_knee" axis="0 1 0" range="0 160"/>
          <geom name="right_shin" type="capsule" size="0.05" fromto="0 0 -0.045 0 0 -0.355" mass="3.0"/>
          <body name="right_foot" pos="0 0 -0.4099">
            <joint damping="4" name="right_ankle_x" axis="1 0 0" range="-30 30" armature="0.01"/>
            <joint damping="4" name="right_ankle_y" axis="0 1 0" range="-55 55" armature="0.01"/>
            <joint damping="4" name="right_ankle_z" axis="0 0 1" range="-40 40" armature="0.01"/>
            <geom name="right_foot" class="grip" type="box" size="0.0885 0.045 0.0275" pos="0.045 0 -0.0225" mass="1.0"/>
          </body>
        </body>
      </body>

      <body name="left_thigh" pos="0 0.0849 0">
        <joint damping="5" name="left_hip_x" axis="1 0 0" range="-15 60"/>
        <joint damping="5" name="left_hip_y" axis="0 1 0" range="-140 60"/>
        <joint damping="5" name="left_hip_z" axis="0 0 1" range="-35 60"/>
        <geom name="left_thigh" type="capsule" size="0.055" fromto="0 0 -0.06 0 0 -0.36" mass="4.5"/>
        <body name="left_shin" pos="0 0 -0.4215">
          <joint damping="5" name="left_knee" axis="0 1 0" range="0 160"/>
          <geom name="left_shin" type="capsule" size="0.05" fromto="0 0 -0.045 0 0 -0.355" mass="3.0"/>
          <body name="left_foot" pos="0 0 -0.4099">
            <joint damping="4" name="left_ankle_x" axis="1 0 0" range="-30 30" armature="0.01"/>
            <joint damping="4" name="left_ankle_y" axis="0 1 0" range="-55 55" armature="0.01"/>
            <joint damping="4" name="left_ankle_z" axis="0 0 1" range="-40 40" armature="0.01"/>
            <geom name="left_foot" class="grip" type="box" size="0.0885 0.045 0.0275" pos="0.045 0 -0.0225" mass="1.0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- PD drives: kp / 0.9 kd / torque limit per joint (humanoid.md joint table; 0.1 kd is joint damping) -->
  <actuator>
    <position name="abdomen_x" joint="abdomen_x" kp="1000" kv="90" forcerange="-200 200"/>
    <position name="abdomen_y" joint="abdomen_y" kp="1000" kv="90" forcerange="-200 200"/>
    <position name="abdomen_z" joint="abdomen_z" kp="1000" kv="90" forcerange="-200 200"/>
    <position name="neck_x" joint="neck_x" kp="100" kv="9" forcerange="-50 50"/>
    <position name="neck_y" joint="neck_y" kp="100" kv="9" forcerange="-50 50"/>
    <position name="neck_z" joint="neck_z" kp="100" kv="9" forcerange="-50 50"/>
    <position name="right_shoulder_x" joint="right_shoulder_x" kp="400" kv="36" forcerange="-100 100"/>
    <position name="right_shoulder_y" joint="right_shoulder_y" kp="400" kv="36" forcerange="-100 100"/>
    <position name="right_shoulder_z" joint="right_shoulder_z" kp="400" kv="36" forcerange="-100 100"/>
    <position name="right_elbow" joint="right_elbow" kp="300" kv="27" forcerange="-70 70"/>
    <position name="left_shoulder_x" joint="left_shoulder_x" kp="400" kv="36" forcerange="-100 100"/>
    <position name="left_shoulder_y" joint="left_shoulder_y" kp="400" kv="36" forcerange="-100 100"/>
    <position name="left_shoulder_z" joint="left_shoulder_z" kp="400" kv="36" forcerange="-100 100"/>
    <position name="left_elbow" joint="left_elbow" kp="300" kv="27" forcerange="-70 70"/>
    <position name="right_hip_x" joint="right_hip_x" kp="500" kv="45" forcerange="-200 200"/>
    <position name="right_hip_y" joint="right_hip_y" kp="500" kv="45" forcerange="-200 200"/>
    <position name="right_hip_z" joint="right_hip_z" kp="500" kv="45" forcerange="-200 200"/>
    <position name="right_knee" joint="right_knee" kp="500" kv="45" forcerange="-150 150"/>
    <position name="right_ankle_x" joint="right_ankle_x" kp="400" kv="36" forcerange="-90 90"/>
    <position name="right_ankle_y" joint="right_ankle_y" kp="400" kv="36" forcerange="-90 90"/>
    <position name="right_ankle_z" joint="right_ankle_z" kp="400" kv="36" forcerange="-90 90"/>
    <position name="left_hip_x" joint="left_hip_x" kp="500" kv="45" forcerange="-200 200"/>
    <position name="left_hip_y" joint="left_hip_y" kp="500" kv="45" forcerange="-200 200"/>
    <position name="left_hip_z" joint="left_hip_z" kp="500" kv="45" forcerange="-200 200"/>
    <position name="left_knee" joint="left_knee" kp="500" kv="45" forcerange="-150 150"/>
    <position name="left_ankle_x" joint="left_ankle_x" kp="400" kv="36" forcerange="-90 90"/>
    <position name="left_ankle_y" joint="left_ankle_y" kp="400" kv="36" forcerange="-90 90"/>
    <position name="left_ankle_z" joint="left_ankle_z" kp="400" kv="36" forcerange="-90 90"/>
  </actuator>
</mujoco>
