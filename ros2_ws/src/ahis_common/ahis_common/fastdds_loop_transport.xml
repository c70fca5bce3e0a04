<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS transports for the rig-loop container and the processes of ours that read its 1 kHz
     streams (ahis_common.ros.use_loopback_udp): UDPv4 on 127.0.0.1 only, no shared memory, no
     multicast, discovery by unicast to this host's participant ports. The graph's other
     processes keep rmw_fastrtps's LOCALHOST set-up (shared memory + UDPv4, localhost peers)
     and reach these over their UDP locators. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>ahis_loopback_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      <!-- a reader that is late to take its datagrams loses them once the socket's buffer is full,
           and a reliable stream then waits for the writer's next heartbeat to repair the gap; the
           Linux default (212 992 bytes) holds ~70 ms of the monitor's three 1 kHz streams. Capped
           by net.core.rmem_max (Fast DDS warns and takes what it gets; bin/setup raises it). The send buffer stays at
           the default: a loopback send never waits for it, and at 4 MB a reader joining stalled
           each of the container's writers' next write by ~20 ms (Fast DDS also takes the send
           buffer size as its writers' heartbeat piggyback interval). -->
      <receiveBufferSize>4194304</receiveBufferSize>
      <!-- participants found per host: rmw_fastrtps's LOCALHOST value, so both sides probe the same ports -->
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="ahis_loop_participant" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports><transport_id>ahis_loopback_udp</transport_id></userTransports>
      <builtin>
        <!-- a unicast listening locator keeps Fast DDS from adding its default multicast one -->
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
