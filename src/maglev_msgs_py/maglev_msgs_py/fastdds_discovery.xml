<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Discovery timing of the rig's processes (Fast DDS 2.x, the rmw_fastrtps of Jazzy).
  `maglev run`, the launch file and env.sh point FASTRTPS_DEFAULT_PROFILES_FILE here unless
  it is set already; maglev_msgs_py/discovery.py says why. Only the participant's discovery
  announcements change: transports, the localhost-only range and every QoS stay as rmw sets them.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="maglev_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <!-- default: 5 announcements 100 ms apart -->
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <!-- default: every 3 s -->
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
