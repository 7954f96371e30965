<?xml version="1.0"?>
<!-- A Crazyflie 2.x-class quadrotor body. Mass and inertia here are the defaults of
     common.config.DroneParams; world.physics sets them again from the configuration. Rotors
     are not links: their forces are applied at the hub positions (common.drone). -->
<robot name="cf2x">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.027"/>
      <inertia ixx="1.4e-5" ixy="0" ixz="0" iyy="1.4e-5" iyz="0" izz="2.17e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.056 0.056 0.012"/></geometry>
      <material name="grey"><color rgba="0.3 0.3 0.35 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.028 0 0.008" rpy="0 0 0"/>
      <geometry><sphere radius="0.006"/></geometry>
      <material name="red"><color rgba="0.9 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.025"/></geometry>
    </collision>
  </link>
</robot>
