<?xml version="1.0"?>
<!--
  The Teleop-Man of Li et al., "Incomplete Orientation Mapping for Teleoperation with
  One DoF Master-Slave Asymmetry" (RA-L 2020), Section V and Fig. 3, as iom-viz models it:
  the wrist position is set by the first three joints only and the wrist orientation by
  the last two only (Fig. 3's caption), so the missing rotation is eq 27,
  kappa = [cos q5, 0, -sin q5] in the wrist frame.

  A serial chain can only keep joints 1-3 from turning the wrist if they are prismatic,
  so the base is a Cartesian gantry: q1 moves the portal along the floor rails (x), q2 the
  carriage along the portal's beam (y), q3 the vertical ram (z); q1..q3 are the wrist
  centre's coordinates in the base frame, metres. At the ram's lower end, q4 turns the
  wrist about z (yaw) and q5 about the yawed -y (pitch):

      p = (q1, q2, q3),   R = Rz(q4) * Ry(-q5)

  The controlled frame is the link "wrist" (the tip of the chain). The built-in closed
  form (iom_viz::robot::TeleopMan) is this file; the unit tests of src/robot/mod.rs check
  them against each other. The visuals are plain boxes and cylinders (metres).
-->
<robot name="teleop_man">
  <link name="base_link">
    <!-- The two floor rails the portal runs on, at y = -0.55 and y = +0.55. -->
    <visual>
      <origin xyz="0.55 -0.55 0.01" rpy="0 0 0"/>
      <geometry><box size="1.0 0.04 0.02"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.55 0.55 0.01" rpy="0 0 0"/>
      <geometry><box size="1.0 0.04 0.02"/></geometry>
    </visual>
  </link>

  <!-- The portal: a beam across y at the height of 0.85 m, on two legs. -->
  <joint name="q1" type="prismatic">
    <parent link="base_link"/>
    <child link="bridge"/>
    <origin xyz="0 0 0.85" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.15" upper="0.95" effort="200" velocity="0.5"/>
  </joint>
  <link name="bridge">
    <visual>
      <geometry><box size="0.05 1.14 0.05"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 -0.55 -0.425" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.85"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0.55 -0.425" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.85"/></geometry>
    </visual>
  </link>

  <!-- The carriage, on the beam. -->
  <joint name="q2" type="prismatic">
    <parent link="bridge"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="0.4" effort="200" velocity="0.5"/>
  </joint>
  <link name="carriage">
    <visual>
      <geometry><box size="0.10 0.10 0.08"/></geometry>
    </visual>
  </link>

  <!-- The ram, through the carriage; its frame is at its lower end (the wrist centre),
       0.85 m below the beam at q3 = 0, so that q3 is the wrist centre's height. -->
  <joint name="q3" type="prismatic">
    <parent link="carriage"/>
    <child link="ram"/>
    <origin xyz="0 0 -0.85" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.05" upper="0.55" effort="200" velocity="0.5"/>
  </joint>
  <link name="ram">
    <visual>
      <origin xyz="0 0 0.525" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.95"/></geometry>
    </visual>
  </link>

  <joint name="q4" type="revolute">
    <parent link="ram"/>
    <child link="wrist_yaw"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="20" velocity="3.0"/>
  </joint>
  <link name="wrist_yaw">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.05"/></geometry>
    </visual>
  </link>

  <!-- Pitch about -y, so that eq 27's kappa has -sin q5 as its z component. -->
  <joint name="q5" type="revolute">
    <parent link="wrist_yaw"/>
    <child link="wrist"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0" upper="2.0" effort="20" velocity="3.0"/>
  </joint>
  <link name="wrist">
    <!-- The tool along the wrist's x. -->
    <visual>
      <origin xyz="0.055 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.11"/></geometry>
    </visual>
  </link>
</robot>
