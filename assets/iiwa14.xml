<!--
  KUKA LBR iiwa 14 R820 with a short primitive gripper holding a box, for pvf_gym.

  Written for this project from published figures (no geometry or code copied):
  * Kinematics (joint offsets 0.1575 + 0.2025 = 0.36 m base->J2, 0.2045 + 0.2155 = 0.42 m J2->J4,
    0.1845 + 0.2155 = 0.40 m J4->J6, 0.081 + 0.045 = 0.126 m J6->flange), link masses, centres of
    mass and principal inertias: the iiwa14 model of Drake,
    RobotLocomotion/drake manipulation/models/iiwa_description/urdf/iiwa14_primitive_collision.urdf,
    and the MJCF derived from it in google-deepmind/mujoco_menagerie kuka_iiwa_14/iiwa14.xml.
    Both give base 5 kg and links 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2 kg: 30.61 kg in total,
    within about 2 % of the ~30 kg weight of the KUKA data sheet.
  * Joint position limits (+-170, +-120, +-170, +-120, +-170, +-120, +-175 deg) and torque limits
    (320, 320, 176, 176, 110, 40, 40 N m): the KUKA LBR iiwa technical data sheet, as encoded in
    the Drake URDF above (effort / lower / upper) and cited by the menagerie README.
  * Joint speed limits (85, 85, 100, 75, 130, 135, 135 deg/s), the numeric joint_speed_limits
    below in rad/s: the same Drake URDF (velocity), taken from the KUKA LBR iiwa brochure's axis
    data as its iiwa_description README records. MJCF has no joint speed attribute; pvf_gym reads
    this numeric to check the initial joint velocities an env reset is given.

  Frames. All link frames are parallel to the base frame when q = 0 (the arm stands straight up),
  so every body offset is along +z. The centres of mass and inertias of the sources, which use
  rotated link frames, were rotated into these frames; all those rotations are multiples of
  90 deg, so the principal axes stay aligned and only the entries are permuted. Joint axes are
  z, y, z, -y, z, y, z, which reproduces the sign convention of the real arm (elbow up is
  q2 > 0, q4 < 0 when reaching along +x).

  Collision geometry: capsules, cylinders and boxes only, slightly larger than the housings.
  Every robot geom has contype=1 conaffinity=0 (see cupboard.xml for why).

  Joint dynamics (documented guesses, there is no published figure):
  * damping 1.0 N m s/rad on J1-J4 and 0.5 on J5-J7: the order of the harmonic-drive friction
    that a torque-controlled iiwa in gravity compensation feels; Drake uses 0.5 on all joints.
    The Euler integrator treats it implicitly, so it costs no stability.
  * armature 0.1 kg m^2 on J1-J4 and 0.05 on J5-J7: rotor inertia reflected through gear ratios
    of about 100-160 (rotor ~5e-6 kg m^2 times ratio^2). It matters for the distal joints, whose
    link inertias (~1e-3 kg m^2) would otherwise make the 2 ms explicit step stiff.

  Actuators: one torque motor per joint, gear 1, ctrlrange = +- the torque limit. No gravcomp
  is written here: pvf_gym's scene loader sets gravcomp on every body from joint 1 down and
  actgravcomp on the joints when it compiles the model, so MuJoCo adds exactly g(q) to the
  motors' torque (clamped with it to actfrcrange = the torque limit).

  Tool. A stem, palm and two fingers (a primitive gripper) hold a 7 cm, 0.3 kg box. The gripper
  frame is rotated about the flange axis so that, in the home posture of cupboard.xml (tool axis
  along world +x), the gripper's +x axis points down: the box is held 0.16 m ahead of the flange
  and 0.025 m below the tool axis, which lets it sit low over a shelf while the flange clears it.
-->
<mujoco model="iiwa14">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="iiwa">
      <joint damping="1.0" armature="0.1"/>
      <geom contype="1" conaffinity="0" group="0" material="iiwa_grey"/>
      <site group="4" size="0.01" rgba="1 0 0 1"/>
      <default class="wrist_joint">
        <joint damping="0.5" armature="0.05"/>
      </default>
      <default class="orange">
        <geom material="iiwa_orange"/>
      </default>
      <default class="tool">
        <geom material="tool_dark"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="iiwa_grey" rgba="0.55 0.56 0.58 1" specular="0.4" shininess="0.3"/>
    <material name="iiwa_orange" rgba="1.0 0.42 0.04 1" specular="0.4" shininess="0.3"/>
    <material name="tool_dark" rgba="0.15 0.15 0.17 1" specular="0.3"/>
    <material name="object_blue" rgba="0.12 0.40 0.85 1" specular="0.2"/>
  </asset>

  <worldbody>
    <!-- The world frame is the robot base frame: the base sits on a pedestal (see cupboard.xml). -->
    <body name="base" childclass="iiwa">
      <inertial pos="-0.1 0 0.07" mass="5" diaginertia="0.05 0.06 0.03"/>
      <geom name="base_collision" type="cylinder" pos="-0.015 0 0.07" size="0.135 0.07"/>
      <body name="link1" pos="0 0 0.1575">
        <inertial pos="0 -0.03 0.12" mass="5.76" diaginertia="0.0333 0.033 0.0123"/>
        <!-- J1: +-170 deg, 320 N m -->
        <joint name="joint1" axis="0 0 1" range="-2.96706 2.96706"/>
        <geom name="link1_collision" type="capsule" fromto="0 0 0.03 0 -0.02 0.17" size="0.095"/>
        <body name="link2" pos="0 0 0.2025">
          <inertial pos="-0.0003 0.042 0.059" mass="6.35" diaginertia="0.0305 0.011 0.0304"/>
          <!-- J2: +-120 deg, 320 N m -->
          <joint name="joint2" axis="0 1 0" range="-2.0944 2.0944"/>
          <geom name="link2_collision" class="orange" type="capsule" fromto="0 0.02 0.03 0 0.02 0.16" size="0.095"/>
          <body name="link3" pos="0 0 0.2045">
            <inertial pos="0 0.03 0.13" mass="3.5" diaginertia="0.025 0.0238 0.0076"/>
            <!-- J3: +-170 deg, 176 N m -->
            <joint name="joint3" axis="0 0 1" range="-2.96706 2.96706"/>
            <geom name="link3_collision" type="capsule" fromto="0 0 0.03 0 0.02 0.19" size="0.085"/>
            <body name="link4" pos="0 0 0.2155">
              <inertial pos="0 -0.034 0.067" mass="3.5" diaginertia="0.017 0.006 0.0164"/>
              <!-- J4: +-120 deg, 176 N m; axis -y as on the real arm -->
              <joint name="joint4" axis="0 -1 0" range="-2.0944 2.0944"/>
              <geom name="link4_collision" class="orange" type="capsule" fromto="0 -0.02 0.03 0 -0.02 0.15" size="0.085"/>
              <body name="link5" pos="0 0 0.1845">
                <inertial pos="-0.0001 -0.021 0.076" mass="3.5" diaginertia="0.01 0.0087 0.00449"/>
                <!-- J5: +-170 deg, 110 N m -->
                <joint name="joint5" class="wrist_joint" axis="0 0 1" range="-2.96706 2.96706"/>
                <geom name="link5_collision" type="capsule" fromto="0 0 0.03 0 -0.03 0.16" size="0.075"/>
                <body name="link6" pos="0 0 0.2155">
                  <inertial pos="0 0.0004 0.0006" mass="1.8" diaginertia="0.0049 0.0036 0.0047"/>
                  <!-- J6: +-120 deg, 40 N m -->
                  <joint name="joint6" class="wrist_joint" axis="0 1 0" range="-2.0944 2.0944"/>
                  <geom name="link6_collision" class="orange" type="capsule" fromto="0 -0.03 0 0 0.03 0" size="0.075"/>
                  <body name="link7" pos="0 0 0.081">
                    <inertial pos="0 0 0.02" mass="1.2" diaginertia="0.001 0.001 0.001"/>
                    <!-- J7: +-175 deg, 40 N m -->
                    <joint name="joint7" class="wrist_joint" axis="0 0 1" range="-3.05433 3.05433"/>
                    <geom name="link7_collision" type="cylinder" pos="0 0 0.0175" size="0.055 0.0275"/>
                    <!-- Gripper, welded to the flange (0.045 m above J7's origin, 0.126 m from J6).
                         Rotated +90 deg about the flange axis; see the header. -->
                    <body name="gripper" pos="0 0 0.045" quat="0.70710678 0 0 0.70710678" childclass="tool">
                      <site name="wrist" pos="0 0 0"/>
                      <geom name="gripper_stem" type="cylinder" pos="0 0 0.05" size="0.025 0.05" mass="0.15"/>
                      <geom name="gripper_palm" type="box" pos="0.015 0 0.11" size="0.045 0.055 0.01" mass="0.1"/>
                      <geom name="gripper_finger_left" type="box" pos="0.025 0.0425 0.16" size="0.03 0.0075 0.04" mass="0.05"/>
                      <geom name="gripper_finger_right" type="box" pos="0.025 -0.0425 0.16" size="0.03 0.0075 0.04" mass="0.05"/>
                      <body name="object" pos="0.025 0 0.16">
                        <geom name="object" type="box" size="0.035 0.035 0.035" mass="0.3" material="object_blue"/>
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
    </body>
  </worldbody>

  <custom>
    <!-- rad/s, in joint (actuator) order: 85, 85, 100, 75, 130, 135, 135 deg/s; see the header. -->
    <numeric name="joint_speed_limits" data="1.483530 1.483530 1.745329 1.308997 2.268928 2.356194 2.356194"/>
  </custom>

  <actuator>
    <motor name="tau1" joint="joint1" gear="1" ctrllimited="true" ctrlrange="-320 320"/>
    <motor name="tau2" joint="joint2" gear="1" ctrllimited="true" ctrlrange="-320 320"/>
    <motor name="tau3" joint="joint3" gear="1" ctrllimited="true" ctrlrange="-176 176"/>
    <motor name="tau4" joint="joint4" gear="1" ctrllimited="true" ctrlrange="-176 176"/>
    <motor name="tau5" joint="joint5" gear="1" ctrllimited="true" ctrlrange="-110 110"/>
    <motor name="tau6" joint="joint6" gear="1" ctrllimited="true" ctrlrange="-40 40"/>
    <motor name="tau7" joint="joint7" gear="1" ctrllimited="true" ctrlrange="-40 40"/>
  </actuator>
</mujoco>
