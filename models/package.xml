<?xml version="1.0"?>
<package format="2">
  <name>panther_drake</name>
  <version>0.1.0</version>
  <description>Models of the Panther quadruped and the planar robots R1 and R2.</description>
  <maintainer email="panther-drake@users.noreply.github.com">panther_drake</maintainer>
  <license>BSD-3-Clause</license>
</package>
