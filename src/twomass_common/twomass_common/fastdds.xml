<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults of every twomass process (twomass_common.dds). rmw_fastrtps_cpp
  still sets the QoS that ROS asks for; these change only how fast the middleware talks
  to itself, which Fast DDS leaves at values meant for a WAN.

  heartbeatPeriod 500 ms (default 3 s): a reliable reader acknowledges only when a
    heartbeat asks it to, so a writer waiting for its last samples to be acknowledged
    (a node ending its run) and a late-joining reader of transient-local data (the
    graph information of a new node) waited up to 3 s for the next one. Not shorter:
    every heartbeat also lands in the shared-memory queue of a reader that is not
    reading (a stopped process), and 50 ms once left a recorder resumed after a 2.5 s
    SIGSTOP receiving nothing more.
  leaseAnnouncement 250 ms (default 3 s): a participant whose first announcements
    were missed, as happens when several processes start together, was discovered
    only at its next periodic announcement.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="twomass_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="twomass_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>500000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
