<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile used by the bringup (FASTRTPS_DEFAULT_PROFILES_FILE).
     Camera images are ~1 MB: the default 512 KB shared-memory segment drops
     best-effort samples under load, so processes on one host share a 64 MB
     segment; UDP (other hosts) keeps larger socket buffers. A reliable writer
     repeats its heartbeat every 100 ms (Fast DDS: 3 s) while a sample is not yet
     acknowledged: readers acknowledge on a heartbeat, so a node stopping, which
     waits for its last messages to be acknowledged (node_main's drain), waited up
     to 1 s per publisher; now a tenth of that. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>visarm_shm</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
      <port_queue_capacity>1024</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>visarm_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="visarm_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>visarm_shm</transport_id>
        <transport_id>visarm_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="visarm_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
