<?xml version="1.0"?>
<package format="2">
  <name>lfd_models</name>
  <version>0.1.0</version>
  <description>Models of the dual-arm UR10 assembly workcell: UR10 arms, suction grippers, torso with head camera, work table.</description>
  <maintainer email="dev@example.com">lfd developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
