<?xml version="1.0"?>
<!--
  finger3: a small 3-DOF robot finger, shipped with closedchain (robot = "finger").

  Chain palm -> fingertip: abduction (about the palm's radial x axis: the finger swings
  sideways, along y), proximal_flexion and distal_flexion (about -y: positive angles curl
  the finger towards -x, the palm's centre). At q = 0 the finger stands straight up
  (+z, the palm normal) from its knuckle at x = 0.09 m of the palm frame; placing three
  copies turned by 0, 120 and 240 deg about the palm normal gives a three-finger hand.

  Geometry (m): knuckle a cylinder r 0.010, length 0.010 (z 0 .. 0.010 of its frame);
  proximal a capsule r 0.009 whose end-cap centres are 0.050 apart (z 0 .. 0.050);
  distal a capsule r 0.008, cap centres 0.040 apart (z 0 .. 0.040); the fingertip frame
  is the apex of the distal cap, z = 0.040 + 0.008 = 0.048 (the contact point).

  Inertials: solid aluminium, density 2700 kg/m^3, centre of mass at the solid's centre,
  axes the link's (the solids are symmetric about z). Cylinder (r, h):
  m = rho pi r^2 h, Ixx = Iyy = m (3 r^2 + h^2) / 12, Izz = m r^2 / 2. Capsule (r, cap
  centres h apart): cylinder m_c = rho pi r^2 h and two hemispheres m_h = rho 2/3 pi r^3
  each, m = m_c + 2 m_h, Izz = m_c r^2 / 2 + 2 m_h (2/5) r^2,
  Ixx = Iyy = m_c (h^2 / 12 + r^2 / 4) + 2 m_h (2/5 r^2 + h^2 / 4 + 3 h r / 8)
  (each hemisphere: 83/320 m_h r^2 about its own centre of mass, 3 r / 8 from its flat
  face, moved by Steiner's theorem). Values to 6 significant digits;
  tests/test_fingers3d.py recomputes them from these dimensions.

  Limits: joint ranges of a human-like finger; effort 1.0 N m and velocity 6 rad/s per
  joint, of the order of small robot hands' finger actuators (e.g. 0.7 N m, 6-7 rad/s).
  The palm (a disc r 0.10, 0.010 thick, under z = 0) is fixed: it carries no dynamics.
-->
<robot name="finger3">
  <link name="palm">
    <inertial>
      <origin xyz="0 0 -0.005"/>
      <mass value="0.848230"/>
      <inertia ixx="0.00212764" iyy="0.00212764" izz="0.00424115" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.005"/>
      <geometry><cylinder radius="0.1" length="0.01"/></geometry>
    </visual>
  </link>

  <joint name="abduction" type="revolute">
    <parent link="palm"/>
    <child link="knuckle"/>
    <origin xyz="0.09 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="1.0" velocity="6.0"/>
  </joint>

  <link name="knuckle">
    <inertial>
      <origin xyz="0 0 0.005"/>
      <mass value="0.00848230"/>
      <inertia ixx="2.82743e-07" iyy="2.82743e-07" izz="4.24115e-07" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.005"/>
      <geometry><cylinder radius="0.01" length="0.01"/></geometry>
    </visual>
  </link>

  <joint name="proximal_flexion" type="revolute">
    <parent link="knuckle"/>
    <child link="proximal"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.35" upper="1.6" effort="1.0" velocity="6.0"/>
  </joint>

  <link name="proximal">
    <inertial>
      <origin xyz="0 0 0.025"/>
      <mass value="0.0425981"/>
      <inertia ixx="1.46640e-05" iyy="1.46640e-05" izz="1.65844e-06" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025"/>
      <geometry><cylinder radius="0.009" length="0.05"/></geometry>
    </visual>
    <visual>
      <geometry><sphere radius="0.009"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0.05"/>
      <geometry><sphere radius="0.009"/></geometry>
    </visual>
  </link>

  <joint name="distal_flexion" type="revolute">
    <parent link="proximal"/>
    <child link="distal"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="1.75" effort="1.0" velocity="6.0"/>
  </joint>

  <link name="distal">
    <inertial>
      <origin xyz="0 0 0.02"/>
      <mass value="0.0275053"/>
      <inertia ixx="6.40207e-06" iyy="6.40207e-06" izz="8.43109e-07" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><cylinder radius="0.008" length="0.04"/></geometry>
    </visual>
    <visual>
      <geometry><sphere radius="0.008"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><sphere radius="0.008"/></geometry>
    </visual>
  </link>

  <joint name="fingertip_joint" type="fixed">
    <parent link="distal"/>
    <child link="fingertip"/>
    <origin xyz="0 0 0.048" rpy="0 0 0"/>
  </joint>

  <link name="fingertip"/>
</robot>
