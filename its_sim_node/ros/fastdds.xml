<?xml version="1.0" encoding="UTF-8" ?>
<!-- ITS's Fast DDS profile (ros/middleware.py): every data writer asks its reliable readers to
acknowledge what they have every 10 ms while some of it is unacknowledged, instead of Fast DDS's
3 s. A run as fast as possible waits for its readers' acknowledgements every 25 frames
(ros/node.py); Fast DDS otherwise asks for them only every 3 s or after about 200 kB sent, so
small frames (an 11 x 11 sheet: 8 kB) waited up to the 2 s timeout.
Every participant announces itself every 0.5 s instead of every 3 s: a new one (a command of the
`its` CLI) otherwise waited for a running node's next announcement, up to 3 s, before it could
call a service; the announcements are a few hundred bytes.
A participant not heard from for 4 s (eight announcements missed: its host gone, or cut off that
long) is taken as gone, instead of after Fast DDS's 20 s: the simulation names a part or a reader
that vanished within 5 s (ros/health.py), and a 2 s partition loses no one, with 2 s to spare
(with 3 s, a loaded machine once lost the recorder in one: rediscovered, it was not served). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="its_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>4</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="its_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>10000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
