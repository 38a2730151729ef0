<robot name="gripper">
  <link name="palm"/>
  <link name="f1"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="f2"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="finger1" type="prismatic"><parent link="palm"/><child link="f1"/><axis xyz="0 1 0"/><limit effort="10" velocity="1" lower="0" upper="0.04"/></joint>
  <joint name="finger2" type="prismatic"><parent link="palm"/><child link="f2"/><axis xyz="0 -1 0"/>
    <limit effort="10" velocity="1" lower="0" upper="0.04"/>
    <mimic joint="finger1"/>
  </joint>
</robot>
