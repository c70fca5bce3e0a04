<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for the graph tests only (tests/harness.py sets FASTDDS_DEFAULT_PROFILES_FILE
  and FASTRTPS_DEFAULT_PROFILES_FILE to this file in the isolated environment it gives every
  process it starts, and in the test process itself).

  Why: a participant that dies without saying goodbye (SIGKILL, a crash) stays in every other
  participant's graph until its lease runs out: Fast DDS's default is a 20 s lease with an
  announcement every 3 s. 5 s / 1 s makes a killed node's ghost leave within ~5 s, while a live
  participant still has five announcements' worth of slack before a peer drops it, which covers
  a process descheduled for seconds on a loaded two-core machine. Nothing else (transports,
  QoS) is changed, so the tests run the same DDS set-up as `ahis up`.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <!-- Fast DDS's own log lines to stderr, not stdout: a transport error line on stdout broke
       the JSON output of `ahis status` in a graph test under load. -->
  <log>
    <use_default>FALSE</use_default>
    <consumer>
      <class>StdoutErrConsumer</class>
      <property>
        <name>stderr_threshold</name>
        <value>Log::Kind::Warning</value>
      </property>
    </consumer>
  </log>
  <profiles>
    <participant profile_name="ahis_tests_short_lease" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>5</sec>
              <nanosec>0</nanosec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
              <nanosec>0</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
