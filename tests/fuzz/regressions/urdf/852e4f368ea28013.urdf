<?xml version="1.0"?>
<!-- Yaskawa Motoman HP6 (NX100), written for hp6glue from the published dimensions
     (docs/kinematics.md, ../shared/reference/hp6.md): ROS-Industrial Yaskawa conventions
     (base_link, link_1_s ... link_6_t, flange, tool0), joint values = controller joint angles [U: verify
     at the pendant]. Lengths in m, angles in rad.
     Limits: S, L, U, R, T from the HP6 data [S]; B +-135 deg in this zero convention [U].
     Velocity limits are conservative placeholders [U] (no public HP6 value): S/L/U 150 deg/s,
     R/B 300 deg/s, T 400 deg/s. The cell configuration overrides every limit.
     Collision meshes: tools/make_hp6_meshes.py (convex envelopes sized from the kinematic dimensions).
     `base` is the controller's ROBOT coordinate frame (the ROS-Industrial convention: on the S axis at the
     height of the L axis, 0.450 m over the foot `base_link`): ROBOT/BASE RECTAN positions are in it. -->
<robot name="motoman_hp6">
  <link name="base_link">
    <visual><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/base_link.stl"/></geometry></visual>
    <collision><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/base_link.stl"/></geometry></collision>
  </link>
  <link name="link_1_s">
    <visual><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_1_s.stl"/></geometry></visual>
    <collision><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_1_s.stl"/></geometry></collision>
  </link>
  <link name="link_2_l">
    <visual><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_2_l.stl"/></geometry></visual>
    <collision><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_2_l.stl"/></geometry></collision>
  </link>
  <link name="link_3_u">
    <visual><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_3_u.stl"/></geometry></visual>
    <collision><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_3_u.stl"/></geometry></collision>
  </link>
  <link name="link_4_r">
    <visual><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_4_r.stl"/></geometry></visual>
    <collision><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_4_r.stl"/></geometry></collision>
  </link>
  <link name="link_5_b">
    <visual><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_5_b.stl"/></geometry></visual>
    <collision><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_5_b.stl"/></geometry></collision>
  </link>
  <link name="link_6_t">
    <visual><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_6_t.stl"/></geometry></visual>
    <collision><geometry><mesh filename="/work/main/.venv/lib/python3.11/site-packages/hp6glue/data/robots/motoman_hp6/meshes/link_6_t.stl"/></geometry></collision>
  </link>
  <link name="base"/>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="base_link-base" type="fixed">
    <parent link="base_link"/><child link="base"/>
    <origin xyz="0 0 0.450" rpy="0 0 0"/>
  </joint>
  <joint name="joint_1_s" type="revolute">
    <parent link="base_link"/><child link="link_1_s"/>
    <origin xyz="0 0 0.450" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="1000" velocity="2.6179938779914944"/>
  </joint>
  <joint name="joint_2_l" type="revolute">
    <parent link="link_1_s"/><child link="link_2_l"/>
    <origin xyz="0.150 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5707963267948966" upper="2.705260340591211" effort="1000" velocity="2.6179938779914944"/>
  </joint>
  <joint name="joint_3_u" type="revolute">
    <parent link="link_2_l"/><child link="link_3_u"/>
    <origin xyz="0 0 0.570" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.0543261909900767" upper="4.363323129985824" effort="1000" velocity="2.6179938779914944"/>
  </joint>
  <joint name="joint_4_r" type="revolute">
    <parent link="link_3_u"/><child link="link_4_r"/>
    <origin xyz="0.640 0 0.155" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="5.235987755982989"/>
  </joint>
  <joint name="joint_5_b" type="revolute">
    <parent link="link_4_r"/><child link="link_5_b"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1e308 0"/>
    <limit lower="-2.356194490192345" upper="2.356194490192345" effort="1000" velocity="5.235987755982989"/>
  </joint>
  <joint name="joint_6_t" type="revolute">
    <parent link="link_5_b"/><child link="link_6_t"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="6.981317007977318"/>
  </joint>
  <joint name="joint_6_t-flange" type="fixed">
    <parent link="link_6_t"/><child link="flange"/>
    <origin xyz="0.095 0 0" rpy="0 0 0"/>
  </joint>
  <!-- tool0: z out of the flange face, the controller's tool-0 frame (ROS-I convention). -->
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="3.141592653589793 -1.5707963267948966 0"/>
  </joint>
</robot>
