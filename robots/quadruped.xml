<!-- A Go2-class quadruped (leglab robot id "quadruped"). Dimensions, masses and limits follow the
     published figures for Unitree's Go2 (about 15 kg, thigh and calf 0.213 m); it is not Unitree's model. -->
<mujoco model="leglab_quadruped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>

  <default>
    <default class="robot">
      <geom contype="0" conaffinity="1" condim="3" friction="0.8 0.02 0.01" rgba="0.25 0.27 0.3 1"/>
      <joint damping="0.1" armature="0.01"/>
      <position forcelimited="true" inheritrange="1"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-1.0472 1.0472"/>
        <position kp="40" kv="1.0" forcerange="-23.7 23.7"/>
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="-1.5708 3.4907"/>
        <position kp="40" kv="1.0" forcerange="-23.7 23.7"/>
      </default>
      <default class="hip_rear">
        <joint axis="0 1 0" range="-0.5236 4.5379"/>
        <position kp="40" kv="1.0" forcerange="-23.7 23.7"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="-2.7227 -0.83776"/>
        <position kp="40" kv="1.0" forcerange="-45.43 45.43"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.022" priority="1" condim="3" friction="0.8 0.02 0.01" rgba="0.1 0.1 0.1 1"/>
        <site type="sphere" size="0.03" rgba="0 0 0 0"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.17" rgba="0.75 0.75 0.78 1"/>
      </default>
      <default class="calf">
        <geom type="capsule" size="0.013" fromto="0 0 0 0 0 -0.19" rgba="0.2 0.2 0.22 1"/>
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
    <body name="trunk" pos="0 0 0.33" childclass="robot">
      <freejoint name="root"/>
      <inertial pos="0.0211 0 -0.0054" mass="6.921" diaginertia="0.0245 0.0981 0.107"/>
      <geom name="trunk" type="box" size="0.19 0.047 0.057" rgba="0.85 0.85 0.88 1"/>
      <geom name="head" type="box" size="0.03 0.04 0.03" pos="0.22 0 0.01" rgba="0.15 0.15 0.15 1"/>
      <site name="imu" pos="-0.0257 0 0.0042"/>
      <site name="trunk_touch" type="box" size="0.2 0.055 0.065" rgba="0 0 0 0"/>
      <!-- legs: FL, FR, RL, RR; y sign = side -->
      <body name="FL_hip" pos="0.1934 0.0465 0">
        <inertial pos="-0.0054 0.0019 -0.0001" mass="0.678" diaginertia="0.00048 0.00088 0.0006"/>
        <joint name="FL_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.046 0.02" pos="0 0.055 0" zaxis="0 1 0" rgba="0.2 0.2 0.22 1"/>
        <body name="FL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.0037 -0.0223 -0.0327" mass="1.152" diaginertia="0.00584 0.0058 0.00103"/>
          <joint name="FL_thigh_joint" class="hip"/>
          <geom name="FL_thigh" class="thigh"/>
          <site name="FL_thigh_touch" type="capsule" size="0.024" fromto="0 0 -0.03 0 0 -0.17" rgba="0 0 0 0"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.0055 -0.001 -0.115" mass="0.194" diaginertia="0.00108 0.0011 0.00004"/>
            <joint name="FL_calf_joint" class="knee"/>
            <geom name="FL_calf" class="calf"/>
            <geom name="FL_foot" class="foot" pos="0 0 -0.213"/>
            <site name="FL_foot" class="foot" pos="0 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.1934 -0.0465 0">
        <inertial pos="-0.0054 -0.0019 -0.0001" mass="0.678" diaginertia="0.00048 0.00088 0.0006"/>
        <joint name="FR_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.046 0.02" pos="0 -0.055 0" zaxis="0 1 0" rgba="0.2 0.2 0.22 1"/>
        <body name="FR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.0037 0.0223 -0.0327" mass="1.152" diaginertia="0.00584 0.0058 0.00103"/>
          <joint name="FR_thigh_joint" class="hip"/>
          <geom name="FR_thigh" class="thigh"/>
          <site name="FR_thigh_touch" type="capsule" size="0.024" fromto="0 0 -0.03 0 0 -0.17" rgba="0 0 0 0"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.0055 0.001 -0.115" mass="0.194" diaginertia="0.00108 0.0011 0.00004"/>
            <joint name="FR_calf_joint" class="knee"/>
            <geom name="FR_calf" class="calf"/>
            <geom name="FR_foot" class="foot" pos="0 0 -0.213"/>
            <site name="FR_foot" class="foot" pos="0 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.1934 0.0465 0">
        <inertial pos="0.0054 0.0019 -0.0001" mass="0.678" diaginertia="0.00048 0.00088 0.0006"/>
        <joint name="RL_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.046 0.02" pos="0 0.055 0" zaxis="0 1 0" rgba="0.2 0.2 0.22 1"/>
        <body name="RL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.0037 -0.0223 -0.0327" mass="1.152" diaginertia="0.00584 0.0058 0.00103"/>
          <joint name="RL_thigh_joint" class="hip_rear"/>
          <geom name="RL_thigh" class="thigh"/>
          <site name="RL_thigh_touch" type="capsule" size="0.024" fromto="0 0 -0.03 0 0 -0.17" rgba="0 0 0 0"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.0055 -0.001 -0.115" mass="0.194" diaginertia="0.00108 0.0011 0.00004"/>
            <joint name="RL_calf_joint" class="knee"/>
            <geom name="RL_calf" class="calf"/>
            <geom name="RL_foot" class="foot" pos="0 0 -0.213"/>
            <site name="RL_foot" class="foot" pos="0 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.1934 -0.0465 0">
        <inertial pos="0.0054 -0.0019 -0.0001" mass="0.678" diaginertia="0.00048 0.00088 0.0006"/>
        <joint name="RR_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.046 0.02" pos="0 -0.055 0" zaxis="0 1 0" rgba="0.2 0.2 0.22 1"/>
        <body name="RR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.0037 0.0223 -0.0327" mass="1.152" diaginertia="0.00584 0.0058 0.00103"/>
          <joint name="RR_thigh_joint" class="hip_rear"/>
          <geom name="RR_thigh" class="thigh"/>
          <site name="RR_thigh_touch" type="capsule" size="0.024" fromto="0 0 -0.03 0 0 -0.17" rgba="0 0 0 0"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.0055 0.001 -0.115" mass="0.194" diaginertia="0.00108 0.0011 0.00004"/>
            <joint name="RR_calf_joint" class="knee"/>
            <geom name="RR_calf" class="calf"/>
            <geom name="RR_foot" class="foot" pos="0 0 -0.213"/>
            <site name="RR_foot" class="foot" pos="0 0 -0.213"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="FL_hip" joint="FL_hip_joint" class="abduction"/>
    <position name="FL_thigh" joint="FL_thigh_joint" class="hip"/>
    <position name="FL_calf" joint="FL_calf_joint" class="knee"/>
    <position name="FR_hip" joint="FR_hip_joint" class="abduction"/>
    <position name="FR_thigh" joint="FR_thigh_joint" class="hip"/>
    <position name="FR_calf" joint="FR_calf_joint" class="knee"/>
    <position name="RL_hip" joint="RL_hip_joint" class="abduction"/>
    <position name="RL_thigh" joint="RL_thigh_joint" class="hip_rear"/>
    <position name="RL_calf" joint="RL_calf_joint" class="knee"/>
    <position name="RR_hip" joint="RR_hip_joint" class="abduction"/>
    <position name="RR_thigh" joint="RR_thigh_joint" class="hip_rear"/>
    <position name="RR_calf" joint="RR_calf_joint" class="knee"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <velocimeter name="local_linvel" site="imu"/>
    <framezaxis name="upvector" objtype="site" objname="imu"/>
    <touch name="FL_touch" site="FL_foot"/>
    <touch name="FR_touch" site="FR_foot"/>
    <touch name="RL_touch" site="RL_foot"/>
    <touch name="RR_touch" site="RR_foot"/>
    <touch name="trunk_touch" site="trunk_touch"/>
    <touch name="FL_thigh_touch" site="FL_thigh_touch"/>
    <touch name="FR_thigh_touch" site="FR_thigh_touch"/>
    <touch name="RL_thigh_touch" site="RL_thigh_touch"/>
    <touch name="RR_thigh_touch" site="RR_thigh_touch"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.30 1 0 0 0  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"
         ctrl="0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"/>
  </keyframe>
</mujoco>
