<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile the launcher gives a graph's processes (fdwev_tools.dds_discovery), unless the
  user has a Fast DDS profile of their own. It lengthens one thing only: a participant's initial
  announcements, 5 at 100 ms by default, to 60 at 100 ms. The launcher and its node processes
  create their participants over a few seconds, each after its own imports; with the default, a
  participant created after another's first 0.5 s met it only at that one's next periodic
  announcement, up to 3 s later. Transports, QoS, the periodic announcement and the lease stay
  Fast DDS's defaults.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="fdwev_start_up" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>60</count>
            <period>
              <sec>0</sec>
              <nanosec>100000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
