<!--
  pvf_gym scene (Fork-v0, written by scripts/design_fork.py from cupboard.xml):
  the same cupboard, arm and home pose, with three goals side by side in the lower
  compartment (y = -0.03, 0.06, 0.15 m) instead of one per shelf.
  Original description: a KUKA LBR iiwa 14 on a pedestal in front of a cupboard with an upper and a
  lower compartment (the pilot-study task of Raiola et al., ISIC 2015, Fig. 3).

  Frames and units: SI. The world frame is the robot base frame (x towards the cupboard, z up);
  the floor is at z = -0.5 m and the arm stands on a 0.5 m pedestal, so the shoulder (J2) is at
  z = 0.36 m, half-way between the two placement heights.

  Layout (all numbers are reproduced and checked by scripts/design_scene.py):
  * cupboard: front plane x = 0.86, back x = 1.22 (0.36 deep outside, 0.34 inside), sides
    y = +-0.30 (0.56 wide inside), boards 0.02 thick, from the floor to z = 0.76.
    Below the lower shelf the cupboard is closed by a front panel (cupboard_plinth).
    lower compartment: shelf top z = 0.12, ceiling z = 0.42 (0.30 clear)
    upper compartment: shelf top z = 0.44, ceiling z = 0.74 (0.30 clear)
  * start (wrist at home): beside the -y side wall, object level with the cupboard's depth, so a
    straight push from the start to either goal drives the object through that wall.
  * goal_<task>: wrist at placement; place_<task>: object centre at placement
    (= goal + (0.16, 0, -0.025), the object offset at the home orientation).

  Collision filtering. Robot, gripper and object geoms have contype=1 conaffinity=0, cupboard
  geoms contype=0 conaffinity=1, everything else (floor, pedestal) contype=0 conaffinity=0.
  MuJoCo makes a contact between two geoms only if (contype1 & conaffinity2) or
  (contype2 & conaffinity1) is non-zero, so the ONLY possible contacts are robot-or-object vs
  cupboard: no self-collision, no floor contact, no cupboard-cupboard pair. All margins are 0,
  so data.ncon > 0 after collision detection means exactly "the robot touches the cupboard",
  which the env counts with an O(1) check per physics step. tests/test_scene.py checks it.

  Integrator: Euler. The env splits mj_step into mj_step1 / mj_step2 to run the controller in
  between at 500 Hz; the MuJoCo documentation (Programming > Simulation) says this split only
  works with Euler (RK4 evaluates the dynamics, and would need the control law, several times
  per step). Euler also integrates joint damping implicitly.
-->
<mujoco model="pvf_cupboard">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler"/>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="-120" elevation="-25"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <quality shadowsize="2048"/>
    <map znear="0.02"/>
  </visual>

  <default>
    <default class="cupboard">
      <geom type="box" contype="0" conaffinity="1" group="0" material="wood"/>
    </default>
    <default class="scenery">
      <geom contype="0" conaffinity="0" group="0"/>
    </default>
    <default class="marker">
      <site type="sphere" size="0.015" group="4" rgba="0.1 0.8 0.2 0.6"/>
    </default>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.75 0.82 0.90" rgb2="0.35 0.40 0.48" width="256" height="256"/>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.70 0.70 0.68" rgb2="0.62 0.62 0.60" width="512" height="512"/>
    <material name="floor" texture="floor_tex" texrepeat="8 8" reflectance="0.05"/>
    <material name="wood" rgba="0.78 0.62 0.42 1" specular="0.1" shininess="0.1"/>
    <material name="wood_dark" rgba="0.62 0.47 0.30 1" specular="0.1" shininess="0.1"/>
    <material name="pedestal" rgba="0.30 0.32 0.35 1" specular="0.2"/>
  </asset>

  <include file="iiwa14.xml"/>

  <worldbody>
    <light name="key" pos="0.2 -1.5 2.5" dir="0.2 0.5 -1" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill" pos="-1.5 1.0 2.0" dir="0.6 -0.4 -1" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" class="scenery" type="plane" pos="0 0 -0.5" size="3 3 0.05" material="floor"/>
    <geom name="pedestal" class="scenery" type="box" pos="-0.05 0 -0.25" size="0.2 0.2 0.25" material="pedestal"/>

    <camera name="overview" pos="-0.4 -1.55 1.3" xyaxes="0.833 -0.553 0 0.272 0.409 0.871" fovy="45"/>
    <!-- From the side of the start pose: shows the guides in front of the cupboard. -->
    <camera name="side" pos="0.55 -2.0 1.25" xyaxes="0.994 -0.107 0 0.046 0.421 0.906" fovy="45"/>

    <!-- The cupboard: boxes in the world body, contype=0 conaffinity=1 (class cupboard). -->
    <body name="cupboard" pos="0 0 0" childclass="cupboard">
      <geom name="cupboard_side_left" pos="1.04 0.29 0.13" size="0.18 0.01 0.63"/>
      <geom name="cupboard_side_right" pos="1.04 -0.29 0.13" size="0.18 0.01 0.63"/>
      <geom name="cupboard_back" pos="1.21 0 0.13" size="0.01 0.28 0.63" material="wood_dark"/>
      <geom name="cupboard_top" pos="1.04 0 0.75" size="0.18 0.28 0.01"/>
      <geom name="cupboard_bottom" pos="1.04 0 -0.49" size="0.18 0.28 0.01"/>
      <geom name="cupboard_plinth" pos="0.87 0 -0.19" size="0.01 0.28 0.29" material="wood_dark"/>
      <geom name="cupboard_shelf_lower" pos="1.03 0 0.11" size="0.17 0.28 0.01"/>
      <geom name="cupboard_shelf_upper" pos="1.03 0 0.43" size="0.17 0.28 0.01"/>
    </body>

    <site name="start" class="marker" pos="0.62 -0.4 0.36"/>
    <site name="goal_right" class="marker" pos="0.865 -0.03 0.205"/>
    <site name="goal_centre" class="marker" pos="0.865 0.06 0.205"/>
    <site name="goal_left" class="marker" pos="0.865 0.15 0.205"/>
    <site name="place_right" class="marker" pos="1.025 -0.03 0.18" group="2" rgba="0.1 0.8 0.2 0.35" size="0.02"/>
    <site name="place_centre" class="marker" pos="1.025 0.06 0.18" group="2" rgba="0.1 0.8 0.2 0.35" size="0.02"/>
    <site name="place_left" class="marker" pos="1.025 0.15 0.18" group="2" rgba="0.1 0.8 0.2 0.35" size="0.02"/>
  </worldbody>

  <sensor>
    <!-- Counts contacts found this step. With the collision filtering above every contact is
         robot-or-object vs cupboard, so "found > 0" means "collision"; the compiled physics
         loop reads it from sensordata (computed in mj_step1) instead of data.ncon. -->
    <contact name="cupboard_contact" data="found"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="-0.63729447 0.90782005 -0.07034999 -1.36811234 -0.87046736 -0.96444711 -0.90500164"/>
  </keyframe>
</mujoco>
