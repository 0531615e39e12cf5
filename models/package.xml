<?xml version="1.0"?>
<package format="2">
  <name>grasp_models</name>
  <version>0.1.0</version>
  <description>Hand, table and target objects for the grasp project.</description>
  <maintainer email="grasp@example.org">grasp</maintainer>
  <license>BSD-3-Clause</license>
</package>
