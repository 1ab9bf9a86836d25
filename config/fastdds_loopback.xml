<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for rclpy/rclcpp clients of tray_transport_node.

  - Keeps all DDS traffic on 127.0.0.1 (one UDPv4 transport, builtin transports off, so no
    shared-memory or other-interface traffic), which is what the end-to-end tests need.
  - Writers send heartbeats every 100 ms (Fast DDS default: 3 s), so a first request that
    the node has not matched yet is repaired quickly (issue 5: else a 3 s stall).
  - Raises the UDP socket buffers to 4 MiB. A 1 kHz plan is a large message (a 2000-point,
    7-joint JointTrajectory is about 528 KB of CDR); with Fast DDS's default receive buffer
    the datagrams overflow it and RustDDS repairs them slowly (1-4 s per trajectory), with
    4 MiB it arrives in tens of milliseconds. Linux caps the size at net.core.rmem_max /
    net.core.wmem_max: raise those to at least 4194304 (sysctl -w net.core.rmem_max=4194304).

  Use:  export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/config/fastdds_loopback.xml
        export FASTRTPS_DEFAULT_PROFILES_FILE=$FASTDDS_DEFAULT_PROFILES_FILE   # older Fast DDS
  For a robot on a real network, copy this file, drop the interfaceWhiteList and keep the
  buffer sizes.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tray_transport_udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="tray_transport_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>tray_transport_udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <!-- Writers (also the request writers of service clients) announce themselves every
         100 ms instead of every 3 s: a request that the node's RustDDS reader dropped because
         it had not matched the client yet is resent after at most 0.1 s, not 3 s. -->
    <data_writer profile_name="tray_transport_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
