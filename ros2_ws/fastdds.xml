<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS defaults for this project's shells (ros2_ws/setup.bash points
     FASTRTPS_DEFAULT_PROFILES_FILE here unless it is already set).

     A participant announces itself 5 times, 100 ms apart, then every 3 s. Nodes of a
     graph start together and take 0.5-2 s each to import on two cores, so the first
     ones to come up had finished announcing before the last ones listened, and a match
     waited for the next 3 s announcement: graph start-up took 1 s or 4 s by chance.
     20 announcements 200 ms apart span the start-up (bench/closed_loop.py: 1.7-2.0 s).
     After them a participant announced itself every 3 s, and a controller started in a
     running graph (another controller kind for the next condition) still waited for that
     now and then: a change took 1.1-4.4 s, median 2.6 s, over 24 changes; with an
     announcement every 0.5 s it took 1.1-2.1 s, median 1.5 s, and the loop's steps per
     second did not move (A/B runs).

     A reliable writer learns that its readers have a sample only when they answer its
     heartbeat, by default every 3 s. A node that stops waits (up to 1 s) for its last
     samples to be acknowledged, so every stop took the full second and a graph's shutdown
     or a change of controller 1-1.4 s per node; with a heartbeat every 50 ms a stop waits
     ~60 ms. The same heartbeat is what repairs a lost sample, which in lockstep stalls the
     loop until it comes. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="c130_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>200000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="c130_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
