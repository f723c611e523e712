<!--
  A 6-DoF arm with the kinematics and link masses of a Universal Robots UR5e, with a short
  primitive gripper holding a box, for pvf_gym ("arm6"). It proves the scene contract with an
  arm that is not the iiwa: six joints, no redundancy, other names.

  Written for this project from published figures (no geometry or code copied):
  * Kinematics: the UR5e Denavit-Hartenberg parameters published by Universal Robots
    ("DH parameters for calculations of kinematics and dynamics", universal-robots.com):
    d1 = 0.1625, a2 = -0.425, a3 = -0.3922, d4 = 0.1333, d5 = 0.0997, d6 = 0.0996 m,
    alpha = pi/2, 0, 0, pi/2, -pi/2, 0. The lateral offset d4 is split over the links as on the
    real arm (shoulder 0.138, elbow -0.131, wrist 1 0.1263 m; the first two as in
    google-deepmind/mujoco_menagerie universal_robots_ur5e/ur5e.xml), which moves the housings
    where they are and leaves the kinematics those of the DH table.
  * Link masses and centres of mass: the same page, 3.761, 8.058, 2.846, 1.37, 1.3, 0.365 kg
    (17.70 kg of links; the UR5e data sheet weighs the arm at 20.6 kg, the rest is the fixed
    base, 2.9 kg here). The centres of mass are given there in the DH link frames; they are
    expressed below in this model's link frames. scripts/design_scenes.py checks the flange pose
    and every centre of mass against the DH table at random joint angles.
  * Inertias: the page publishes none for the UR5e ("negligible due to their smaller size"),
    so each link is a solid cylinder of its housing (mass m, radius r, length L; axial m r^2/2,
    transverse m (3 r^2 + L^2)/12): shoulder r 0.06 L 0.15, upper arm r 0.06 L 0.425,
    forearm r 0.04 L 0.392, wrists 1 and 2 r 0.045 L 0.12, wrist 3 r 0.0375 L 0.045.
  * Torque limits 150, 150, 150, 28, 28, 28 N m: Universal Robots, "Max. joint torques" (size 3
    joints for base, shoulder and elbow, size 1 for the wrists), as cited by mujoco_menagerie.
  * Joint ranges: +-360 deg on every joint (UR5e data sheet), the elbow +-180 deg as in
    mujoco_menagerie (the forearm cannot pass through the upper arm).
  * Joint speed limits 180 deg/s on every joint (UR5e user manual, as in the joint limits of the
    Universal Robots ROS driver's description): the numeric joint_speed_limits below, in rad/s,
    which pvf_gym reads to check the initial joint velocities an env reset is given.

  Frames. q = 0 is the UR's upright pose (UR joint angles 0, -90, 0, -90, 0, 0 deg): the arm
  stands straight up, every link frame is parallel to the base frame, so every offset is along
  z (links) or y (lateral). Joint axes are z, -y, -y, -y, z, -y, the directions of the DH
  z-axes in that pose, so q = q_UR - (0, -pi/2, 0, -pi/2, 0, 0) with the UR's own signs.

  Collision geometry: capsules and cylinders only, about the size of the housings (base
  diameter 149 mm, size 3 joints ~120 mm, size 1 joints ~90 mm). Every robot geom has
  contype=1 conaffinity=0 (see cupboard.xml for why).

  Joint dynamics (documented guesses, there is no published figure; the reasoning of
  iiwa14.xml): damping 1.0 N m s/rad on the three size 3 joints and 0.5 on the wrists, the order
  of the harmonic-drive friction felt in hand guiding (mujoco_menagerie's 200 and 15 are
  position-servo damping, not friction); armature 0.1 kg m^2 on the size 3 joints and 0.05 on
  the wrists, rotor inertia reflected through the 1:101 harmonic drives (rotor ~1e-5 and ~5e-6
  kg m^2 times 101^2). The wrist values keep the 2 ms explicit step far from stiff: the
  wrist links' own inertias are ~1e-3 kg m^2.

  Actuators: one torque motor per joint, gear 1, ctrlrange = +- the torque limit. No gravcomp
  is written here: pvf_gym's scene loader sets it when it compiles the model.

  Tool: the gripper of iiwa14.xml (stem, palm, two fingers holding a 7 cm, 0.3 kg box 0.16 m
  ahead of the flange and 0.025 m off the tool axis along the gripper's x), mounted on the
  flange with its z along the flange axis. In the home posture of arm6_cupboard.xml (tool axis
  along world +x) the gripper's x points down, as for the iiwa.
-->
<mujoco model="arm6">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="arm6">
      <joint damping="1.0" armature="0.1" range="-6.28319 6.28319"/>
      <geom contype="1" conaffinity="0" group="0" material="arm6_grey"/>
      <site group="4" size="0.01" rgba="1 0 0 1"/>
      <default class="arm6_wrist_joint">
        <joint damping="0.5" armature="0.05"/>
      </default>
      <default class="arm6_cap">
        <geom material="arm6_blue"/>
      </default>
      <default class="arm6_tool">
        <geom material="arm6_tool_dark"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="arm6_grey" rgba="0.80 0.81 0.82 1" specular="0.4" shininess="0.3"/>
    <material name="arm6_blue" rgba="0.35 0.60 0.80 1" specular="0.4" shininess="0.3"/>
    <material name="arm6_tool_dark" rgba="0.15 0.15 0.17 1" specular="0.3"/>
    <material name="arm6_object_blue" rgba="0.12 0.40 0.85 1" specular="0.2"/>
  </asset>

  <worldbody>
    <!-- The world frame is the robot base frame. -->
    <body name="arm6_base" childclass="arm6">
      <inertial pos="0 0 0.04" mass="2.9" diaginertia="0.0056 0.0056 0.0082"/>
      <geom name="arm6_base_collision" type="cylinder" pos="0 0 0.044" size="0.075 0.044"/>
      <body name="shoulder_link" pos="0 0 0.1625">
        <inertial pos="0 -0.00193 -0.02561" mass="3.761" diaginertia="0.01044 0.01044 0.00677"/>
        <!-- shoulder pan: +-360 deg, 150 N m -->
        <joint name="shoulder_pan" axis="0 0 1"/>
        <geom name="shoulder_link_collision" class="arm6_cap" type="cylinder" pos="0 0 -0.035" size="0.06 0.04"/>
        <body name="upper_arm_link" pos="0 -0.138 0">
          <inertial pos="0 0.02464 0.2125" mass="8.058" diaginertia="0.1285 0.1285 0.0145"/>
          <!-- shoulder lift: +-360 deg, 150 N m -->
          <joint name="shoulder_lift" axis="0 -1 0"/>
          <geom name="shoulder_housing_collision" class="arm6_cap" type="cylinder" pos="0 0.03 0" zaxis="0 1 0" size="0.06 0.06"/>
          <geom name="upper_arm_collision" type="capsule" fromto="0 0 0.06 0 0 0.37" size="0.05"/>
          <body name="forearm_link" pos="0 0.131 0.425">
            <inertial pos="0 -0.0195 0.2422" mass="2.846" diaginertia="0.03762 0.03762 0.00228"/>
            <!-- elbow: +-180 deg, 150 N m -->
            <joint name="elbow" axis="0 -1 0" range="-3.14159 3.14159"/>
            <geom name="elbow_housing_collision" class="arm6_cap" type="cylinder" pos="0 -0.063 0" zaxis="0 1 0" size="0.055 0.07"/>
            <geom name="forearm_collision" type="capsule" fromto="0 0 0.05 0 0 0.35" size="0.04"/>
            <body name="wrist_1_link" pos="0 0 0.3922">
              <inertial pos="0 -0.1245 0.01634" mass="1.37" diaginertia="0.00234 0.00139 0.00234"/>
              <!-- wrist 1: +-360 deg, 28 N m -->
              <joint name="wrist_1" class="arm6_wrist_joint" axis="0 -1 0"/>
              <geom name="wrist_1_collision" class="arm6_cap" type="cylinder" pos="0 -0.065 0" zaxis="0 1 0" size="0.045 0.065"/>
              <body name="wrist_2_link" pos="0 -0.1263 0">
                <inertial pos="0 -0.01634 0.0979" mass="1.3" diaginertia="0.00222 0.00222 0.00132"/>
                <!-- wrist 2: +-360 deg, 28 N m -->
                <joint name="wrist_2" class="arm6_wrist_joint" axis="0 0 1"/>
                <geom name="wrist_2_collision" class="arm6_cap" type="cylinder" pos="0 0 0.05" size="0.045 0.05"/>
                <body name="wrist_3_link" pos="0 0 0.0997">
                  <inertial pos="0 -0.098441 0" mass="0.365" diaginertia="0.00019 0.000257 0.00019"/>
                  <!-- wrist 3: +-360 deg, 28 N m -->
                  <joint name="wrist_3" class="arm6_wrist_joint" axis="0 -1 0"/>
                  <geom name="wrist_3_collision" type="cylinder" pos="0 -0.0323 0" zaxis="0 1 0" size="0.04 0.0673"/>
                  <!-- Gripper, welded to the flange (d6 = 0.0996 m along the wrist 3 axis), its z
                       along the flange axis (-y here at q = 0). -->
                  <body name="arm6_gripper" pos="0 -0.0996 0" quat="0.5 0.5 0.5 -0.5" childclass="arm6_tool">
                    <site name="wrist" pos="0 0 0"/>
                    <geom name="arm6_gripper_stem" type="cylinder" pos="0 0 0.05" size="0.025 0.05" mass="0.15"/>
                    <geom name="arm6_gripper_palm" type="box" pos="0.015 0 0.11" size="0.045 0.055 0.01" mass="0.1"/>
                    <geom name="arm6_gripper_finger_left" type="box" pos="0.025 0.0425 0.16" size="0.03 0.0075 0.04" mass="0.05"/>
                    <geom name="arm6_gripper_finger_right" type="box" pos="0.025 -0.0425 0.16" size="0.03 0.0075 0.04" mass="0.05"/>
                    <body name="object" pos="0.025 0 0.16">
                      <geom name="object" type="box" size="0.035 0.035 0.035" mass="0.3" material="arm6_object_blue"/>
                      <site name="object" pos="0 0 0"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <custom>
    <!-- rad/s, in joint (actuator) order: 180 deg/s each; see the header. -->
    <numeric name="joint_speed_limits" data="3.141593 3.141593 3.141593 3.141593 3.141593 3.141593"/>
  </custom>

  <actuator>
    <motor name="tau_shoulder_pan" joint="shoulder_pan" gear="1" ctrllimited="true" ctrlrange="-150 150"/>
    <motor name="tau_shoulder_lift" joint="shoulder_lift" gear="1" ctrllimited="true" ctrlrange="-150 150"/>
    <motor name="tau_elbow" joint="elbow" gear="1" ctrllimited="true" ctrlrange="-150 150"/>
    <motor name="tau_wrist_1" joint="wrist_1" gear="1" ctrllimited="true" ctrlrange="-28 28"/>
    <motor name="tau_wrist_2" joint="wrist_2" gear="1" ctrllimited="true" ctrlrange="-28 28"/>
    <motor name="tau_wrist_3" joint="wrist_3" gear="1" ctrllimited="true" ctrlrange="-28 28"/>
  </actuator>
</mujoco>
