<?xml version="1.0"?>
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="link" params="n"><link name="${n}"/></xacro:macro>
  <link name="a"/>
</robot>
