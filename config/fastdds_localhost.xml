<?xml version="1.0" encoding="UTF-8" ?>
<!-- Used by the dmp_learning nodes when ROS_AUTOMATIC_DISCOVERY_RANGE is LOCALHOST (the default) and no
     FASTRTPS_DEFAULT_PROFILES_FILE is set.  A 32 MB shared-memory segment carries a whole 20 s, 500 Hz
     trajectory (1.7-2.6 MB) in one piece: Fast DDS's 512 kB default fragments it and was 3.6x slower here.
     UDP stays on the loopback interface, so nothing leaves the machine. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
      <maxMessageSize>16777216</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="dmp_learning_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large</transport_id>
        <transport_id>udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
