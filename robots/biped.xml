<!-- leglab's small biped (robot id "biped"), of Zerith1's class (seed 002): 12 leg joints, hip yaw, roll and
     pitch, knee, ankle pitch and roll per leg, PD gains Kp 20 and Kd 0.5 as the seed's. Seed 002 gives no
     dimensions or masses of Zerith1: these (about 5.2 kg, 0.2 m thigh and shank, 0.6 m to the hip) are ours. -->
<mujoco model="leglab_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>

  <default>
    <default class="robot">
      <geom contype="0" conaffinity="1" condim="3" friction="0.8 0.02 0.01" rgba="0.75 0.75 0.78 1"/>
      <joint damping="0.05" armature="0.01"/>
      <position forcelimited="true" inheritrange="1" kp="20" kv="0.5"/>
      <default class="yaw">
        <joint axis="0 0 1" range="-0.5 0.5"/>
        <position forcerange="-15 15"/>
      </default>
      <default class="roll">
        <joint axis="1 0 0" range="-0.4 0.4"/>
        <position forcerange="-20 20"/>
      </default>
      <!-- pitch axes: hip about -y (positive swings the thigh forward), knee and ankle about +y -->
      <default class="pitch">
        <joint axis="0 -1 0" range="-1.0 1.6"/>
        <position forcerange="-25 25"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="0.0 2.3"/>
        <position forcerange="-30 30"/>
      </default>
      <default class="ankle_pitch">
        <joint axis="0 1 0" range="-1.0 0.8"/>
        <position forcerange="-15 15"/>
      </default>
      <default class="ankle_roll">
        <joint axis="1 0 0" range="-0.4 0.4"/>
        <position forcerange="-10 10"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.025" fromto="0 0 -0.02 0 0 -0.18"/>
      </default>
      <default class="shank">
        <geom type="capsule" size="0.02" fromto="0 0 -0.02 0 0 -0.18" rgba="0.25 0.27 0.3 1"/>
      </default>
      <default class="foot">
        <geom type="box" size="0.08 0.04 0.01" pos="0.015 0 -0.035" priority="1" rgba="0.1 0.1 0.1 1"/>
        <site type="box" size="0.09 0.05 0.02" pos="0.015 0 -0.035" rgba="0 0 0 0"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.42" rgb2="0.26 0.29 0.34" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0" condim="3"/>
    <body name="trunk" pos="0 0 0.6" childclass="robot">
      <freejoint name="root"/>
      <inertial pos="0 0 0.04" mass="2.0" diaginertia="0.023 0.017 0.011"/>
      <geom name="trunk" type="box" size="0.06 0.11 0.12" pos="0 0 0.04" rgba="0.85 0.85 0.88 1"/>
      <geom name="head" type="sphere" size="0.05" pos="0 0 0.22" rgba="0.15 0.15 0.15 1"/>
      <site name="imu" pos="0 0 0"/>
      <site name="trunk_touch" type="box" size="0.07 0.12 0.2" pos="0 0 0.08" rgba="0 0 0 0"/>
      <body name="L_hip_yaw" pos="0 0.08 -0.12">
        <inertial pos="0 0 -0.02" mass="0.25" diaginertia="0.00025 0.00025 0.0002"/>
        <joint name="L_hip_yaw_joint" class="yaw"/>
        <geom type="cylinder" size="0.03 0.02" pos="0 0 -0.02" rgba="0.2 0.2 0.22 1"/>
        <body name="L_hip_roll" pos="0 0 -0.05">
          <inertial pos="0 0 0" mass="0.25" diaginertia="0.00025 0.00025 0.00025"/>
          <joint name="L_hip_roll_joint" class="roll"/>
          <geom type="cylinder" size="0.03 0.025" zaxis="1 0 0" rgba="0.2 0.2 0.22 1"/>
          <body name="L_thigh" pos="0 0 0">
            <inertial pos="0 0 -0.09" mass="0.5" diaginertia="0.0022 0.0022 0.0004"/>
            <joint name="L_hip_pitch_joint" class="pitch"/>
            <geom name="L_thigh" class="thigh"/>
            <body name="L_shank" pos="0 0 -0.2">
              <inertial pos="0 0 -0.09" mass="0.35" diaginertia="0.0015 0.0015 0.00025"/>
              <joint name="L_knee_joint" class="knee"/>
              <geom name="L_shank" class="shank"/>
              <site name="L_shank_touch" type="capsule" size="0.03" fromto="0 0 -0.02 0 0 -0.17" rgba="0 0 0 0"/>
              <body name="L_ankle" pos="0 0 -0.2">
                <inertial pos="0 0 0" mass="0.05" diaginertia="0.00003 0.00003 0.00003"/>
                <joint name="L_ankle_pitch_joint" class="ankle_pitch"/>
                <body name="L_foot" pos="0 0 0">
                  <inertial pos="0.015 0 -0.03" mass="0.2" diaginertia="0.00013 0.0004 0.00047"/>
                  <joint name="L_ankle_roll_joint" class="ankle_roll"/>
                  <geom name="L_foot" class="foot"/>
                  <site name="L_foot" class="foot"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="R_hip_yaw" pos="0 -0.08 -0.12">
        <inertial pos="0 0 -0.02" mass="0.25" diaginertia="0.00025 0.00025 0.0002"/>
        <joint name="R_hip_yaw_joint" class="yaw"/>
        <geom type="cylinder" size="0.03 0.02" pos="0 0 -0.02" rgba="0.2 0.2 0.22 1"/>
        <body name="R_hip_roll" pos="0 0 -0.05">
          <inertial pos="0 0 0" mass="0.25" diaginertia="0.00025 0.00025 0.00025"/>
          <joint name="R_hip_roll_joint" class="roll"/>
          <geom type="cylinder" size="0.03 0.025" zaxis="1 0 0" rgba="0.2 0.2 0.22 1"/>
          <body name="R_thigh" pos="0 0 0">
            <inertial pos="0 0 -0.09" mass="0.5" diaginertia="0.0022 0.0022 0.0004"/>
            <joint name="R_hip_pitch_joint" class="pitch"/>
            <geom name="R_thigh" class="thigh"/>
            <body name="R_shank" pos="0 0 -0.2">
              <inertial pos="0 0 -0.09" mass="0.35" diaginertia="0.0015 0.0015 0.00025"/>
              <joint name="R_knee_joint" class="knee"/>
              <geom name="R_shank" class="shank"/>
              <site name="R_shank_touch" type="capsule" size="0.03" fromto="0 0 -0.02 0 0 -0.17" rgba="0 0 0 0"/>
              <body name="R_ankle" pos="0 0 -0.2">
                <inertial pos="0 0 0" mass="0.05" diaginertia="0.00003 0.00003 0.00003"/>
                <joint name="R_ankle_pitch_joint" class="ankle_pitch"/>
                <body name="R_foot" pos="0 0 0">
                  <inertial pos="0.015 0 -0.03" mass="0.2" diaginertia="0.00013 0.0004 0.00047"/>
                  <joint name="R_ankle_roll_joint" class="ankle_roll"/>
                  <geom name="R_foot" class="foot"/>
                  <site name="R_foot" class="foot"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="L_hip_yaw" joint="L_hip_yaw_joint" class="yaw"/>
    <position name="L_hip_roll" joint="L_hip_roll_joint" class="roll"/>
    <position name="L_hip_pitch" joint="L_hip_pitch_joint" class="pitch"/>
    <position name="L_knee" joint="L_knee_joint" class="knee"/>
    <position name="L_ankle_pitch" joint="L_ankle_pitch_joint" class="ankle_pitch"/>
    <position name="L_ankle_roll" joint="L_ankle_roll_joint" class="ankle_roll"/>
    <position name="R_hip_yaw" joint="R_hip_yaw_joint" class="yaw"/>
    <position name="R_hip_roll" joint="R_hip_roll_joint" class="roll"/>
    <position name="R_hip_pitch" joint="R_hip_pitch_joint" class="pitch"/>
    <position name="R_knee" joint="R_knee_joint" class="knee"/>
    <position name="R_ankle_pitch" joint="R_ankle_pitch_joint" class="ankle_pitch"/>
    <position name="R_ankle_roll" joint="R_ankle_roll_joint" class="ankle_roll"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <velocimeter name="local_linvel" site="imu"/>
    <framezaxis name="upvector" objtype="site" objname="imu"/>
    <touch name="L_touch" site="L_foot"/>
    <touch name="R_touch" site="R_foot"/>
    <touch name="L_shank_touch" site="L_shank_touch"/>
    <touch name="R_shank_touch" site="R_shank_touch"/>
    <touch name="trunk_touch" site="trunk_touch"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.6 1 0 0 0  0 0 0.3 0.6 -0.3 0  0 0 0.3 0.6 -0.3 0"
         ctrl="0 0 0.3 0.6 -0.3 0  0 0 0.3 0.6 -0.3 0"/>
  </keyframe>
</mujoco>
