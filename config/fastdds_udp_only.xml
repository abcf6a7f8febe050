<?xml version="1.0" encoding="UTF-8"?>
<!-- epc_ros on a robot with Fast DDS (README: On real hardware): UDP only, no shared memory.
     Fast DDS 2.14's shared-memory transport can hold every publisher of a process for 333 ms
     while it opens the port of a participant that has just joined (a `ros2` tool, RViz):
     eProsima/Fast-DDS#6535. Use with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (rmw_fastrtps's
     LOCALHOST mode adds shared memory back):
       export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
       export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix epc_ros)/share/epc_ros/config/fastdds_udp_only.xml
     The simulation in realtime and the studio give their nodes the same, on 127.0.0.1 only. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>epc_ros_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="epc_ros_udp_only" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports><transport_id>epc_ros_udp</transport_id></userTransports>
    </rtps>
  </participant>
</profiles>
