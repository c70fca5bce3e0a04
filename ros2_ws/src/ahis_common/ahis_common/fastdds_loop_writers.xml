<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS default writer profile for the process that owns the tick (ahis_common.ros.use_fast_heartbeats).
     Reliable readers acknowledge only in answer to a writer's heartbeat; with Fast DDS's 3 s default,
     Publisher.wait_for_all_acked (the lockstep plant's back-pressure) waited ~3 s per call.
     10 ms: a wait then takes about that long. Only the heartbeat period changes; ROS QoS still applies. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="ahis_loop_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
