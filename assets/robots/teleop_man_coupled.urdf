<?xml version="1.0"?>
<!--
  A palletiser-style 5-DoF arm with the Teleop-Man's link lengths, as a plain serial
  chain: q1 base yaw (z), q2 shoulder pitch and q3 elbow pitch (both about the arm
  plane's -y; 0 = link horizontal, + up), q4 wrist yaw about the forearm's z, q5 wrist
  pitch about the yawed -y. Shoulder height 0.30 m, upper arm and forearm 0.35 m.

  Its wrist position is exactly the palletiser's,

      p = (rho cos q1, rho sin q1, 0.30 + 0.35 sin q2 + 0.35 sin(q2 + q3)),
      rho = 0.35 cos q2 + 0.35 cos(q2 + q3),

  and kappa in the wrist frame is still eq 27 (the last two joints are the wrist), but the
  orientation is coupled to the arm: every joint turns the wrist,

      R = Rz(q1) * Ry(-(q2 + q3 + 0.6)) * Rz(q4) * Ry(-q5).

  A palletiser keeps the wrist level with a parallelogram linkage (R = Rz(q1 + q4) *
  Ry(-q5) for every q2, q3), which is a closed loop a URDF chain cannot express; here the
  wrist is mounted on the forearm at the angle that levels it with the forearm at
  q2 + q3 = -0.6 (the elbow of the old home q = (0, 0.6, -1.2, 0, 0)), so the two agree
  exactly where q2 + q3 = -0.6 and differ by a pitch of q2 + q3 + 0.6 elsewhere. Even the
  parallelogram version couples the orientation to q1, which the Teleop-Man of the paper
  does not (assets/robots/teleop_man.urdf). The unit tests of src/robot/mod.rs check the
  formulas above against this file.
-->
<robot name="teleop_man_coupled">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.30"/></geometry>
    </visual>
  </link>

  <joint name="q1" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="2.0"/>
  </joint>
  <link name="turret"/>

  <joint name="q2" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.8" upper="1.6" effort="50" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <visual>
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.35"/></geometry>
    </visual>
  </link>

  <joint name="q3" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="0.0" effort="50" velocity="2.0"/>
  </joint>
  <link name="forearm">
    <visual>
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.35"/></geometry>
    </visual>
  </link>

  <!-- The wrist mount: pitched by -0.6 rad against the forearm. -->
  <joint name="q4" type="revolute">
    <parent link="forearm"/>
    <child link="wrist_yaw"/>
    <origin xyz="0.35 0 0" rpy="0 -0.6 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="20" velocity="3.0"/>
  </joint>
  <link name="wrist_yaw">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.05"/></geometry>
    </visual>
  </link>

  <joint name="q5" type="revolute">
    <parent link="wrist_yaw"/>
    <child link="wrist"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0" upper="2.0" effort="20" velocity="3.0"/>
  </joint>
  <link name="wrist">
    <visual>
      <origin xyz="0.055 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.11"/></geometry>
    </visual>
  </link>
</robot>
