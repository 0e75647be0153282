<?xml version="1.0"?>
<!--
  tether_sim: main body, tether and subsatellite (the Note's system) for robot_state_publisher and RViz.

  Root link `lvlh`: the local-vertical-local-horizontal frame at the main body, as for /tether/drag:
  x along the orbital velocity, z toward the Earth's centre (nadir), y = z x x (= minus the orbit normal).
  The three joints are the ones /tether/joint_states names (sensor_msgs/JointState, stamped with sim time):

    in_plane_libration      revolute about the orbit normal (axis 0 -1 0): theta, the paper's in-plane angle
                            from the local vertical, positive trailing (Eq. 1)
    out_of_plane_libration  revolute about the in-plane horizontal axis (axis 1 0 0): phi, positive toward
                            the orbit normal
    tether_length           prismatic along the tether (axis 0 0 1): l, metres from the main body

  so the subsatellite sits at l (-cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)) in lvlh
  (tether_sim/scene_geometry.py draws the same chain in orbit_frame).  Sizes of the bodies are enlarged
  (tens of metres) so they show beside a 1 km tether; the tether's visual is drawn at the paper's
  1000 m (a URDF visual cannot stretch; the subsatellite itself follows tether_length).
  Fixed frame in RViz: lvlh.
-->
<robot name="tether_sim">
  <material name="main_body_grey"><color rgba="0.75 0.75 0.8 1"/></material>
  <material name="tether_orange"><color rgba="1.0 0.55 0.1 1"/></material>
  <material name="subsatellite_red"><color rgba="0.9 0.2 0.2 1"/></material>

  <link name="lvlh"/>

  <link name="main_body">
    <visual>
      <geometry><box size="60 60 60"/></geometry>
      <material name="main_body_grey"/>
    </visual>
  </link>
  <joint name="main_body_mount" type="fixed">
    <parent link="lvlh"/>
    <child link="main_body"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="in_plane_frame"/>
  <joint name="in_plane_libration" type="revolute">
    <parent link="lvlh"/>
    <child link="in_plane_frame"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="1.0" velocity="1.0"/>
  </joint>

  <link name="tether">
    <visual>
      <origin xyz="0 0 500" rpy="0 0 0"/>
      <geometry><cylinder radius="3" length="1000"/></geometry>
      <material name="tether_orange"/>
    </visual>
  </link>
  <joint name="out_of_plane_libration" type="revolute">
    <parent link="in_plane_frame"/>
    <child link="tether"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.57079633" upper="1.57079633" effort="1.0" velocity="1.0"/>
  </joint>

  <link name="subsatellite">
    <visual>
      <geometry><sphere radius="25"/></geometry>
      <material name="subsatellite_red"/>
    </visual>
    <inertial>
      <mass value="20"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
  <joint name="tether_length" type="prismatic">
    <parent link="tether"/>
    <child link="subsatellite"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="100000" effort="1000" velocity="100"/>
  </joint>
</robot>
