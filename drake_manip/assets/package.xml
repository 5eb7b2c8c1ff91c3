<?xml version="1.0"?>
<package format="2">
  <name>drake_manip</name>
  <version>0.1.0</version>
  <description>SDFormat models authored for drake_manip: end effectors, table, bins.</description>
  <maintainer email="dev@drake-manip.local">drake_manip developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
