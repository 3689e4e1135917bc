<!--
  dbfc-gym humanoid: a torque-controlled biped in the spirit of the Sarcos Primus used by
  Stephens & Atkeson (2010). About 1.61 m tall and 75.6 kg; 23 torque motors.

  Conventions: x forward, y left, z up; SI units. Every body carries an explicit <inertial>
  so that MuJoCo (the plant) and Pinocchio (the controller's model, built from this same file)
  see identical mass properties. Primitive geoms only. One joint per body: Pinocchio's MJCF
  parser then maps each MuJoCo joint to one revolute joint with the same order and indices.

  Only robot-vs-world contacts exist (robot geoms contype=1 conaffinity=0, floor the opposite),
  so self-collisions never perturb the dynamics that the controller predicts.
-->
<mujoco model="dbfc_humanoid">
  <compiler angle="radian" autolimits="true"/>
  <!-- implicitfast integrates joint damping implicitly: stable at 2 ms with the low
       armature of electric/hydraulic actuators. -->
  <option timestep="0.002" integrator="implicitfast" cone="pyramidal"/>

  <default>
    <joint type="hinge" armature="0.02" damping="0.5" limited="true"/>
    <geom contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001" rgba="0.7 0.7 0.75 1"/>
    <motor ctrllimited="true"/>
    <site size="0.01" rgba="1 0.2 0.2 1"/>
    <default class="leg_big">
      <joint armature="0.05" damping="1.0"/>
    </default>
    <default class="foot">
      <geom rgba="0.25 0.25 0.3 1" solref="0.008 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.3 0.4 0.5" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 -2 4" dir="0 0.5 -1" directional="true"/>
    <geom name="floor" type="plane" size="20 20 0.1" material="grid" contype="0" conaffinity="1" friction="1.0 0.005 0.0001"/>

    <body name="pelvis" pos="0 0 0.96">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="11" diaginertia="0.0799 0.0477 0.0917"/>
      <geom name="pelvis" type="box" size="0.09 0.13 0.07"/>

      <!-- waist: yaw, roll, pitch -->
      <body name="waist_yaw_link" pos="0 0 0.10">
        <joint name="waist_yaw" axis="0 0 1" range="-0.8 0.8"/>
        <inertial pos="0 0 0" mass="0.8" diaginertia="0.00085 0.00085 0.00085"/>
        <body name="waist_roll_link">
          <joint name="waist_roll" axis="1 0 0" range="-0.5 0.5"/>
          <inertial pos="0 0 0" mass="0.8" diaginertia="0.00085 0.00085 0.00085"/>
          <body name="torso">
            <joint name="waist_pitch" axis="0 1 0" range="-0.6 1.2"/>
            <!-- torso with head: 26 kg, COM 0.22 m above the waist -->
            <inertial pos="0 0 0.22" mass="26" diaginertia="0.85 0.742 0.282"/>
            <geom name="torso" type="box" pos="0 0 0.20" size="0.10 0.15 0.20"/>
            <geom name="head" type="sphere" pos="0 0 0.50" size="0.09"/>
            <site name="mid_torso" pos="0 0 0.22"/>
            <site name="head" pos="0 0 0.50"/>

            <body name="l_shoulder_pitch_link" pos="0 0.20 0.36">
              <joint name="l_shoulder_pitch" axis="0 1 0" range="-3.0 1.2"/>
              <inertial pos="0 0 0" mass="0.5" diaginertia="0.00041 0.00041 0.00041"/>
              <body name="l_shoulder_roll_link">
                <joint name="l_shoulder_roll" axis="1 0 0" range="-0.3 2.5"/>
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.00041 0.00041 0.00041"/>
                <body name="l_upper_arm">
                  <joint name="l_shoulder_yaw" axis="0 0 1" range="-1.5 1.5"/>
                  <inertial pos="0 0 -0.14" mass="2.2" diaginertia="0.0153 0.0153 0.00176"/>
                  <geom name="l_upper_arm" type="capsule" fromto="0 0 0 0 0 -0.28" size="0.04"/>
                  <body name="l_forearm" pos="0 0 -0.28">
                    <joint name="l_elbow" axis="0 1 0" range="-2.4 0"/>
                    <inertial pos="0 0 -0.15" mass="1.6" diaginertia="0.0109 0.0109 0.00098"/>
                    <geom name="l_forearm" type="capsule" fromto="0 0 0 0 0 -0.26" size="0.035"/>
                    <geom name="l_hand" type="sphere" pos="0 0 -0.28" size="0.045"/>
                    <site name="l_hand" pos="0 0 -0.28"/>
                  </body>
                </body>
              </body>
            </body>

            <body name="r_shoulder_pitch_link" pos="0 -0.20 0.36">
              <joint name="r_shoulder_pitch" axis="0 1 0" range="-3.0 1.2"/>
              <inertial pos="0 0 0" mass="0.5" diaginertia="0.00041 0.00041 0.00041"/>
              <body name="r_shoulder_roll_link">
                <joint name="r_shoulder_roll" axis="1 0 0" range="-2.5 0.3"/>
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.00041 0.00041 0.00041"/>
                <body name="r_upper_arm">
                  <joint name="r_shoulder_yaw" axis="0 0 1" range="-1.5 1.5"/>
                  <inertial pos="0 0 -0.14" mass="2.2" diaginertia="0.0153 0.0153 0.00176"/>
                  <geom name="r_upper_arm" type="capsule" fromto="0 0 0 0 0 -0.28" size="0.04"/>
                  <body name="r_forearm" pos="0 0 -0.28">
                    <joint name="r_elbow" axis="0 1 0" range="-2.4 0"/>
                    <inertial pos="0 0 -0.15" mass="1.6" diaginertia="0.0109 0.0109 0.00098"/>
                    <geom name="r_forearm" type="capsule" fromto="0 0 0 0 0 -0.26" size="0.035"/>
                    <geom name="r_hand" type="sphere" pos="0 0 -0.28" size="0.045"/>
                    <site name="r_hand" pos="0 0 -0.28"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- legs: hip yaw, roll, pitch; knee; ankle pitch, roll -->
      <body name="l_hip_yaw_link" pos="0 0.09 -0.08">
        <joint name="l_hip_yaw" axis="0 0 1" range="-0.6 0.6"/>
        <inertial pos="0 0 0" mass="0.8" diaginertia="0.00085 0.00085 0.00085"/>
        <body name="l_hip_roll_link">
          <joint name="l_hip_roll" axis="1 0 0" range="-0.4 0.6"/>
          <inertial pos="0 0 0" mass="0.8" diaginertia="0.00085 0.00085 0.00085"/>
          <body name="l_thigh">
            <joint name="l_hip_pitch" class="leg_big" axis="0 1 0" range="-2.0 0.8"/>
            <inertial pos="0 0 -0.18" mass="7" diaginertia="0.0996 0.0996 0.0126"/>
            <geom name="l_thigh" type="capsule" fromto="0 0 0 0 0 -0.40" size="0.06"/>
            <body name="l_shin" pos="0 0 -0.40">
              <joint name="l_knee" class="leg_big" axis="0 1 0" range="0 2.4"/>
              <inertial pos="0 0 -0.17" mass="3.5" diaginertia="0.0484 0.0484 0.00354"/>
              <geom name="l_shin" type="capsule" fromto="0 0 0 0 0 -0.40" size="0.045"/>
              <body name="l_ankle_link" pos="0 0 -0.40">
                <joint name="l_ankle_pitch" class="leg_big" axis="0 1 0" range="-0.9 0.7"/>
                <inertial pos="0 0 0" mass="0.4" diaginertia="0.00024 0.00024 0.00024"/>
                <body name="l_foot">
                  <joint name="l_ankle_roll" axis="1 0 0" range="-0.4 0.4"/>
                  <inertial pos="0.03 0 -0.055" mass="1.2" diaginertia="0.00125 0.00601 0.00676"/>
                  <geom name="l_foot" class="foot" type="box" pos="0.03 0 -0.055" size="0.12 0.05 0.025"/>
                  <site name="l_sole" pos="0.03 0 -0.08"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="r_hip_yaw_link" pos="0 -0.09 -0.08">
        <joint name="r_hip_yaw" axis="0 0 1" range="-0.6 0.6"/>
        <inertial pos="0 0 0" mass="0.8" diaginertia="0.00085 0.00085 0.00085"/>
        <body name="r_hip_roll_link">
          <joint name="r_hip_roll" axis="1 0 0" range="-0.6 0.4"/>
          <inertial pos="0 0 0" mass="0.8" diaginertia="0.00085 0.00085 0.00085"/>
          <body name="r_thigh">
            <joint name="r_hip_pitch" class="leg_big" axis="0 1 0" range="-2.0 0.8"/>
            <inertial pos="0 0 -0.18" mass="7" diaginertia="0.0996 0.0996 0.0126"/>
            <geom name="r_thigh" type="capsule" fromto="0 0 0 0 0 -0.40" size="0.06"/>
            <body name="r_shin" pos="0 0 -0.40">
              <joint name="r_knee" class="leg_big" axis="0 1 0" range="0 2.4"/>
              <inertial pos="0 0 -0.17" mass="3.5" diaginertia="0.0484 0.0484 0.00354"/>
              <geom name="r_shin" type="capsule" fromto="0 0 0 0 0 -0.40" size="0.045"/>
              <body name="r_ankle_link" pos="0 0 -0.40">
                <joint name="r_ankle_pitch" class="leg_big" axis="0 1 0" range="-0.9 0.7"/>
                <inertial pos="0 0 0" mass="0.4" diaginertia="0.00024 0.00024 0.00024"/>
                <body name="r_foot">
                  <joint name="r_ankle_roll" axis="1 0 0" range="-0.4 0.4"/>
                  <inertial pos="0.03 0 -0.055" mass="1.2" diaginertia="0.00125 0.00601 0.00676"/>
                  <geom name="r_foot" class="foot" type="box" pos="0.03 0 -0.055" size="0.12 0.05 0.025"/>
                  <site name="r_sole" pos="0.03 0 -0.08"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="waist_yaw" joint="waist_yaw" ctrlrange="-150 150"/>
    <motor name="waist_roll" joint="waist_roll" ctrlrange="-150 150"/>
    <motor name="waist_pitch" joint="waist_pitch" ctrlrange="-200 200"/>
    <motor name="l_shoulder_pitch" joint="l_shoulder_pitch" ctrlrange="-80 80"/>
    <motor name="l_shoulder_roll" joint="l_shoulder_roll" ctrlrange="-80 80"/>
    <motor name="l_shoulder_yaw" joint="l_shoulder_yaw" ctrlrange="-40 40"/>
    <motor name="l_elbow" joint="l_elbow" ctrlrange="-60 60"/>
    <motor name="r_shoulder_pitch" joint="r_shoulder_pitch" ctrlrange="-80 80"/>
    <motor name="r_shoulder_roll" joint="r_shoulder_roll" ctrlrange="-80 80"/>
    <motor name="r_shoulder_yaw" joint="r_shoulder_yaw" ctrlrange="-40 40"/>
    <motor name="r_elbow" joint="r_elbow" ctrlrange="-60 60"/>
    <motor name="l_hip_yaw" joint="l_hip_yaw" ctrlrange="-100 100"/>
    <motor name="l_hip_roll" joint="l_hip_roll" ctrlrange="-200 200"/>
    <motor name="l_hip_pitch" joint="l_hip_pitch" ctrlrange="-250 250"/>
    <motor name="l_knee" joint="l_knee" ctrlrange="-300 300"/>
    <motor name="l_ankle_pitch" joint="l_ankle_pitch" ctrlrange="-200 200"/>
    <motor name="l_ankle_roll" joint="l_ankle_roll" ctrlrange="-120 120"/>
    <motor name="r_hip_yaw" joint="r_hip_yaw" ctrlrange="-100 100"/>
    <motor name="r_hip_roll" joint="r_hip_roll" ctrlrange="-200 200"/>
    <motor name="r_hip_pitch" joint="r_hip_pitch" ctrlrange="-250 250"/>
    <motor name="r_knee" joint="r_knee" ctrlrange="-300 300"/>
    <motor name="r_ankle_pitch" joint="r_ankle_pitch" ctrlrange="-200 200"/>
    <motor name="r_ankle_roll" joint="r_ankle_roll" ctrlrange="-120 120"/>
  </actuator>

  <keyframe>
    <!-- knees bent 0.6 rad (hip -0.3, ankle -0.3): feet flat, torso upright, ankles under hips;
         arms hanging with elbows slightly bent. Pelvis height puts the soles on the floor. -->
    <key name="stand" qpos="0 0 0.92427 1 0 0 0
                            0 0 0
                            0 0.15 0 -0.3   0 -0.15 0 -0.3
                            0 0 -0.3 0.6 -0.3 0   0 0 -0.3 0.6 -0.3 0"/>
    <!-- "stand" with the arms forward to hold a bucket (Lift-v0): shoulders pitched -0.36 rad,
         elbows -0.76 rad put the hand sites 0.35 m in front of the pelvis, 0.40 m apart, 1.00 m
         above the floor. Legs and pelvis as "stand", so the soles are on the floor. -->
    <key name="hold" qpos="0 0 0.92427 1 0 0 0
                           0 0 0
                           -0.36 0 0 -0.76   -0.36 0 0 -0.76
                           0 0 -0.3 0.6 -0.3 0   0 0 -0.3 0.6 -0.3 0"/>
  </keyframe>
</mujoco>
