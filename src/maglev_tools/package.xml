<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>maglev_tools</name>
  <version>0.1.0</version>
  <description>Load injector, bag recorder, bring-up, offline simulation and bag analysis for the maglev rig.</description>
  <maintainer email="maintainers@maglev-rig.invalid">maglev rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>   <!-- maglev identify: least squares, expm -->
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>maglev_msgs_py</exec_depend>
  <exec_depend>maglev_plant</exec_depend>
  <exec_depend>maglev_controller</exec_depend>

  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-pyarrow-pip</exec_depend>       <!-- maglev sweep: Parquet results -->
  <exec_depend>python3-distributed-pip</exec_depend>   <!-- maglev sweep: a Dask cluster -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>  <!-- the live viewer -->
  <exec_depend>python3-websockets-pip</exec_depend>  <!-- a Foxglove client: tests, bench -->
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-mcap-pip</test_depend>   <!-- tests read bags with Foxglove's reader too -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
