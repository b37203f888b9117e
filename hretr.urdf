<?xml version="1.0"?>
<robot name="hretr">
  <link name="base">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.2" length="0.01"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <link name="module1_cross"/>
  <joint name="module1_y" type="revolute">
    <parent link="base"/>
    <child link="module1_cross"/>
    <origin xyz="0 0 0.2" rpy="0 0 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module1">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.175" length="0.01"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="module1_x" type="revolute">
    <parent link="module1_cross"/>
    <child link="module1"/>
    <origin xyz="0 0 0" rpy="0 0 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module2_cross"/>
  <joint name="module2_y" type="revolute">
    <parent link="module1"/>
    <child link="module2_cross"/>
    <origin xyz="0 0 0.2" rpy="0 0 1.0471975511965976"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module2">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.01"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="module2_x" type="revolute">
    <parent link="module2_cross"/>
    <child link="module2"/>
    <origin xyz="0 0 0" rpy="0 0 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module3_cross"/>
  <joint name="module3_y" type="revolute">
    <parent link="module2"/>
    <child link="module3_cross"/>
    <origin xyz="0 0 0.2" rpy="0 0 1.0471975511965976"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module3">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.125" length="0.01"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="module3_x" type="revolute">
    <parent link="module3_cross"/>
    <child link="module3"/>
    <origin xyz="0 0 0" rpy="0 0 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module4_cross"/>
  <joint name="module4_y" type="revolute">
    <parent link="module3"/>
    <child link="module4_cross"/>
    <origin xyz="0 0 0.2" rpy="0 0 1.0471975511965976"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module4">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.01"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="module4_x" type="revolute">
    <parent link="module4_cross"/>
    <child link="module4"/>
    <origin xyz="0 0 0" rpy="0 0 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module5_cross"/>
  <joint name="module5_y" type="revolute">
    <parent link="module4"/>
    <child link="module5_cross"/>
    <origin xyz="0 0 0.2" rpy="0 0 1.0471975511965976"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module5">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.01"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="module5_x" type="revolute">
    <parent link="module5_cross"/>
    <child link="module5"/>
    <origin xyz="0 0 0" rpy="0 0 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module6_cross"/>
  <joint name="module6_y" type="revolute">
    <parent link="module5"/>
    <child link="module6_cross"/>
    <origin xyz="0 0 0.2" rpy="0 0 1.0471975511965976"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="module6">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.01"/></geometry>
    </collision>
  </link>
  <joint name="module6_x" type="revolute">
    <parent link="module6_cross"/>
    <child link="module6"/>
    <origin xyz="0 0 0" rpy="0 0 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="0" velocity="0"/>
  </joint>
  <link name="end"/>
  <joint name="end_fixed" type="fixed">
    <parent link="module6"/>
    <child link="end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
